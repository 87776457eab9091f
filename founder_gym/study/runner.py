"""Running a study's jobs (:func:`run_jobs`): each a ``founder-gym`` subprocess, at most
``parallel`` side by side with one thread each, a solo job alone with every thread.

A job whose ``done`` files exist is kept, not rerun, so a stopped study continues where it
left off when the same command is run again. A job that fails (non-zero exit) is reported
with its log; the jobs that wait for it are left out, every other job still runs. Each
ended job appends a line to ``ROOT/jobs.jsonl`` (name, status, seconds). A study stopped
by Ctrl-C or SIGTERM stops its running jobs too (their checkpoints let them resume).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from founder_gym.study.plan import Job, check_plan

JOBS_LOG = "jobs.jsonl"
POLL_S = 0.2
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS")
STOP_WAIT_S = 10.0  # a stopped study waits this long for each job to end, then kills it


@dataclass
class RunSummary:
    """What a run of the jobs did: names of the jobs ``kept`` (done before), ``ran``,
    ``failed`` (with their logs) and ``blocked`` (waiting for a failed one), and the
    seconds each job that ran took."""

    kept: list[str] = field(default_factory=list)
    ran: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    blocked: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failed and not self.blocked


def _raise_on_term(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def log_name(job: Job) -> str:
    """The file name of ``job``'s log under ``ROOT/logs``."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in job.name) + ".log"


def _start(job: Job, logs: Path, threads: int) -> tuple[subprocess.Popen, Path, float]:
    env = dict(os.environ)
    env.update(dict.fromkeys(THREAD_VARIABLES, str(threads)))
    env.setdefault("MUJOCO_GL", "egl")
    log = logs / log_name(job)
    command = [sys.executable, "-m", "founder_gym.cli.main", *job.argv]
    with log.open("w") as out:
        out.write("$ founder-gym " + " ".join(job.argv) + "\n")
        out.flush()
        proc = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT, env=env)
    return proc, log, time.perf_counter()


def run_jobs(
    jobs: list[Job],
    root: str | Path,
    parallel: int = 2,
    cores: int | None = None,
    progress: bool = True,
) -> RunSummary:
    """Run ``jobs`` (see the module doc); logs under ``root/logs``.

    Args:
        jobs: from :func:`founder_gym.study.plan.plan_study`.
        root: the study folder.
        parallel: jobs side by side (one thread each).
        cores: threads of a solo job (default: ``parallel``).
        progress: a progress bar over the jobs.

    Raises:
        ValueError: a plan whose waits are not in order (:func:`check_plan`).
    """
    check_plan(jobs)
    if parallel < 1:
        raise ValueError(f"parallel must be >= 1, got {parallel}")
    root = Path(root)
    logs = root / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    summary = RunSummary()
    ended: set[str] = set()  # ended well (kept or ran)
    waiting = list(jobs)
    running: dict[str, tuple[Job, subprocess.Popen, Path, float]] = {}
    bar = tqdm(total=len(jobs), desc="study", unit="job", disable=not progress)
    previous = None
    if threading.current_thread() is threading.main_thread():
        # SIGTERM ends the study like Ctrl-C: through the ``finally`` that stops the jobs
        previous = signal.signal(signal.SIGTERM, _raise_on_term)

    def record(job: Job, status: str, seconds: float) -> None:
        with (root / JOBS_LOG).open("a") as out:
            out.write(json.dumps({"job": job.name, "status": status, "seconds": seconds}) + "\n")
        bar.update(1)

    def drop_blocked() -> None:
        bad = set(summary.failed) | set(summary.blocked)
        for job in list(waiting):
            if any(a in bad for a in job.after):
                waiting.remove(job)
                summary.blocked.append(job.name)
                bad.add(job.name)
                bar.update(1)

    try:
        while waiting or running:
            for name, (job, proc, log, began) in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[name]
                seconds = time.perf_counter() - began
                if proc.returncode == 0:
                    ended.add(name)
                    summary.ran.append(name)
                    summary.seconds[name] = seconds
                    record(job, "ran", seconds)
                else:
                    summary.failed[name] = str(log)
                    record(job, f"failed ({proc.returncode})", seconds)
                    bar.write(f"failed: {name} (exit {proc.returncode}); see {log}")
            drop_blocked()
            for job in list(waiting):
                if not all(a in ended for a in job.after):
                    continue
                if job.is_done():
                    waiting.remove(job)
                    ended.add(job.name)
                    summary.kept.append(job.name)
                    record(job, "kept", 0.0)
                    continue
                solo_running = any(j.solo for j, *_ in running.values())
                if job.solo and running:
                    # a solo job that may start waits for the lanes to empty, and no job
                    # listed after it starts meanwhile (it would starve: each solo job
                    # trains stages that the jobs after it wait for)
                    break
                if solo_running or len(running) >= parallel:
                    continue
                waiting.remove(job)
                bar.set_postfix_str(job.name)
                threads = (cores or parallel) if job.solo else 1
                proc, log, began = _start(job, logs, threads)
                running[job.name] = (job, proc, log, began)
            if (
                waiting
                and not running
                and not any(all(a in ended for a in j.after) for j in waiting)
            ):
                raise RuntimeError(f"no job can start: {[j.name for j in waiting]}")
            time.sleep(POLL_S if running else 0)
    finally:
        for _, proc, *_ in running.values():  # interrupted: stop the children
            proc.terminate()
        for _, proc, *_ in running.values():
            try:
                proc.wait(timeout=STOP_WAIT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        bar.close()
    return summary
