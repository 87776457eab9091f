"""``founder-gym collect``: fill a dataset directory from a list of parts, resumably.

Every part (policy, task, transitions) is cut into jobs; jobs run in this process or in
``workers`` processes, and every finished episode is written by this process alone (so
episode ids stay contiguous). Rerunning the same command after an interruption counts what
each source already holds and collects only the rest.

- ``random`` and ``expert`` parts are split across the workers, each piece with its own
  seed: the episodes (the dataset's content digest) depend on the worker count, so a
  recollection matches only with the same ``workers``. Expert episodes come from
  the shipped experts (or ``experts_dir``) at stages of increasing competence with action
  noise (:mod:`founder_gym.data.expert_rollout`); ``train_experts`` first trains the
  domain's RL experts on the state into ``DATASET/experts/runs/`` (resumable) and records
  from their snapshots.
- ``explore`` parts train an RND-rewarded SAC (PPO for integer actions) while recording;
  its checkpoint, ``experts/{task}-explore.safetensors`` with its ``.json`` record, is
  read weights-only (see :func:`founder_gym.data.policies.save_sb3_expert`; a legacy ``.zip`` there is never
  unpickled).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
from tqdm import tqdm

from founder_gym.common.ray_cluster import check_backend
from founder_gym.data.episode import Episode
from founder_gym.data.expert_rollout import ExpertMix, run_expert
from founder_gym.data.experts import EXPERT_SUFFIX
from founder_gym.data.policies import PolicyConfig, run_random, run_sb3
from founder_gym.data.recipes import Part
from founder_gym.data.recorder import EpisodeRecorder
from founder_gym.data.storage import DatasetWriter, steps_by_source
from founder_gym.experts.load import load_expert
from founder_gym.tasks import get_task, tasks_of_domain

POLICIES = ("random", "explore", "expert")
EXPERTS_DIR = "experts"
# DIR/COLLECT_LOG: one line per collect run (recipe, workers, steps, seconds)
COLLECT_LOG = "collect_runs.jsonl"
QUEUE_TIMEOUT_S = 1.0
WORKER_TORCH_THREADS = 1


@dataclass(frozen=True)
class Job:
    """A piece of a part that one process collects."""

    part: Part
    steps: int
    seed: int
    chunk: int = 0


@dataclass
class CollectReport:
    """What a collection run did."""

    steps_written: int = 0
    episodes_written: int = 0
    seconds: float = 0.0
    total_steps: int = 0
    sources: dict[tuple[str, str], int] = field(default_factory=dict)

    @property
    def steps_per_second(self) -> float:
        """Transitions written per second of wall time."""
        return self.steps_written / max(self.seconds, 1e-9)


def _check_part(domain: str, part: Part) -> None:
    if part.policy not in POLICIES:
        raise ValueError(f"unknown policy {part.policy!r}; choose one of {POLICIES}")
    spec = get_task(part.task)
    if spec.domain != domain:
        raise ValueError(f"task {part.task!r} belongs to domain {spec.domain!r}, not {domain!r}")
    if part.steps < 1:
        raise ValueError(f"steps must be positive, got {part.steps} for {part}")


def plan_jobs(
    parts: list[Part], existing: dict[tuple[str, str], int], workers: int, seed: int
) -> list[Job]:
    """Jobs for what the parts still miss; random parts are split across workers."""
    jobs = []
    claimed: dict[tuple[str, str], int] = {}
    for part in parts:
        key = (part.policy, part.task)
        have = existing.get(key, 0) - claimed.get(key, 0)
        claimed[key] = claimed.get(key, 0) + min(max(have, 0), part.steps)
        missing = part.steps - max(have, 0)
        if missing <= 0:
            continue
        # A fresh seed per resume round, so resumed random episodes are new ones.
        base = zlib.crc32(f"{seed}/{part.policy}/{part.task}/{existing.get(key, 0)}".encode())
        pieces = 1 if part.policy == "explore" else workers  # explore trains one model
        share = -(-missing // pieces)
        for chunk in range(pieces):
            steps = min(share, missing - chunk * share)
            if steps > 0:
                jobs.append(Job(part, steps, (base + 7919 * chunk) % (2**31), chunk))
    return jobs


@dataclass(frozen=True)
class ExpertSource:
    """Where expert episodes come from: ``folder`` of ``{task}-{stage}.safetensors`` files
    (None: the shipped experts) and the stage/noise ``mix``."""

    folder: str | None = None
    mix: ExpertMix = field(default_factory=ExpertMix)


def run_job(
    job: Job,
    out: Path,
    sink: Callable[[Episode], None],
    config: PolicyConfig,
    env_kwargs: dict[str, Any] | None = None,
    experts: ExpertSource | None = None,
) -> None:
    """Collect one job, handing each finished episode to ``sink``."""
    part = job.part
    env = gym.make(get_task(part.task).env_id, all_tasks=True, **(env_kwargs or {}))
    source = {"policy": part.policy, "task": part.task}
    recorder = EpisodeRecorder(env.unwrapped, source, sink)
    experts = experts or ExpertSource()
    try:
        if part.policy == "random":
            run_random(recorder, job.steps, config, job.seed)
        elif part.policy == "expert":
            run_expert(recorder, job.steps, experts.mix, job.seed, experts.folder)
        else:
            model_path = out / EXPERTS_DIR / f"{part.task}-explore{EXPERT_SUFFIX}"
            run_sb3(recorder, job.steps, config, job.seed, model_path, intrinsic=True)
    finally:
        recorder.close()


def train_domain_experts(parts: list[Part], out: Path, progress: bool = True) -> str:
    """Train (or finish) the RL expert of every trained-expert task of ``parts`` in
    ``out/experts/runs/{task}`` with its step budget and export its stages to
    ``out/experts``; returns that folder (for :class:`ExpertSource`)."""
    from founder_gym.experts.config import task_config
    from founder_gym.experts.load import expert_kind
    from founder_gym.experts.store import export_stages
    from founder_gym.experts.train import train_expert

    folder = out / EXPERTS_DIR
    for task in dict.fromkeys(p.task for p in parts if p.policy == "expert"):
        if expert_kind(task) != "trained":
            continue
        run = folder / "runs" / task
        train_expert(task, run, task_config(task), progress=progress)
        export_stages(run, task, folder, half=False)
    return str(folder)


def _worker(
    job: Job,
    out: Path,
    config: PolicyConfig,
    channel: mp.Queue,
    parent: int,
    env_kwargs: dict[str, Any] | None,
    experts: ExpertSource | None,
) -> None:
    import torch

    # One intra-op thread per worker process: K workers on K cores do not oversubscribe.
    torch.set_num_threads(WORKER_TORCH_THREADS)

    def sink(episode: Episode) -> None:
        _send(channel, ("episode", episode), parent)

    run_job(job, out, sink, config, env_kwargs, experts)
    _send(channel, ("done", job.chunk), parent)


def _send(channel: mp.Queue, message: tuple[str, Any], parent: int) -> None:
    """Put ``message`` on the collector's queue; exit the worker once ``parent`` has died.

    The put has a timeout, so a worker blocked on a full queue that nobody drains any more
    (its collector was killed) notices and exits instead of waiting forever.
    """
    while True:
        if os.getppid() != parent:  # the collector died: stop, it cannot write any more
            os._exit(1)
        try:
            channel.put(message, timeout=QUEUE_TIMEOUT_S)
            return
        except queue.Full:
            continue


def collect(
    domain: str,
    parts: list[Part],
    out: str | Path,
    workers: int = 1,
    seed: int = 0,
    image_size: int = 64,
    config: PolicyConfig | None = None,
    progress: bool = True,
    env_kwargs: dict[str, Any] | None = None,
    experts: ExpertSource | None = None,
    train_experts: bool = False,
    backend: str = "local",
    address: str | None = None,
) -> CollectReport:
    """Collect ``parts`` into the dataset at ``out`` (created, or resumed).

    ``env_kwargs`` go to every ``gym.make`` (e.g. ``{"image_size": 32}`` for small images;
    the dataset's ``image_size`` must match). ``experts`` says where expert episodes come
    from (default: the shipped experts); ``train_experts`` trains them first (see
    :func:`train_domain_experts`). ``backend="ray"`` runs the jobs as tasks of a Ray
    cluster (``address``, default a local instance of ``workers`` CPUs;
    :mod:`founder_gym.data.ray_collect`), writing the same episodes as the local backend.

    Raises:
        ValueError: a bad part, worker count, or a dataset of another domain at ``out``.
        CheckpointError: an expert part whose expert file is missing or unreadable.
    """
    config = config or PolicyConfig()
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    check_backend(backend)
    tasks_of_domain(domain)
    for part in parts:
        _check_part(domain, part)
    out = Path(out)
    probe = gym.make(get_task(parts[0].task).env_id, **(env_kwargs or {}))
    action_space = probe.action_space
    probe.close()
    writer = DatasetWriter.open(out, domain, image_size, action_space)
    experts = experts or ExpertSource()
    if train_experts:
        experts = ExpertSource(train_domain_experts(parts, out, progress), experts.mix)
    jobs = plan_jobs(parts, steps_by_source(out), workers, seed)
    for job in jobs:  # a missing expert file fails here, before any worker starts
        if job.part.policy == "expert":
            load_expert(job.part.task, "final", folder=experts.folder)
    report = CollectReport()
    start = time.perf_counter()
    bar = tqdm(
        total=sum(j.steps for j in jobs),
        unit="step",
        desc=f"collect {domain}",
        disable=not progress,
    )

    def write(episode: Episode) -> None:
        writer.write(episode)
        report.steps_written += episode.length
        report.episodes_written += 1
        bar.update(episode.length)
        bar.set_postfix(frames_per_s=f"{report.steps_written / (time.perf_counter() - start):.0f}")

    try:
        if backend == "ray":
            from founder_gym.data.ray_collect import run_jobs_on_ray

            run_jobs_on_ray(jobs, out, config, workers, write, env_kwargs, experts, address)
        elif workers == 1:
            for job in jobs:
                run_job(job, out, write, config, env_kwargs, experts)
        else:
            _run_parallel(jobs, out, config, workers, write, env_kwargs, experts)
    finally:
        bar.close()
    report.seconds = time.perf_counter() - start
    report.total_steps = int(writer.metadata["total_steps"])
    report.sources = steps_by_source(out)
    return report


def _run_parallel(
    jobs: list[Job],
    out: Path,
    config: PolicyConfig,
    workers: int,
    write: Callable[[Episode], None],
    env_kwargs: dict[str, Any] | None = None,
    experts: ExpertSource | None = None,
) -> None:
    context = mp.get_context("spawn")
    channel = context.Queue(maxsize=4 * workers)
    pending = sorted(jobs, key=lambda j: -j.steps)
    running: dict[int, tuple[mp.Process, Job]] = {}
    parent = os.getpid()
    try:
        while pending or running:
            while pending and len(running) < workers:
                job = pending.pop(0)
                proc = context.Process(
                    target=_worker,
                    args=(job, out, config, channel, parent, env_kwargs, experts),
                    daemon=True,
                )
                proc.start()
                running[proc.pid] = (proc, job)
            try:
                kind, payload = channel.get(timeout=QUEUE_TIMEOUT_S)
            except queue.Empty:
                kind, payload = "idle", None
            if kind == "episode":
                write(payload)
            for pid, (proc, job) in list(running.items()):
                if not proc.is_alive():
                    proc.join()
                    if proc.exitcode != 0:
                        raise RuntimeError(
                            f"collection worker for {job.part} failed (exit code {proc.exitcode})"
                        )
                    running.pop(pid)
        while True:  # episodes sent just before the workers exited
            try:
                kind, payload = channel.get_nowait()
            except queue.Empty:
                break
            if kind == "episode":
                write(payload)
    finally:
        for proc, _ in running.values():
            proc.terminate()
