"""Joining (or starting) a Ray cluster for ``--backend ray`` collection and evaluation.

Ray is an optional extra (``pip install founder-gym[distributed]``); nothing else in the
package imports it. ``address`` is a running cluster's (``ray start --head`` prints it, or
``auto``); without one a local instance with ``workers`` CPUs is started in this process
and stopped again by :func:`ray_session`.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator
from typing import Any

BACKENDS = ("local", "ray")
ADDRESS_ENV = "RAY_ADDRESS"
# Ray starts its workers at niceness 15: beside any busy process they starve (importing
# torch took 67 s instead of 5 beside two training processes, measured). A local instance
# runs them at the priority of the local backend's worker processes.
LOCAL_SYSTEM_CONFIG = {"worker_niceness": 0}
log = logging.getLogger("founder_gym")


def check_backend(backend: str) -> str:
    """``backend`` if it is one of :data:`BACKENDS`, else ``ValueError`` naming it."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    return backend


def import_ray() -> Any:
    """The ``ray`` module, or an ``ImportError`` saying how to install it."""
    try:
        import ray
    except ImportError as error:
        raise ImportError(
            "the ray backend needs Ray: pip install 'founder-gym[distributed]'"
        ) from error
    return ray


@contextlib.contextmanager
def ray_session(workers: int, address: str | None = None) -> Iterator[Any]:
    """``ray`` connected to ``address`` (default ``$RAY_ADDRESS``) or to a new local
    instance of ``workers`` CPUs; a local instance started here is shut down on exit.

    Raises:
        ValueError: ``workers < 1``.
        ImportError: Ray is not installed.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    ray = import_ray()
    address = address or os.environ.get(ADDRESS_ENV) or None
    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                log_to_driver=False,
                _system_config=LOCAL_SYSTEM_CONFIG,
            )
        log.info("ray: %s", ray.cluster_resources())
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()
