"""Collection jobs fanned out over a Ray cluster (``founder-gym collect --backend ray``).

Every job of :func:`founder_gym.data.collect.plan_jobs` becomes one Ray task on one CPU
that streams its finished episodes back as they end (a Ray streaming generator); the
collector writes them, alone, in job order. So a dataset collected this way holds the same
episodes in the same files as ``--backend local`` with the same worker count and seed, and
an interrupted collection resumes the same way (each source's written steps are counted
and only the rest is planned).

Random and expert jobs need nothing but founder-gym installed on the workers (the shipped
experts are package data); explore jobs write and read their model under the dataset
folder, so they need it on a filesystem every worker shares.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from founder_gym.common.ray_cluster import ray_session
from founder_gym.data.episode import Episode

WORKER_TORCH_THREADS = 1  # one intra-op thread per task: K tasks on K cores
STREAM_BUFFER = 2  # episodes a task holds ahead of what it has handed to Ray
_END = object()


def job_stream(
    job: Any,
    out: Path,
    config: Any,
    env_kwargs: dict[str, Any] | None,
    experts: Any,
) -> Iterator[Episode]:
    """Run one collection job, yielding its episodes as they finish (the Ray task body;
    :func:`~founder_gym.data.collect.run_job` hands episodes to a callback, so it runs in a
    thread beside this generator)."""
    import torch

    from founder_gym.data.collect import run_job

    torch.set_num_threads(WORKER_TORCH_THREADS)
    handoff: queue.Queue = queue.Queue(maxsize=STREAM_BUFFER)

    def body() -> None:
        try:
            run_job(job, out, handoff.put, config, env_kwargs, experts)
        except BaseException as error:  # re-raised in the generator, on Ray's side
            handoff.put(error)
        handoff.put(_END)

    thread = threading.Thread(target=body, daemon=True)
    thread.start()
    while (item := handoff.get()) is not _END:
        if isinstance(item, BaseException):
            raise item
        yield item
    thread.join()


def run_jobs_on_ray(
    jobs: list[Any],
    out: Path,
    config: Any,
    workers: int,
    write: Callable[[Episode], None],
    env_kwargs: dict[str, Any] | None = None,
    experts: Any = None,
    address: str | None = None,
) -> None:
    """Run ``jobs`` as Ray tasks (one CPU each, as many at once as the cluster has CPUs)
    and ``write`` every episode here, job after job in the order given."""
    with ray_session(workers, address) as ray:
        task = ray.remote(num_cpus=1, num_returns="streaming")(job_stream)
        streams = [task.remote(job, out, config, env_kwargs, experts) for job in jobs]
        for stream in streams:
            for ref in stream:
                write(ray.get(ref))
