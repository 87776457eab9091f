"""One background worker for the page's slow requests (grounding a prompt, a rollout).

A job runs in the worker thread while the server keeps answering; every job runs in the
same thread (simulators' OpenGL contexts belong to the thread that made them). One job
runs at a time:
a request while one runs is refused with :class:`BusyError` (the page says what is running and
how far it is), so that two rollouts never share the CPU or the model. A job that raises
ends in state ``error`` with its message; the worker lives on.
"""

from __future__ import annotations

import gc
import itertools
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

# The finished jobs kept for the page to read (older ones are forgotten).
KEEP_JOBS: int = 32

Progress = Callable[[int, int], None]


class BusyError(RuntimeError):
    """A job was submitted while another runs."""


@dataclass
class Job:
    """A submitted job: ``state`` is ``running``, ``done`` or ``error``; ``done`` of
    ``total`` steps so far; ``result`` (a JSON-able dict) or ``error`` (a message)."""

    id: int
    kind: str
    state: str = "running"
    done: int = 0
    total: int = 0
    result: dict[str, Any] | None = None
    error: str | None = None
    started: float = field(default_factory=time.time)
    seconds: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "kind": self.kind,
            "state": self.state,
            "done": self.done,
            "total": self.total,
            "result": self.result,
            "error": self.error,
            "seconds": self.seconds,
        }


class JobRunner:
    """Runs one job at a time in its one daemon thread.

    ``submit(kind, fn)`` starts ``fn(progress)`` (``progress(done, total)`` updates the job's
    counters) and returns the job at once; ``get(id)`` reads it.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self._jobs: dict[int, Job] = {}
        self._current: Job | None = None
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        threading.Thread(target=self._work, daemon=True, name="founder-gym-jobs").start()

    def _work(self) -> None:
        while True:
            job, fn = self._queue.get()
            self._run(job, fn)

    def submit(self, kind: str, fn: Callable[[Progress], dict[str, Any]]) -> Job:
        """Start ``fn`` in the worker thread.

        Raises:
            BusyError: another job is running (its kind and progress in the message).
        """
        with self._lock:
            running = self._current
            if running is not None:
                where = f", step {running.done}/{running.total}" if running.total else ""
                raise BusyError(
                    f"busy: job {running.id} ({running.kind}{where}) is running; "
                    "submit again when it has finished"
                )
            job = Job(next(self._ids), kind)
            self._jobs[job.id] = job
            self._current = job
            for old in sorted(self._jobs)[:-KEEP_JOBS]:
                del self._jobs[old]
        self._queue.put((job, fn))
        return job

    def _run(self, job: Job, fn: Callable[[Progress], dict[str, Any]]) -> None:
        def progress(done: int, total: int) -> None:
            job.done, job.total = done, total

        state, result, error = "error", None, None
        try:
            result, state = fn(progress), "done"
        except Exception as failure:  # shown on the page; the worker keeps serving
            error = f"{type(failure).__name__}: {failure}"
        # Free what the job left (simulators, renderers) here, in the thread that made their
        # GL contexts, not later in another one; then the job ends and the next may start.
        gc.collect()
        with self._lock:
            job.result, job.error, job.seconds = result, error, time.time() - job.started
            job.state = state
            self._current = None

    def get(self, job_id: int) -> Job | None:
        """The job of that id, or None when unknown (or forgotten)."""
        with self._lock:
            return self._jobs.get(job_id)

    def wait(self, job_id: int, timeout: float) -> Job | None:
        """Block until the job has ended or ``timeout`` seconds passed (for scripts)."""
        deadline = time.time() + timeout
        job = self.get(job_id)
        while job is not None and job.state == "running" and time.time() < deadline:
            time.sleep(0.05)
        return job
