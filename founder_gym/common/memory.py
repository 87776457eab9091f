"""Giving freed heap memory back to the operating system between the items of a long loop.

PyTorch's CPU tensors of a few hundred kilobytes to a few megabytes come from glibc's heap.
A stage that processes episode after episode (clip embeddings, world-model encodings) frees
them every episode, but the heap stays fragmented and glibc does not return it: measured on
the 103k-step stickman dataset, embedding grew the process by 50 to 70 MiB an episode, to a
15.6 GB peak over 206 episodes, while the live data never exceeded 1.7 GB
(``benchmarks/stage_memory.py``). ``malloc_trim(0)`` after each episode keeps the process at
its live size.

On a C library without ``malloc_trim`` (musl, macOS, Windows) :func:`release_freed_memory`
does nothing and says so by returning False.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
from collections.abc import Callable


@functools.cache
def _malloc_trim() -> Callable[[int], int] | None:
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        trim = ctypes.CDLL(name).malloc_trim
    except (OSError, AttributeError):
        return None
    trim.argtypes = [ctypes.c_size_t]
    trim.restype = ctypes.c_int
    return trim


def release_freed_memory() -> bool:
    """Return the heap's free pages to the operating system (glibc ``malloc_trim(0)``).

    Cheap (a few milliseconds on a heap of hundreds of megabytes); call it once per episode
    in a loop over a dataset, not per batch. Returns whether the C library supports it.
    """
    trim = _malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True


def anonymous_rss_bytes() -> int | None:
    """The process's anonymous resident memory (Linux ``RssAnon``), or None elsewhere."""
    try:
        with open(f"/proc/{os.getpid()}/status") as status:
            for line in status:
                if line.startswith("RssAnon:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None
