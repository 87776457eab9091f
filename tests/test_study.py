"""``founder-gym study``: the plan of a domain's study, a tiny study of the toy task run end
to end (and resumed: a second run keeps every job), its result files and the README's
tables rewritten from them."""

from __future__ import annotations

import json

import pytest

from founder_gym.cli.main import main
from founder_gym.data.collect import collect
from founder_gym.data.recipes import Part
from founder_gym.study.config import StudyConfig, default_tasks, study_preset
from founder_gym.study.plan import (
    Job,
    SelectionError,
    StudyLayout,
    check_plan,
    plan_study,
    select_jobs,
)
from founder_gym.study.results import update_readme
from founder_gym.vlm.mini import mini_identity


def test_a_cheetah_study_plans_every_method_task_and_seed(tmp_path):
    config = study_preset("small", "cheetah")
    assert config.task_names == ("cheetah-stand", "cheetah-run", "cheetah-flip")
    jobs = plan_study(config, StudyLayout(tmp_path))
    check_plan(jobs)
    names = [j.name for j in jobs]
    learnt = [n for n in names if n.startswith("learn ")]
    assert len(learnt) == 5 * 3 * 2 + 2  # 5 methods x 3 tasks x 2 seeds + universal x 2 seeds
    assert sum(n.startswith("baseline td3") for n in names) == 6
    assert sum(n.startswith("baseline hilp") for n in names) == 6
    assert sum(n.startswith("evaluate ") for n in names) == 30 + 2 * 3 + 6 + 6 + 3
    assert names[0] == "collect"
    by_name = {j.name: j for j in jobs}
    # each method's first agent runs alone, after the one before; the others after it
    firsts = [f"learn {m} cheetah-stand seed0" for m in config.methods]
    assert all(by_name[n].solo for n in firsts)
    assert by_name[firsts[1]].after == (firsts[0],)
    assert by_name["learn genrl cheetah-run seed1"].after == ("learn genrl cheetah-stand seed0",)
    assert by_name["baseline hilp cheetah-run seed1"].after == (
        "baseline hilp cheetah-stand seed0",
    )
    assert "--pretrain-dir" in by_name["baseline hilp cheetah-run seed1"].argv
    # HILP's first agent trains its shared pretraining alone; no TD3 agent waits for lanes
    assert by_name["baseline hilp cheetah-stand seed0"].solo
    assert not any(j.solo for j in jobs if j.name.startswith("baseline td3"))
    # a task's reward-consistency table waits for that task's model-based agents only, and
    # comes before the next task's agents (a study stopped between tasks leaves whole tasks)
    run_agents = {f"learn {m} cheetah-run seed{s}" for m in config.methods for s in (0, 1)}
    assert set(by_name["reward-eval cheetah-run"].after) == run_agents
    assert names.index("reward-eval cheetah-run") < names.index("learn genrl cheetah-flip seed0")
    # --only: the jobs named, with every job they wait for, in the plan's order
    chosen = [j.name for j in select_jobs(jobs, ("hilp cheetah-run",))]
    assert chosen == ["collect", "baseline hilp cheetah-stand seed0",
                      "baseline hilp cheetah-run seed0", "baseline hilp cheetah-run seed1"]  # fmt: skip
    chosen = select_jobs(jobs, ("evaluate genrl_tempd-cheetah-flip-seed1",))
    assert [j.name for j in chosen][-3:] == [
        "learn genrl_tempd cheetah-stand seed0", "learn genrl_tempd cheetah-flip seed1",
        "evaluate genrl_tempd-cheetah-flip-seed1 cheetah-flip"]  # fmt: skip
    assert {j.name for j in chosen} >= set(firsts)  # each first waits for the one before
    with pytest.raises(SelectionError, match="'dqn' matches no job"):
        select_jobs(jobs, ("td3", "dqn"))
    given = plan_study(study_preset("small", "cheetah", dataset="D"), StudyLayout(tmp_path))
    assert "collect" not in [j.name for j in given]
    assert default_tasks("kitchen") == tuple(f"kitchen-{t}" for t in
        ("light", "slide", "microwave", "burner", "kettle"))  # fmt: skip


def test_prompt_set_videos_prompt_founder_and_genrl_in_a_table_of_their_own(tmp_path):
    from founder_gym.study.plan import video_prompts

    config = study_preset("small", "cheetah", prompt_sets=("cross-embodiment",), seeds=(0,))
    videos = {v.name: v for v in video_prompts(config)}
    # the walker's run (a shipped expert) prompts the cheetah's; flips have no expert to film
    assert videos["walker-run"].targets == ("cheetah-run",)
    assert not any(name.endswith("-flip") for name in videos)
    jobs = plan_study(config, StudyLayout(tmp_path))
    check_plan(jobs)
    by_name = {j.name: j for j in jobs}
    job = by_name["learn genrl video walker-run seed0"]
    assert job.after == ("prompt-set cross-embodiment", "learn genrl cheetah-stand seed0")
    assert "--prompt-video" in job.argv and not job.solo
    assert "evaluate genrl-walker-run-seed0 cheetah-run" in by_name
    only = study_preset("small", "cheetah", prompt_sets=("cross-embodiment",),
                        methods=("temporal_distance",))  # fmt: skip
    by_name = {j.name: j for j in plan_study(only, StudyLayout(tmp_path))}
    assert by_name["learn genrl video walker-run seed0"].solo  # GenRL's stages trained there
    alone = study_preset("small", "cheetah", methods=(), dataset="D")
    by_name = {j.name: j for j in plan_study(alone, StudyLayout(tmp_path))}
    assert by_name["learn universal seed0"].solo
    assert by_name["learn universal seed1"].after == ("learn universal seed0",)
    with pytest.raises(ValueError, match="unknown prompt sets"):
        StudyConfig("cheetah", prompt_sets=("cross-time",))


def test_a_discrete_action_study_runs_iql_in_place_of_td3_and_hilp(tmp_path):
    config = study_preset("small", "crafter", dataset="D")
    assert (config.td3_steps, config.hilp_steps, config.iql_steps) == (0, 0, 20_000)
    jobs = plan_study(config, StudyLayout(tmp_path))
    check_plan(jobs)
    names = [j.name for j in jobs]
    assert not any(n.startswith(("baseline td3", "baseline hilp")) for n in names)
    iql = [j for j in jobs if j.name.startswith("baseline iql")]
    assert len(iql) == 6 * 2 and not any(j.solo or j.after for j in iql)  # shares nothing
    assert iql[0].done == (tmp_path / "agents" / "iql-crafter-hunt-cow-seed0" / "iql.json",)
    assert "evaluate iql-crafter-hunt-cow-seed1 crafter-hunt-cow" in names
    assert study_preset("paper", "crafter").iql_steps == 1_000_000
    assert study_preset("small", "cheetah").iql_steps == 0  # continuous: TD3 and HILP
    with pytest.raises(ValueError, match="need continuous actions and crafter's are discrete"):
        study_preset("small", "crafter", td3_steps=300)


def test_the_discrete_action_domains_are_those_whose_envs_act_discretely():
    import gymnasium as gym

    from founder_gym import registry  # noqa: F401  (registers the ids)
    from founder_gym.tasks import DISCRETE_ACTION_DOMAINS

    env = gym.make("founder/crafter-hunt-cow-v0")
    assert (
        isinstance(env.action_space, gym.spaces.Discrete) and "crafter" in DISCRETE_ACTION_DOMAINS
    )
    env.close()
    env = gym.make("founder/reach-center-v0")
    assert isinstance(env.action_space, gym.spaces.Box) and "reach" not in DISCRETE_ACTION_DOMAINS
    env.close()


def test_bad_study_configs_name_the_problem():
    cases = [
        ({"tasks": ("walker-run",)}, "not tasks of cheetah"),
        ({"methods": ("dreamer",)}, "unknown methods"),
        ({"stage_steps": {"critic": 3}}, "unknown stages"),
        ({"seeds": (0, 0)}, "distinct seeds"),
        ({"episodes": 0}, "episodes must be a positive int"),
        ({"td3_steps": -1}, "td3_steps must be an int >= 0"),
        ({"iql_steps": 1.5}, "iql_steps must be an int >= 0"),
    ]
    for fields, message in cases:
        with pytest.raises(ValueError, match=message):
            StudyConfig("cheetah", **fields)
    with pytest.raises(KeyError, match="unknown domain"):
        StudyConfig("chess")
    with pytest.raises(ValueError, match="unknown study options"):
        study_preset("small", "cheetah", budget=3)
    with pytest.raises(ValueError, match="unknown study preset"):
        study_preset("huge", "cheetah")
    with pytest.raises(ValueError, match="waits for"):
        check_plan([Job("b", (), after=("a",)), Job("a", ())])


def test_a_tiny_reach_study_runs_resumes_and_writes_its_results(tmp_path, capsys):
    data = tmp_path / "reach-v0"
    collect("reach", [Part("random", "reach-center", 600)], data, progress=False)
    root, out = tmp_path / "study", tmp_path / "results" / "reach"
    args = ["study", "reach", "--preset", "tiny", "--tasks", "reach-top-left", "--dataset",
            str(data), "--root", str(root), "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    capsys.readouterr()
    assert main([*args, "--plan"]) == 0
    plan = capsys.readouterr().out.splitlines()
    assert plan[-1] == "[each run] report" and (root / "run" / "report.html").is_file()
    assert all(line.startswith("[done]") for line in plan[:-1]), plan
    result = json.loads((out / "comparison.json").read_text())
    assert result["tasks"] == ["reach-top-left"]
    assert set(result["methods"]) == {"FOUNDER", "FOUNDER (universal)", "random"}
    for method in result["methods"]:
        assert result["cells"]["reach-top-left"][method]["seeds"] == 1
    assert (out / "comparison.png").stat().st_size > 0
    evals = sorted(p.relative_to(out).as_posix() for p in (out / "evals").rglob("*-v0-*.json"))
    assert evals == [
        f"evals/{agent}/reach-top-left-v0-seed0.json"
        for agent in ("random", "temporal_distance-reach-top-left-seed0", "universal-seed0")
    ]
    markers = sorted(p.name for p in (out / "evals").glob("*/*.json") if "-v0-" not in p.name)
    assert markers == ["agent.json", "agent.json", "random.json"]  # each agent's metadata
    committed = json.loads((out / evals[0]).read_text())
    assert "rewards" not in committed and committed["returns"]  # per-step rewards left out
    study = json.loads((out / "study.json").read_text())
    assert study["command"].startswith("founder-gym study reach --preset tiny")
    assert study["wall_seconds"]["total"] > 0 and not study["incomplete"]["failed"]
    # each training job's precisions, as its stages logged them (the machine chooses)
    used = study["precisions"]
    assert used and all(set(v) <= {"fp32", "bf16"} for v in used.values()), used
    # FOUNDER's and the universal policy's agents share one prompt: one goal picture
    assert len(study["goals"]) == 1 and (out / "goals" / study["goals"][0]).stat().st_size
    assert (root / "run" / "report.md").read_text().count("![goal](") == 1
    # a second run keeps every job
    assert main(args) == 0
    ran = [json.loads(line) for line in (root / "jobs.jsonl").read_text().splitlines()]
    second = {e["job"]: e["status"] for e in ran[len(ran) // 2 :]}
    assert second.pop("report") == "ran" and set(second.values()) == {"kept"}, second
    # the README's block is written, then rewritten in place
    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n## Results\n\nintro\n\n## Layout\n\nlayout\n")
    assert update_readme(readme, tmp_path / "results") == ["reach"]
    first = readme.read_text()
    assert first.index("<!-- study:reach -->") < first.index("## Layout")
    assert "| reach-top-left |" in first and "intro" in first
    assert study["vlms"] == [mini_identity()]  # the shipped VLM made every agent
    assert f"VLM `{mini_identity()}`" in first
    update_readme(readme, tmp_path / "results")
    assert readme.read_text() == first
    # between sessions: --report writes what is done and lists the rest as pending
    (root / "agents" / "random" / "eval" / "reach-top-left-v0-seed0.json").unlink()
    assert main([*args, "--report"]) == 0
    study = json.loads((out / "study.json").read_text())
    assert study["incomplete"]["pending"] == ["evaluate random reach-top-left"]
    assert "--report" not in study["command"]
    assert "random" not in json.loads((out / "comparison.json").read_text())["methods"]
    update_readme(readme, tmp_path / "results")
    assert "Partial: 1 job still to run" in readme.read_text()
    # --only runs the jobs it names (and those they wait for), then writes every result
    capsys.readouterr()
    assert main([*args, "--only", "random"]) == 0
    ran = [json.loads(line) for line in (root / "jobs.jsonl").read_text().splitlines()]
    assert {e["job"]: e["status"] for e in ran[-2:]} == {
        "baseline random": "kept", "evaluate random reach-top-left": "ran"}  # fmt: skip
    study = json.loads((out / "study.json").read_text())
    assert not study["incomplete"]["pending"] and "--only" not in study["command"]
    assert "random" in json.loads((out / "comparison.json").read_text())["methods"]
    capsys.readouterr()
    assert main([*args, "--only", "td3"]) == 2  # this study has no TD3 agent
    assert "'td3' matches no job" in capsys.readouterr().out.replace("\n", " ")
    _restore_a_lost_study(args, root, out, data, capsys)


def _restore_a_lost_study(args, root, out, data, capsys):
    """The study folder is lost: ``--restore`` copies the committed agents back, except the
    first agent's (its job trains the shared stages), and only for the same config and
    dataset content."""
    import shutil

    committed = json.loads((out / "study.json").read_text())
    assert committed["dataset_digest"]["steps"] == 600
    # a study committed before a config field existed ran with its LATER_FIELDS value
    assert committed["config"].pop("iql_steps") == 0
    (out / "study.json").write_text(json.dumps(committed))
    assert (out / "evals" / "universal-seed0" / "agent.json").is_file()  # its metadata
    shutil.rmtree(root)
    capsys.readouterr()
    assert main([*args, "--restore", "--report"]) == 0
    said = capsys.readouterr().out
    assert "restored 2 agents" in said and "trains shared stages alone" in said, said
    assert main([*args, "--plan"]) == 0
    plan = dict(line.split("] ", 1)[::-1] for line in capsys.readouterr().out.splitlines())
    assert plan["learn universal seed0"] == "[done"
    assert plan["evaluate universal-seed0 reach-top-left"] == "[done"
    assert plan["learn temporal_distance reach-top-left seed0"] == "[solo"
    assert "1 kept in the results until then" in said, said
    study = json.loads((out / "study.json").read_text())
    assert sorted(study["restored"]) == ["random", "universal-seed0"]
    # the first agent's job runs again; until it has, its committed files stay in the results
    assert study["carried"] == ["temporal_distance-reach-top-left-seed0"]
    assert (out / "evals" / study["carried"][0] / "reach-top-left-v0-seed0.json").is_file()
    assert "FOUNDER" in json.loads((out / "comparison.json").read_text())["methods"]
    assert "learn universal seed0" in study["wall_seconds"]["jobs"]  # its committed time
    # restored and carried jobs keep their committed seconds and precisions (no logs here)
    first = "learn temporal_distance reach-top-left seed0"
    times, was = study["wall_seconds"]["jobs"], committed["wall_seconds"]["jobs"]
    assert (
        times[first] == was[first]
        and times["learn universal seed0"] == was["learn universal seed0"]
    )
    for stem in ("learn_temporal_distance_reach-top-left_seed0", "learn_universal_seed0"):
        assert study["precisions"][stem] == committed["precisions"][stem], stem
    assert not (root / "logs").is_dir() or not list((root / "logs").glob("learn_*.log"))
    assert "FOUNDER (universal)" in json.loads((out / "comparison.json").read_text())["methods"]
    # an agent made with another VLM than the study's is trained again, not restored
    marker = out / "evals" / "universal-seed0" / "agent.json"
    meta = json.loads(marker.read_text())
    marker.write_text(json.dumps({**meta, "vlm": {**meta["vlm"], "identity": "mini-0000"}}))
    shutil.rmtree(root)
    capsys.readouterr()
    assert main([*args, "--restore", "--report"]) == 0
    said = capsys.readouterr().out
    assert "restored 1 agents" in said and "made with VLM mini-0000" in said, said  # random
    # a lost study folder run again without --restore would drop the committed agents
    shutil.rmtree(root)
    capsys.readouterr()
    assert main([*args, "--report"]) == 2
    assert "none of them" in capsys.readouterr().out.replace("\n", " ")
    assert (out / "evals" / "random" / "random.json").is_file()
    _carry_an_agent_without_its_table(out, data)
    # a study may add prompt sets (only their video jobs are new), not drop them
    assert main([*args, "--prompt-sets", "cross-view", "--restore", "--report"]) == 0
    shutil.rmtree(root)
    capsys.readouterr()
    assert main([*args, "--restore", "--report"]) == 2
    assert "['prompt_sets']" in capsys.readouterr().out
    args = [*args, "--prompt-sets", "cross-view"]
    # another config or another dataset's content is refused, naming it
    assert main([*args, "--episodes", "3", "--restore", "--report"]) == 2
    assert "['episodes']" in capsys.readouterr().out
    shutil.rmtree(data)
    collect("reach", [Part("random", "reach-center", 600)], data, seed=1, progress=False)
    assert main([*args, "--restore", "--report"]) == 2
    assert "content digest" in capsys.readouterr().out
    # the same seed with another worker count collects other episodes; the refusal says so
    shutil.rmtree(data)
    again = ["collect", "reach", "--task", "reach-center", "--steps", "600", "--workers", "2"]
    assert main([*again, "--out", str(data)]) == 0
    capsys.readouterr()
    assert main([*args, "--restore", "--report"]) == 2
    said = " ".join(capsys.readouterr().out.split())
    assert "content digest" in said and "collected with --workers 2" in said, said


def _carry_an_agent_without_its_table(out, data):
    """A model-based agent whose task has no committed reward-consistency table is not
    restored (its job runs again), and its committed files stay in the results until then
    (a copy of the committed results, as a study with tables and two seeds)."""
    import shutil

    from founder_gym.study import run_study
    from founder_gym.study.config import study_preset

    other, other_root = out.parent / "with-tables", out.parent / "with-tables-study"
    shutil.copytree(out, other)
    record = json.loads((other / "study.json").read_text())
    record["config"] = {**record["config"], "reward_eval": True, "seeds": [0, 1]}
    (other / "study.json").write_text(json.dumps(record))
    first = other / "evals" / "temporal_distance-reach-top-left-seed0"
    second = first.with_name("temporal_distance-reach-top-left-seed1")
    shutil.copytree(first, second)
    config = study_preset(
        "tiny",
        "reach",
        tasks=("reach-top-left",),
        dataset=str(data),
        reward_eval=True,
        seeds=(0, 1),
    )
    said = []
    run_study(config, other_root, other, "test", run=False, restore=True, say=said.append)
    assert "no committed reward-consistency table of ['reach-top-left']" in said[0], said
    record = json.loads((other / "study.json").read_text())
    assert sorted(record["carried"]) == sorted([first.name, second.name]), record["carried"]
    assert (other / "evals" / second.name / "reach-top-left-v0-seed0.json").is_file()
    assert not (other_root / "agents" / second.name).exists()  # its job runs again


STOPPED_STUDY = """
import os, subprocess, sys
from pathlib import Path
from founder_gym.study import runner
from founder_gym.study.plan import Job

root, pid_file = Path(sys.argv[1]), sys.argv[2]
real_popen = subprocess.Popen
child = f"import os, time; open({pid_file!r}, 'w').write(str(os.getpid())); time.sleep(120)"


def long_job(command, **kwargs):  # every job is a process that sleeps two minutes
    return real_popen([sys.executable, "-c", child], **kwargs)


runner.subprocess.Popen = long_job
runner.run_jobs([Job("long", ("x",), (root / "never",))], root, progress=False)
"""


def test_a_study_stopped_with_sigterm_stops_its_running_jobs(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    pid_file = tmp_path / "child.pid"
    study = subprocess.Popen(
        [sys.executable, "-c", STOPPED_STUDY, str(tmp_path / "study"), str(pid_file)]
    )
    deadline = time.monotonic() + 60
    while not (pid_file.is_file() and pid_file.read_text()) and time.monotonic() < deadline:
        time.sleep(0.1)
    child = int(pid_file.read_text())
    study.send_signal(signal.SIGTERM)
    assert study.wait(timeout=30) == 128 + signal.SIGTERM
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        os.kill(child, signal.SIGKILL)
        raise AssertionError(f"the study's job {child} outlived the study")


class _QuickJob:
    """A stand-in for a job's process: it ends (exit 0) after ``polls`` polls."""

    def __init__(self, polls: int) -> None:
        self.polls, self.returncode = polls, None

    def poll(self) -> int | None:
        self.polls -= 1
        if self.polls <= 0:
            self.returncode = 0
        return self.returncode

    def terminate(self) -> None: ...

    def wait(self, timeout: float | None = None) -> int:
        return 0


def test_a_solo_job_that_may_start_is_not_starved_by_the_jobs_after_it(tmp_path, monkeypatch):
    from founder_gym.study import runner

    started = []

    def start(command, **kwargs):
        started.append(command[-1])
        return _QuickJob(3)

    monkeypatch.setattr(runner.subprocess, "Popen", start)
    jobs = [Job("a", ("a",)), Job("solo", ("solo",), solo=True), Job("b", ("b",))]
    summary = runner.run_jobs(jobs, tmp_path, parallel=2, progress=False)
    # "b" could have taken the free lane beside "a", but the solo job listed before it waits
    # for the lanes to empty, and "b" waits behind it
    assert started == ["a", "solo", "b"] and summary.ok


def test_readme_gathers_every_studys_video_prompts_in_one_table(tmp_path):
    from founder_gym.study.results import video_markdown

    def cell(mean):
        return {"mean": mean, "std": 0.0, "seeds": 2}

    results = tmp_path / "results"
    for domain, source, methods in (
        ("walker", "cheetah-run", ["FOUNDER", "GenRL"]),
        ("stickman", "walker-run", ["FOUNDER"]),
    ):
        row = {"video": source, "kind": "cross-embodiment", "source": source,
               "target": f"{domain}-run", "cells": {m: cell(0.25) for m in methods}}  # fmt: skip
        (results / domain).mkdir(parents=True)
        table = {"methods": methods, "rows": [row]}
        (results / domain / "video_prompts.json").write_text(json.dumps(table))
    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n## Results\n\nintro\n\n## Layout\n")
    assert update_readme(readme, results) == []  # no domain study.json: only the video table
    text = readme.read_text()
    block = text.split("<!-- study:cross-domain -->")[1].split("<!-- /study:cross-domain -->")[0]
    assert text.index("<!-- study:cross-domain -->") < text.index("## Layout")
    assert "| cross-embodiment | cheetah-run | walker-run | 0.25 +- 0.00 (2) | 0.25" in block
    assert "| cross-embodiment | walker-run | stickman-run | 0.25 +- 0.00 (2) | - |" in block
    gathered = json.loads((results / "cross-domain.json").read_text())
    assert gathered["methods"] == ["FOUNDER", "GenRL"] and len(gathered["rows"]) == 2
    assert (results / "cross-domain.md").read_text() == video_markdown(gathered) + "\n"
    update_readme(readme, results)
    assert readme.read_text() == text  # rewritten in place
