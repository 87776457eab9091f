"""Privileged experts: weights-only files, SAC on the toy task, resumable training,
``expert eval``, and datasets recorded from expert stages (kill-safe)."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest
import torch

from founder_gym.cli.main import main
from founder_gym.common.errors import CheckpointError
from founder_gym.data.collect import ExpertSource, collect
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.inspect import expert_coverage, task_scores
from founder_gym.data.recipes import Part
from founder_gym.data.storage import steps_by_source
from founder_gym.experts.config import ExpertConfig, preset
from founder_gym.experts.evaluate import evaluate_expert
from founder_gym.experts.load import load_expert
from founder_gym.experts.sac import Actor
from founder_gym.experts.store import STAGES, ActorExpert, load_actor, save_actor
from founder_gym.experts.train import train_expert

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::DeprecationWarning")


def _record(task: str, state_dim: int, action_dim: int, hidden=(16, 16)) -> dict:
    return {
        "algorithm": "sac",
        "task": task,
        "state_dim": state_dim,
        "action_dim": action_dim,
        "hidden": list(hidden),
        "log_std_bounds": [-5.0, 2.0],
        "env_steps": 0,
        "fraction": 1.0,
    }


def _stage_folder(root, task: str, state_dim: int, action_dim: int):
    """Untrained actors saved as the three stages of ``task`` (distinct weights)."""
    for i, stage in enumerate(STAGES):
        torch.manual_seed(i)
        actor = Actor(state_dim, action_dim, (16, 16), (-5.0, 2.0))
        save_actor(
            actor, _record(task, state_dim, action_dim), root / f"{task}-{stage}.safetensors"
        )
    return root


def test_actor_file_round_trip_is_weights_only(tmp_path):
    actor = Actor(5, 2, (16, 16), (-5.0, 2.0))
    path = save_actor(actor, _record("reach-center", 5, 2), tmp_path / "a.safetensors", half=True)
    assert json.loads(path.with_suffix(".json").read_text())["task"] == "reach-center"
    loaded, record = load_actor(path)
    x = torch.randn(4, 5)
    assert torch.allclose(loaded.act(x, True), actor.act(x, True), atol=1e-2)  # float16 on disk
    assert record["format"] == 2 and record["hidden"] == [16, 16]
    with pytest.raises(CheckpointError, match="never a pickle"):
        load_actor(tmp_path / "a.pt")
    wrong = {**_record("reach-center", 5, 2), "hidden": [8]}
    save_actor(actor, wrong, tmp_path / "wrong.safetensors")
    with pytest.raises(CheckpointError, match=r"shape|missing|unexpected"):
        load_actor(tmp_path / "wrong.safetensors")


class _Bomb:
    """Unpickling it would create ``marker``."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_a_pickle_in_an_experts_folder_is_never_unpickled(tmp_path):
    marker = tmp_path / "unpickled"
    folder = tmp_path / "experts"
    folder.mkdir()
    for stage in STAGES:
        (folder / f"cheetah-run-{stage}.safetensors").write_bytes(pickle.dumps(_Bomb(str(marker))))
    with pytest.raises(CheckpointError, match="not a readable expert"):
        load_expert("cheetah-run", folder=folder)
    with pytest.raises(CheckpointError, match="not a readable expert"):
        collect(
            "cheetah",
            [Part("expert", "cheetah-run", 10)],
            tmp_path / "ds",
            experts=ExpertSource(str(folder)),
            progress=False,
        )
    assert not marker.exists()
    with pytest.raises(CheckpointError, match="no final expert for cheetah-run"):
        load_expert("cheetah-run", folder=tmp_path / "empty")


def test_tiny_sac_expert_beats_random_on_reach(tmp_path):
    report = train_expert("reach-bottom-right", tmp_path / "run", preset("tiny"), progress=False)
    assert report.steps == 3000 and report.eval_normalized is not None
    assert report.eval_normalized > 0.6  # random is 0, the scripted straight line 1
    expert = ActorExpert.from_file(
        tmp_path / "run" / "snapshots" / "reach-bottom-right-100.safetensors"
    )
    score = evaluate_expert(expert, "reach-bottom-right", episodes=5, seed=3)
    assert score.metric == "normalized" and score.value > 0.6
    with pytest.raises(CheckpointError, match="only steps, train_episode_steps, tilt_curr"):
        train_expert("reach-center", tmp_path / "run", preset("tiny"), progress=False)
    # the reset curriculum may change on resume (the finished run returns at once)
    again = train_expert(
        "reach-bottom-right", tmp_path / "run", preset("tiny", tilt_curriculum=0.3), progress=False
    )
    assert again.steps == 3000

    # A run warm-started from that expert acts with it from its first step: its critic-only
    # updates leave the actor as it was, and a short run keeps the competence.
    final = tmp_path / "run" / "snapshots" / "reach-bottom-right-100.safetensors"
    warm = preset("tiny", steps=1_000, checkpoint_every=500, init_critic_updates=100_000)
    train_expert("reach-bottom-right", tmp_path / "warm", warm, progress=False, init_from=final)
    started = load_actor(tmp_path / "warm" / "snapshots" / "reach-bottom-right-100.safetensors")
    for key, value in load_actor(final)[0].state_dict().items():
        assert torch.equal(started[0].state_dict()[key], value), key
    assert started[1]["eval_normalized"] > 0.6
    with pytest.raises(CheckpointError, match="init_from"):  # resumed with another start
        train_expert("reach-bottom-right", tmp_path / "warm", warm, progress=False)
    bigger = preset("tiny", hidden=(32, 32))
    with pytest.raises(CheckpointError, match="cannot start a run of"):
        train_expert("reach-bottom-right", tmp_path / "w2", bigger, progress=False, init_from=final)


def test_expert_training_resumes_after_kill(tmp_path):
    run = tmp_path / "run"
    code = (
        "from founder_gym.experts.train import train_expert;"
        "from founder_gym.experts.config import preset;"
        f"train_expert('reach-top-left', {str(run)!r}, preset('tiny', checkpoint_every=500), progress=False)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.DEVNULL)
    state = run / "checkpoint" / "state.json"
    deadline = time.time() + 120
    while time.time() < deadline and not (
        state.exists() and json.loads(state.read_text())["step"] >= 1000
    ):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = json.loads(state.read_text())["step"]
    assert 1000 <= killed_at < 3000
    chunks = sorted((run / "replay").glob("*.safetensors"))
    assert len(chunks) >= killed_at // 500
    report = train_expert(
        "reach-top-left", run, preset("tiny", checkpoint_every=500), progress=False
    )
    assert report.steps == 3000 and json.loads(state.read_text())["step"] == 3000
    assert len(list((run / "replay").glob("*.safetensors"))) == 6
    assert (run / "summary.json").exists() and (run / "tb").is_dir()
    assert sorted(p.name for p in (run / "snapshots").glob("*.safetensors")) == [
        f"reach-top-left-{p:03d}.safetensors" for p in (10, 25, 50, 100)
    ]


def test_training_episodes_are_cut_and_the_cut_may_change_on_resume(tmp_path):
    run = tmp_path / "run"
    config = preset("tiny", steps=1_000, checkpoint_every=500, train_episode_steps=20)
    train_expert("reach-center", run, replace(config, steps=500), progress=False)
    state = json.loads((run / "checkpoint" / "state.json").read_text())
    assert state["episodes"] == 500 // 20  # reach episodes are longer than 20 steps
    train_expert("reach-center", run, replace(config, train_episode_steps=50), progress=False)
    state = json.loads((run / "checkpoint" / "state.json").read_text())
    assert state["step"] == 1_000 and state["episodes"] == 500 // 20 + 500 // 50
    # the summary is the larger budget's, not the first run's
    assert json.loads((run / "summary.json").read_text())["env_steps"] == 1_000
    with pytest.raises(ValueError, match="train_episode_steps must be a positive int"):
        ExpertConfig(train_episode_steps=0)


def test_expert_config_errors():
    with pytest.raises(ValueError, match="unknown expert algorithm"):
        ExpertConfig(algorithm="ppo")
    with pytest.raises(ValueError, match="snapshots"):
        ExpertConfig(snapshots=(0.5, 0.1))
    with pytest.raises(ValueError, match="multiple of checkpoint_every"):
        train_expert("reach-center", "unused", ExpertConfig(steps=1234), progress=False)
    with pytest.raises(ValueError, match="no expert for 'cheetah-flip'"):
        load_expert("cheetah-flip")


def test_expert_eval_prints_the_score_last(capsys):
    assert main(["expert", "eval", "reach-top-right", "--episodes", "3"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    task, metric, value = last.split()
    assert (task, metric) == ("reach-top-right", "normalized") and float(value) > 0.9


def test_dataset_from_trained_expert_stages(tmp_path):
    folder = _stage_folder(tmp_path / "experts", "cheetah-run", 17, 6)
    report = collect(
        "cheetah",
        [Part("expert", "cheetah-run", 1500)],
        tmp_path / "ds",
        experts=ExpertSource(str(folder)),
        progress=False,
    )
    assert report.total_steps == 1500
    data = OfflineDataset(tmp_path / "ds")
    sources = [data.source(i) for i in range(len(data))]
    assert {s["policy"] for s in sources} == {"expert"} and all("noise" in s for s in sources)
    assert {s["stage"] for s in sources} <= set(STAGES)
    assert steps_by_source(tmp_path / "ds") == {("expert", "cheetah-run"): 1500}


def _digests(root, n):
    import hashlib

    return [
        hashlib.sha1((root / "data" / str(i) / "part-0.arrow").read_bytes()).hexdigest()
        for i in range(n)
    ]


def test_expert_recording_kill_and_resume_loses_nothing(tmp_path):
    out = tmp_path / "ds"
    command = [
        sys.executable,
        "-m",
        "founder_gym.cli.main",
        "collect",
        "reach",
        "--policy",
        "expert",
    ]
    command += ["--task", "top-left", "--steps", "20000", "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "data").glob("[0-9]*"))) < 21:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed = OfflineDataset(out)
    assert 20 <= len(killed) < 200
    killed.validate()
    before = _digests(out, len(killed))
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    resumed = OfflineDataset(out)
    # Each of the two resumed jobs finishes its last 100-step episode.
    assert 20000 <= resumed.total_steps <= 20200 and len(resumed) == resumed.total_steps // 100
    assert _digests(out, len(killed)) == before
    assert steps_by_source(out) == {("expert", "reach-top-left"): resumed.total_steps}
    noises = {resumed.source(i)["noise"] for i in range(len(resumed))}
    assert len(noises) > 1  # episodes of several noise levels
    returns = [float(np.sum(resumed.privileged(i)["reward/reach-top-left"])) for i in range(20)]
    assert np.mean(returns) > -40  # expert behaviour (random is about -130)
    (row,) = expert_coverage(resumed)
    assert row["task"] == "reach-top-left" and row["episodes"] == len(resumed)
    assert row["metric"] == "return" and row["best"] > 0.95 and row["best"] >= row["mean"]


def test_collect_can_train_its_experts_first(tmp_path, monkeypatch):
    from founder_gym.experts import config

    # The small preset and the task's budget shrunk to seconds; the path is the real one.
    monkeypatch.setitem(
        config.PRESETS, "small", preset("tiny", learning_starts=200, eval_episodes=1)
    )
    monkeypatch.setitem(config.TASK_STEPS, "cheetah-run", 1000)
    out = tmp_path / "ds"
    parts = [Part("expert", "cheetah-run", 500)]
    collect("cheetah", parts, out, train_experts=True, progress=False)
    folder = out / "experts"
    assert (folder / "runs" / "cheetah-run" / "summary.json").exists()
    assert sorted(p.name for p in folder.glob("*.safetensors")) == [
        f"cheetah-run-{s}.safetensors" for s in sorted(STAGES)
    ]
    data = OfflineDataset(out)
    assert data.total_steps == 500 and data.source(0)["stage"] in STAGES
    assert load_actor(folder / "cheetah-run-final.safetensors")[1]["env_steps"] == 1000


def test_a_dataset_recorded_from_the_shipped_experts(tmp_path, capsys):
    from founder_gym.experts.store import shipped_path

    assert shipped_path("walker-walk").exists(), "the walker-walk expert ships with the package"
    out = tmp_path / "ds"
    collect("walker", [Part("expert", "walker-walk", 1000)], out, progress=False)
    data = OfflineDataset(out)
    (row,) = expert_coverage(data)
    assert row["task"] == "walker-walk" and row["episodes"] == 2
    assert row["best"] > 0.6  # a walking expert, even at its early stage with noise
    # every task of the domain is scored on the walk data, not only the walk
    scores = {r["task"]: r for r in task_scores(data)}
    assert {r["source"] for r in scores.values()} == {"expert/walker-walk"}
    assert {"walker-stand", "walker-walk", "walker-run"} <= set(scores)
    assert scores["walker-walk"]["mean"] == pytest.approx(row["mean"])
    assert scores["walker-run"]["best"] < scores["walker-walk"]["best"]  # a walk is a slow run
    assert main(["dataset", "info", str(out), "--json", str(tmp_path / "scores.json")]) == 0
    written = json.loads((tmp_path / "scores.json").read_text())["task_scores"]
    assert written == task_scores(data)
    assert main(["expert", "list"]) == 0
    assert "walker-walk-final" in capsys.readouterr().out


def test_a_run_stops_early_at_its_score_and_exports_its_stages(tmp_path):
    from founder_gym.experts.store import export_stages

    config = preset("tiny", checkpoint_every=500, stop_at=0.5)
    report = train_expert("reach-top-left", tmp_path / "run", config, progress=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["stopped_early"] and report.steps < 3000 and summary["env_steps"] == report.steps
    assert summary["eval_normalized"] >= 0.5
    # Resuming a stopped run trains nothing more.
    assert (
        train_expert("reach-top-left", tmp_path / "run", config, progress=False).steps
        == report.steps
    )
    paths = export_stages(tmp_path / "run", "reach-top-left", tmp_path / "out")
    steps = [load_actor(p)[1]["env_steps"] for p in paths]
    assert steps[-1] == report.steps and steps == sorted(steps)


def test_the_tilt_curriculum_drops_the_quadruped_near_upright_first(tmp_path):
    from founder_gym.experts.curriculum import max_tilt, tilted_orientation
    from founder_gym.experts.train import make_state_env

    env = make_state_env("quadruped-stand", seed=0).unwrapped
    env.reset(seed=0)
    assert env.drop_at(np.array([1.0, 0.0, 0.0, 0.0]))["state"].shape == env._state().shape
    assert env.physics.torso_upright() > 0.999
    env.drop_at(np.array([0.0, 1.0, 0.0, 0.0]))  # rolled over: on its back
    assert env.physics.torso_upright() < -0.999
    with pytest.raises(ValueError, match="unit quaternion"):
        env.drop_at(np.array([1.0, 1.0, 0.0, 0.0]))
    rng = np.random.default_rng(0)
    for angle in (0.3, 1.5, np.pi):
        for _ in range(50):
            _, x, y, _ = tilted_orientation(angle, rng)
            assert 1 - 2 * (x * x + y * y) >= np.cos(angle) - 1e-9  # the torso's z-axis tilt
    assert max_tilt(0, 100) == 0.0 and max_tilt(50, 100) == np.pi / 2
    assert max_tilt(100, 100) is None and max_tilt(5, 0) is None
    with pytest.raises(ValueError, match="places the quadruped"):
        make_state_env("walker-walk").unwrapped.drop_at(np.array([1.0, 0, 0, 0]))
    config = preset("tiny", steps=600, checkpoint_every=300, learning_starts=300)
    report = train_expert(
        "quadruped-stand",
        tmp_path / "run",
        replace(config, tilt_curriculum=1.0, train_episode_steps=50),
        progress=False,
    )
    recent = json.loads((tmp_path / "run" / "checkpoint" / "state.json").read_text())["recent"]
    # the early training episodes start near upright: they earn most of the reward (1 per
    # step upright), where the task's own drops mostly land on the back (0)
    assert report.steps == 600 and np.mean(recent[:3]) > 0.7 * 50


def test_a_run_starts_from_its_own_shipped_expert_else_its_curriculum(tmp_path, monkeypatch):
    from founder_gym.cli.expert import _init_source
    from founder_gym.experts import store

    monkeypatch.setattr(store, "shipped_dir", lambda: tmp_path)
    none = tmp_path / "no-run" / "config.json"
    assert _init_source("quadruped-walk", None, "small", none) is None  # nothing shipped
    (tmp_path / "quadruped-stand-final.safetensors").write_bytes(b"")
    curriculum = str(tmp_path / "quadruped-stand-final.safetensors")
    assert _init_source("quadruped-walk", None, "small", none) == curriculum
    (tmp_path / "quadruped-walk-final.safetensors").write_bytes(b"")  # a partial export
    own = str(tmp_path / "quadruped-walk-final.safetensors")
    assert _init_source("quadruped-walk", None, "small", none) == own
    assert _init_source("quadruped-walk", "none", "small", none) is None
    assert _init_source("quadruped-walk", None, "tiny", none) is None
    assert _init_source("quadruped-walk", "x.safetensors", "small", none) == "x.safetensors"
    saved = tmp_path / "run" / "config.json"
    saved.parent.mkdir()
    saved.write_text(json.dumps({"task": "quadruped-walk", "init_from": "first.safetensors"}))
    assert _init_source("quadruped-walk", None, "small", saved) == "first.safetensors"


def test_a_shaped_target_speed_scores_run_like_walk_and_only_where_a_task_has_one(tmp_path):
    from founder_gym.experts.train import make_state_env

    walk, run = make_state_env("stickman-walk", seed=3), make_state_env("stickman-run", seed=3)
    run.unwrapped.set_target_speed(1.0)  # stickman-walk's own target speed
    walk.reset(seed=5), run.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(30):
        action = rng.uniform(-1, 1, walk.action_space.shape).astype(np.float32)
        (_, r_walk, *_), (_, r_run, *_) = walk.step(action), run.step(action)
        assert r_run == pytest.approx(r_walk)
    # the quadruped's run at its walk's speed (dm_control's desired_speed 0.5) is its walk
    q_walk, q_run = make_state_env("quadruped-walk"), make_state_env("quadruped-run")
    q_run.unwrapped.set_target_speed(0.5)
    q_walk.reset(seed=2), q_run.reset(seed=2)
    for _ in range(20):
        action = rng.uniform(-1, 1, q_walk.action_space.shape).astype(np.float32)
        (_, r_walk, *_), (_, r_run, *_) = q_walk.step(action), q_run.step(action)
        assert r_run == pytest.approx(r_walk)
    for no_speed in ("cheetah-run", "quadruped-stand"):
        with pytest.raises(ValueError, match=f"{no_speed} has no target speed"):
            make_state_env(no_speed).unwrapped.set_target_speed(2.0)
    with pytest.raises(ValueError, match="positive number of m/s"):
        run.unwrapped.set_target_speed(0.0)
    with pytest.raises(ValueError, match="train_move_speed must be a positive number"):
        ExpertConfig(train_move_speed=-1.0)
    # a run with the shaped reward trains, and a resume may not change its target speed
    # (the buffer's rewards are the old target's)
    config = preset("tiny", steps=400, checkpoint_every=200, learning_starts=200)
    shaped = replace(config, train_move_speed=1.0)
    report = train_expert("stickman-run", tmp_path / "run", shaped, progress=False)
    assert report.steps == 400
    saved = json.loads((tmp_path / "run" / "config.json").read_text())["config"]
    assert saved["train_move_speed"] == 1.0
    with pytest.raises(CheckpointError, match="only steps"):
        train_expert(
            "stickman-run",
            tmp_path / "run",
            replace(shaped, steps=600, train_move_speed=2.0),
            progress=False,
        )


def _cheetah_on_one_foot(env, pitch: float, rootz: float) -> float:
    """The env's stand reward with the cheetah put on one end (pitch +pi/2: nose down)."""
    physics, task = env.unwrapped.physics, env.unwrapped._dmc.task
    with physics.reset_context():
        physics.named.data.qpos["rooty"] = pitch
        physics.named.data.qpos["rootz"] = rootz
    return float(task.get_reward(physics))


def test_a_shaped_low_foot_scores_only_the_stand_on_that_foot(tmp_path):
    from founder_gym.experts.train import make_state_env

    env = make_state_env("cheetah-stand", seed=0)
    env.reset(seed=0)
    # the lower foot about 0.1 m above the floor, the other more than 1 m
    handstand, back_stand = (np.pi / 2, -0.11), (-np.pi / 2, 0.02)
    assert _cheetah_on_one_foot(env, *handstand) == pytest.approx(1.0)  # the task: either
    assert _cheetah_on_one_foot(env, *back_stand) == pytest.approx(1.0)
    env.unwrapped.set_low_foot("bfoot")
    assert _cheetah_on_one_foot(env, *handstand) < 0.05
    assert _cheetah_on_one_foot(env, *back_stand) == pytest.approx(1.0)
    assert make_state_env("cheetah-stand").unwrapped._dmc.task.low_foot is None  # per env
    with pytest.raises(ValueError, match="cheetah-run has no low foot"):
        make_state_env("cheetah-run").unwrapped.set_low_foot("bfoot")
    with pytest.raises(ValueError, match="low foot must be one of"):
        env.unwrapped.set_low_foot("tail")
    with pytest.raises(ValueError, match="train_low_foot must be"):
        ExpertConfig(train_low_foot="tail")
    from founder_gym.experts.config import task_config

    assert task_config("cheetah-stand").train_low_foot == "bfoot"
    assert task_config("cheetah-run").train_low_foot is None
    # a training run applies it (and records it)
    config = preset("tiny", steps=200, checkpoint_every=200, learning_starts=100)
    train_expert(
        "cheetah-stand", tmp_path / "run", replace(config, train_low_foot="bfoot"), progress=False
    )
    saved = json.loads((tmp_path / "run" / "config.json").read_text())["config"]
    assert saved["train_low_foot"] == "bfoot"


def test_a_shaped_still_speed_pays_a_stand_in_place_more_than_a_moving_one():
    from founder_gym.experts.train import make_state_env

    env = make_state_env("cheetah-stand", seed=0)
    env.reset(seed=0)
    physics, task = env.unwrapped.physics, env.unwrapped._dmc.task

    def stand_at(speed: float) -> float:  # on the back foot, moving forward at speed m/s
        with physics.reset_context():
            physics.named.data.qpos["rooty"] = -np.pi / 2
            physics.named.data.qpos["rootz"] = 0.02
            physics.named.data.qvel["rootx"] = speed
        return float(task.get_reward(physics))

    assert stand_at(0.0) == pytest.approx(stand_at(1.5))  # the task's reward: any speed
    env.unwrapped.set_still_speed(0.2)
    assert stand_at(0.0) == pytest.approx(1.0)
    assert stand_at(0.1) == pytest.approx(1.0)
    assert 0.5 <= stand_at(1.5) < 0.6  # the moving share, and little of the stillness term
    assert make_state_env("cheetah-stand").unwrapped._dmc.task.still_speed is None  # per env
    with pytest.raises(ValueError, match="cheetah-run has no still speed"):
        make_state_env("cheetah-run").unwrapped.set_still_speed(0.2)
    with pytest.raises(ValueError, match="still speed must be a positive"):
        env.unwrapped.set_still_speed(0.0)
    with pytest.raises(ValueError, match="train_still_speed must be"):
        ExpertConfig(train_still_speed=-1.0)


def test_a_shaped_stand_power_pays_a_hunched_stickman_less_and_only_the_stickman(tmp_path):
    from founder_gym.experts.train import make_state_env

    env = make_state_env("stickman-run", seed=0)
    env.reset(seed=0)
    physics, task = env.unwrapped.physics, env.unwrapped._dmc.task

    def reward_at(height: float, pitch: float) -> float:
        with physics.reset_context():
            physics.named.data.qpos["rootz"] = height - 1.3  # the torso body starts at 1.3
            physics.named.data.qpos["rooty"] = pitch
        return float(task.get_reward(physics))

    upright, hunched = reward_at(1.3, 0.0), reward_at(0.9, 0.8)
    env.unwrapped.set_stand_power(3)
    assert reward_at(1.3, 0.0) == pytest.approx(upright)  # a full stand term stays 1
    assert reward_at(0.9, 0.8) < 0.5 * hunched
    assert make_state_env("stickman-run").unwrapped._dmc.task.stand_power == 1.0  # per env
    with pytest.raises(ValueError, match="walker-run has no stand power"):
        make_state_env("walker-run").unwrapped.set_stand_power(3)
    with pytest.raises(ValueError, match="stand power must be a number >= 1"):
        env.unwrapped.set_stand_power(0.5)
    with pytest.raises(ValueError, match="train_stand_power must be"):
        ExpertConfig(train_stand_power=0.0)
    with pytest.raises(ValueError, match="stop_at must be a positive"):
        ExpertConfig(stop_at=-0.5)
    config = preset("tiny", steps=200, checkpoint_every=200, learning_starts=100)
    train_expert(
        "stickman-run", tmp_path / "run", replace(config, train_stand_power=2.0), progress=False
    )
    saved = json.loads((tmp_path / "run" / "config.json").read_text())["config"]
    assert saved["train_stand_power"] == 2.0


def test_the_train_command_records_the_shaping_and_stop_it_is_given(tmp_path):
    run = tmp_path / "run"
    args = ["expert", "train", "stickman-stand", "--preset", "tiny", "--steps", "1000"]
    args += ["--run", str(run), "--stop-at", "0.9", "--train-stand-power", "2"]
    assert main(args) == 0
    saved = json.loads((run / "config.json").read_text())["config"]
    assert saved["stop_at"] == 0.9 and saved["train_stand_power"] == 2.0
