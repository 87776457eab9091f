"""A study as a list of jobs: each a ``founder-gym`` command, the files that say it is done,
and the jobs it waits for (:func:`plan_study`).

Folders of a study ``ROOT`` (default ``runs/study/{domain}``)::

    ROOT/run/                     the shared pretraining (FOUNDER's run folder)
    ROOT/agents/{name}/           one saved agent each, with eval/{task}-v0-seed0.json
    ROOT/hilp/                    HILP's shared pretraining
    ROOT/committed/{name}/        restored agents whose jobs run again (results only)
    ROOT/logs/{job}.log           each job's output

Order: the dataset; then task by task, every model-based method's agents with their
evaluations, then that task's reward-consistency table. Each method's first agent runs
alone with every core, after the first of the method before it (the first trains the shared
stages, each method's first what only it needs: GenRL's own world model and connector,
WM-CLIP's reverse map); every other agent runs side by side with the others, one thread
each, and each agent's evaluation after it. Then the universal policy, TD3 and HILP (the
first HILP agent alone before the others: its pretraining is shared) or, on a
discrete-action domain, IQL, and the report
(``ROOT/run/report.html``) at the end.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from founder_gym.study.config import StudyConfig

UNIVERSAL = "universal"


@dataclass(frozen=True)
class Job:
    """One command of the study.

    Attributes:
        name: unique, readable (``learn genrl cheetah-run seed1``); its log's name.
        argv: the ``founder-gym`` arguments.
        done: files whose existence means the job is done (empty: always run it; such
            commands are quick or resume by themselves).
        after: names of the jobs that must have ended first.
        solo: runs with no other job beside it, with every core.
    """

    name: str
    argv: tuple[str, ...]
    done: tuple[Path, ...] = ()
    after: tuple[str, ...] = ()
    solo: bool = False

    def is_done(self) -> bool:
        return bool(self.done) and all(p.exists() for p in self.done)


@dataclass(frozen=True)
class StudyLayout:
    """Where a study's files go."""

    root: Path

    @property
    def run(self) -> Path:
        return self.root / "run"

    @property
    def agents(self) -> Path:
        return self.root / "agents"

    @property
    def hilp(self) -> Path:
        return self.root / "hilp"

    @property
    def committed(self) -> Path:
        """Committed agents kept for the results while their jobs run again (restore)."""
        return self.root / "committed"

    @property
    def logs(self) -> Path:
        return self.root / "logs"

    @property
    def prompts(self) -> Path:
        return self.root / "prompts"

    def agent(self, method: str, task: str | None, seed: int) -> Path:
        middle = f"-{task}" if task else ""
        return self.agents / f"{method}{middle}-seed{seed}"

    def video_agent(self, method: str, video: str, seed: int) -> Path:
        """A policy prompted with a prompt set's video (outside the main comparison)."""
        return self.root / "video_agents" / f"{method}-{video}-seed{seed}"


@dataclass(frozen=True)
class VideoPrompt:
    """A prompt set's video that targets some of the study's tasks."""

    kind: str
    name: str
    source_task: str
    targets: tuple[str, ...]


def video_prompts(config: StudyConfig) -> list[VideoPrompt]:
    """The videos of ``config.prompt_sets`` that target the study's tasks and that an expert
    can render (a shipped, scripted or dataset expert of the source task)."""
    from founder_gym.eval.prompt_sets import prompt_specs
    from founder_gym.eval.prompt_videos import has_expert

    found = []
    for kind in config.prompt_sets:
        for spec in prompt_specs(kind):
            targets = tuple(t for t in spec.target_tasks if t in config.task_names)
            if targets and has_expert(config.dataset_dir, spec.source_task):
                found.append(VideoPrompt(kind, spec.name, spec.source_task, targets))
    return found


def _eval_job(agent: Path, task: str, episodes: int, after: str) -> Job:
    return Job(
        f"evaluate {agent.name} {task}",
        ("evaluate", str(agent), "--task", task, "--episodes", str(episodes), "--seed", "0"),
        (agent / "eval" / f"{task}-v0-seed0.json",),
        (after,),
    )


def plan_study(config: StudyConfig, layout: StudyLayout) -> list[Job]:
    """Every job of ``config``'s study in ``layout``, in an order that respects ``after``."""
    data = str(config.dataset_dir)
    vlm = ("--model", config.vlm_weights) if config.vlm_weights else ()
    stages = tuple(f"{k}={v}" for k, v in config.stage_steps.items())
    stage_args = ("--stage-steps", *stages) if stages else ()
    common = ("--dataset", data, "--preset", config.preset)
    jobs: list[Job] = []
    start: tuple[str, ...] = ()
    if config.dataset is None:
        jobs.append(
            Job(
                "collect",
                (
                    "collect",
                    config.domain,
                    "--recipe",
                    config.recipe_name,
                    "--out",
                    data,
                    "--workers",
                    str(config.workers),
                ),
                solo=True,
            )
        )
        start = ("collect",)
    learn = ("learn", config.domain, *common, "--run", str(layout.run), *stage_args, *vlm)
    chain = start  # each method's first agent waits for the one before
    firsts: dict[str, str] = {}
    # task by task, so that a task's agents, evaluations and reward-consistency table are
    # all done before the next task's start (a stopped study leaves whole tasks behind)
    for task in config.task_names:
        for method in config.methods:
            for seed in config.seeds:
                first = firsts.get(method)
                out = layout.agent(method, task, seed)
                name = f"learn {method} {task} seed{seed}"
                argv = (*learn, "--task", task, "--reward", method, "--seed", str(seed))
                jobs.append(
                    Job(
                        name,
                        (*argv, "--out", str(out)),
                        (out / "agent.json",),
                        chain if first is None else (first,),
                        solo=first is None,
                    )
                )
                jobs.append(_eval_job(out, task, config.episodes, name))
                if first is None:
                    firsts[method], chain = name, (name,)
        if config.reward_eval and config.methods:
            jobs.append(_reward_eval_job(config, layout, task, vlm))
    if config.universal:
        for seed in config.seeds:
            out = layout.agent(UNIVERSAL, None, seed)
            name = f"learn universal seed{seed}"
            argv = (*learn, "--universal", "--seed", str(seed), "--out", str(out))
            # with no method before it, the first universal policy trains the shared stages
            alone = not config.methods and seed == config.seeds[0]
            jobs.append(Job(name, argv, (out / "agent.json",), chain, solo=alone))
            if alone:
                chain = (name,)
            jobs += [_eval_job(out, t, config.episodes, name) for t in config.task_names]
    baselines = (("td3", config.td3_steps), ("hilp", config.hilp_steps), ("iql", config.iql_steps))
    for kind, steps in baselines:
        if not steps:
            continue
        first = None
        for task in config.task_names:
            for seed in config.seeds:
                out = layout.agent(kind, task, seed)
                name = f"baseline {kind} {task} seed{seed}"
                argv = (
                    "baseline",
                    kind,
                    *common,
                    "--task",
                    task,
                    "--seed",
                    str(seed),
                    "--steps",
                    str(steps),
                    "--out",
                    str(out),
                    *vlm,
                )
                if kind == "hilp":
                    argv = (*argv, "--pretrain-dir", str(layout.hilp))
                waits = start if first is None or kind != "hilp" else (first,)
                # HILP's first agent trains the shared pretraining with every core; TD3 and
                # IQL share nothing, so none of their agents waits for the lanes to empty
                solo = first is None and kind == "hilp"
                jobs.append(Job(name, argv, (out / f"{kind}.json",), waits, solo=solo))
                jobs.append(_eval_job(out, task, config.episodes, name))
                first = first or name
    jobs += _video_jobs(config, layout, learn, chain)
    random = layout.agents / "random"
    jobs.append(
        Job(
            "baseline random",
            ("baseline", "random", "--out", str(random)),
            (random / "random.json",),
        )
    )
    jobs += [_eval_job(random, t, config.episodes, "baseline random") for t in config.task_names]
    evaluations = [j for j in jobs if j.name.startswith("evaluate ")]
    agents = dict.fromkeys(
        j.argv[1] for j in evaluations if Path(j.argv[1]).parent == layout.agents
    )
    jobs.append(
        Job(
            "report",  # RUN/report.md and .html: every stage's health, the agents, the goals
            ("report", str(layout.run), "--agents", *agents, "--html", *vlm),
            after=tuple(j.name for j in evaluations),
        )
    )
    return jobs


def _reward_eval_job(
    config: StudyConfig, layout: StudyLayout, task: str, vlm: tuple[str, ...]
) -> Job:
    """The reward-consistency table of ``task``: after that task's model-based agents,
    whose behaviours (in the shared run) it tests."""
    learnt = tuple(f"learn {m} {task} seed{s}" for m in config.methods for s in config.seeds)
    argv = ("reward-eval", str(layout.run), "--task", task, "--methods", *config.methods)
    return Job(
        f"reward-eval {task}",
        (*argv, "--episodes", str(config.episodes), *vlm),
        (layout.run / "reward_eval" / f"{task}.json",),
        learnt,
    )


def _video_jobs(
    config: StudyConfig, layout: StudyLayout, learn: tuple[str, ...], chain: tuple[str, ...]
) -> list[Job]:
    """Render each prompt set, then prompt each video method with each of its videos (a
    method without agents of its own in the study trains its stages in its first video
    job, alone, after the other methods' first agents)."""
    jobs: list[Job] = []
    videos = video_prompts(config)
    for kind in sorted({v.kind for v in videos}):
        jobs.append(
            Job(
                f"prompt-set {kind}",
                (
                    "prompt-set",
                    kind,
                    "--datasets",
                    str(config.dataset_dir.parent),
                    "--out",
                    str(layout.prompts),
                ),
                (layout.prompts / kind / "manifest.json",),
                chain,
            )
        )
    first = {m: f"learn {m} {config.task_names[0]} seed{config.seeds[0]}" for m in config.methods}
    for method in config.video_methods:
        for video in videos:
            clip = layout.prompts / video.kind / f"{video.name}.npy"
            for seed in config.seeds:
                out = layout.video_agent(method, video.name, seed)
                name = f"learn {method} video {video.name} seed{seed}"
                argv = (
                    *learn,
                    "--prompt-video",
                    str(clip),
                    "--reward",
                    method,
                    "--seed",
                    str(seed),
                    "--out",
                    str(out),
                )
                solo = method not in first
                waits = (f"prompt-set {video.kind}", *(chain if solo else (first[method],)))
                jobs.append(Job(name, argv, (out / "agent.json",), waits, solo=solo))
                jobs += [_eval_job(out, t, config.episodes, name) for t in video.targets]
                first.setdefault(method, name)
    return jobs


class SelectionError(ValueError):
    """A ``--only`` pattern that selects no job (named in the message)."""


def select_jobs(jobs: list[Job], patterns: tuple[str, ...]) -> list[Job]:
    """The jobs of ``jobs`` whose names contain one of ``patterns`` (``founder-gym study
    --only``), with every job they wait for, directly or not, in the plan's order.

    A job waited for that is done is kept by the runner without running; one that is not
    runs first, so a selection never starts a job before the stages it needs.

    Raises:
        SelectionError: an empty pattern, or one that no job's name contains.
    """
    for pattern in patterns:
        if not pattern or not any(pattern in j.name for j in jobs):
            names = ", ".join(sorted({j.name.split(" ")[0] for j in jobs}))
            raise SelectionError(
                f"--only {pattern!r} matches no job of the study (job names start with "
                f"{names}; e.g. {jobs[-2].name!r})"
            )
    by_name = {j.name: j for j in jobs}
    chosen = {j.name for j in jobs if any(p in j.name for p in patterns)}
    frontier = list(chosen)
    while frontier:
        for wait in by_name[frontier.pop()].after:
            if wait not in chosen:
                chosen.add(wait)
                frontier.append(wait)
    return [j for j in jobs if j.name in chosen]


def check_plan(jobs: list[Job]) -> None:
    """Every job's name is unique and each waits only for jobs listed before it.

    Raises:
        ValueError: a repeated name or a wait for an unknown or later job.
    """
    seen: set[str] = set()
    for job in jobs:
        if job.name in seen:
            raise ValueError(f"two jobs are named {job.name!r}")
        missing = [a for a in job.after if a not in seen]
        if missing:
            raise ValueError(f"job {job.name!r} waits for {missing}, not listed before it")
        seen.add(job.name)
