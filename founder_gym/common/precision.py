"""The numeric precision a trained stage runs in, chosen by the machine.

``precision="auto"`` (every stage's default) runs a short probe the first time a process
needs it: the same small workload (a 3x3 convolution and a matrix product of the sizes the
stages use) timed in fp32 and under bf16 autocast on the stage's device. bf16 is chosen where
it is at least :data:`BF16_MIN_SPEEDUP` times faster (CPUs with AMX / AVX-512 BF16, recent
GPUs), fp32 elsewhere (AVX2-only CPUs emulate bf16, 20-100x slower). The probe's answer is
kept for the process and in a small cache file keyed by device, CPU model and torch version
(``$FOUNDER_GYM_CACHE`` or ``~/.cache/founder_gym/precision.json``), so every stage and every
later run on the machine makes the same choice without probing again.

torch is imported only where a probe or autocast needs it, so the command line reads
:data:`PRECISIONS` without loading torch. ``FOUNDER_GYM_PRECISION=fp32|bf16`` overrides what ``auto`` resolves to (the test suite pins
fp32 so its numbers do not depend on the machine). ``fp32`` and ``bf16`` given explicitly
are used as given.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import torch

PRECISIONS = ("auto", "fp32", "bf16")
ENV_OVERRIDE = "FOUNDER_GYM_PRECISION"
CACHE_ENV = "FOUNDER_GYM_CACHE"
BF16_MIN_SPEEDUP = 1.2  # bf16 must beat fp32 by this factor to be chosen (probe noise margin)
PROBE_REPEATS = 3  # timed repetitions of the probe workload (the best one counts)
PROBE_CONV = (8, 32, 32, 32)  # (N, C, H, W) of the probe's convolution input
PROBE_MATMUL = 512  # side of the probe's square matrix product
WORKLOAD_PROBE_FLOOR = 0.5  # a stage's own step is only timed in bf16 above this generic speedup
log = logging.getLogger("founder_gym")
_CHOICES: dict[str, Choice] = {}


@dataclass(frozen=True)
class Choice:
    """What a stage runs in.

    Attributes:
        precision: ``fp32`` or ``bf16``.
        requested: what the config asked for (``auto``, ``fp32``, ``bf16``).
        speedup: the probe's fp32 time over bf16 time (``None`` when nothing was probed).
        source: ``probe``, ``cache``, ``override`` (the environment variable) or ``config``.
    """

    precision: str
    requested: str
    speedup: float | None = None
    source: str = "config"

    def describe(self) -> str:
        """For the stage's start-up line, e.g. ``bf16 (probe 2.3x fp32)``."""
        if self.speedup is not None:
            return f"{self.precision} ({self.source} {self.speedup:.2g}x fp32)"
        if self.source == "override":
            return f"{self.precision} (${ENV_OVERRIDE})"
        return self.precision


def check_precision(value: str, where: str = "precision") -> str:
    """``value`` if it is one of :data:`PRECISIONS`, else ``ValueError`` naming it."""
    if value not in PRECISIONS:
        raise ValueError(f"{where} must be one of {PRECISIONS}, got {value!r}")
    return value


def resolve(
    requested: str,
    device: str | torch.device = "cpu",
    workload: Callable[[], None] | None = None,
    name: str = "",
) -> Choice:
    """The precision a stage asking for ``requested`` runs in on ``device``.

    Args:
        requested: ``auto``, ``fp32`` or ``bf16``.
        device: where the stage runs.
        workload: the stage's own step (forward and backward of a small real batch), timed
            in place of the generic probe where the generic probe alone would mislead (small
            convolutions can be slower in bf16 on a CPU that is faster in bf16 overall). It
            is only run when the generic probe finds bf16 within reach of fp32, so an
            emulating CPU never runs a bf16 step.
        name: the workload's name in the cache key (required with ``workload``).
    """
    import torch

    check_precision(requested)
    if requested != "auto":
        return Choice(requested, requested)
    override = os.environ.get(ENV_OVERRIDE, "").strip()
    if override:
        if override not in ("fp32", "bf16"):
            raise ValueError(f"${ENV_OVERRIDE} must be fp32 or bf16, got {override!r}")
        return Choice(override, requested, source="override")
    device = torch.device(device)
    key = _device_key(device)
    if key not in _CHOICES:
        _CHOICES[key] = _cached_or_probed(key, lambda: probe_speedup(device))
    generic = _CHOICES[key]
    if workload is None or generic.speedup is None or generic.speedup < WORKLOAD_PROBE_FLOOR:
        return generic
    if not name:
        raise ValueError("resolve: a workload needs a name for the probe cache")
    key = f"{key}|{name}"
    if key not in _CHOICES:
        _CHOICES[key] = _cached_or_probed(key, lambda: _time_workload(workload, device))
    return _CHOICES[key]


def autocast(precision: str | Choice, device: str | torch.device = "cpu"):
    """The autocast context of ``precision`` (resolved ``fp32``/``bf16``) on ``device``."""
    import torch

    name = precision.precision if isinstance(precision, Choice) else precision
    if name == "auto":
        name = resolve(name, device).precision
    if name == "bf16":
        return torch.autocast(torch.device(device).type, dtype=torch.bfloat16)
    return contextlib.nullcontext()


def probe_speedup(device: torch.device) -> float:
    """fp32 time over bf16-autocast time of the probe workload on ``device``.

    The bf16 side is stopped early once it is already slower than fp32 (an emulating CPU
    would otherwise take seconds), so the probe costs well under a second everywhere.
    """
    import torch

    gen = torch.Generator().manual_seed(0)
    images = torch.randn(*PROBE_CONV, generator=gen).to(device)
    kernel = torch.randn(PROBE_CONV[1], PROBE_CONV[1], 3, 3, generator=gen).to(device)
    a = torch.randn(PROBE_MATMUL, PROBE_MATMUL, generator=gen).to(device)

    def work() -> None:
        torch.nn.functional.conv2d(images, kernel, padding=1).sum().item()
        (a @ a).sum().item()

    def best_time(context_fn, budget: float | None) -> float:
        times = []
        for _ in range(PROBE_REPEATS + 1):  # the first run warms up
            with context_fn():
                start = time.perf_counter()
                work()
                times.append(time.perf_counter() - start)
            if budget is not None and times[-1] > budget:
                return times[-1]
        return min(times[1:])

    fp32 = best_time(contextlib.nullcontext, None)
    bf16 = best_time(lambda: torch.autocast(device.type, dtype=torch.bfloat16), 4 * fp32)
    return fp32 / max(bf16, 1e-9)


def _time_workload(workload: Callable[[], None], device: torch.device) -> float:
    """fp32 time over bf16-autocast time of ``workload`` (best of a few after a warm-up)."""
    import torch

    def best(context_fn) -> float:
        times = []
        for _ in range(PROBE_REPEATS):
            with context_fn():
                start = time.perf_counter()
                workload()
                times.append(time.perf_counter() - start)
        return min(times[1:]) if len(times) > 1 else times[0]

    rng = torch.random.get_rng_state()  # the probe leaves the stage's random stream as it was
    try:
        fp32 = best(contextlib.nullcontext)
        bf16 = best(lambda: torch.autocast(device.type, dtype=torch.bfloat16))
    finally:
        torch.random.set_rng_state(rng)
    return fp32 / max(bf16, 1e-9)


def _device_key(device: torch.device) -> str:
    import torch

    name = torch.cuda.get_device_name(device) if device.type == "cuda" else cpu_model()
    return f"{device.type}|{name}|torch {torch.__version__}|threads {torch.get_num_threads()}"


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _cache_file() -> Path:
    root = os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "founder_gym"
    return Path(root) / "precision.json"


def _cached_or_probed(key: str, probe: Callable[[], float]) -> Choice:
    path = _cache_file()
    try:
        cache = json.loads(path.read_text())
    except (OSError, ValueError):
        cache = {}
    if not isinstance(cache, dict):
        cache = {}
    speedup = cache.get(key)
    source = "cache"
    if not isinstance(speedup, (int, float)):
        speedup = probe()
        source = "probe"
        cache[key] = speedup
        try:  # a read-only home only costs the next process a probe
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".tmp{os.getpid()}")
            tmp.write_text(json.dumps(cache, indent=1))
            tmp.replace(path)
        except OSError:
            pass
    precision = "bf16" if speedup >= BF16_MIN_SPEEDUP else "fp32"
    choice = Choice(precision, "auto", float(speedup), source)
    log.info("precision auto -> %s on %s", choice.describe(), key)
    return choice
