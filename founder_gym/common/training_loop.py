"""The one resumable training loop every trained stage runs (world model, mini VLM,
grounding modules, behaviour).

A stage builds its module and optimiser, then::

    loop = TrainingLoop(out, module, optimizer, LoopSettings(steps, log_every, ...))
    start = loop.restore() if resume else loop.fresh()   # state.json of the checkpoint
    result = loop.run(step_fn)                          # step_fn(step) -> metrics

``step_fn(step)`` does one update (usually through :func:`gradient_step`) and returns its
metrics; batch ``step`` must be a function of ``step`` alone (samplers seeded by
``(seed, step)``), so a stopped and resumed run ends with the same weights as one that never
stopped. The loop owns what is the same for every stage:

* a checkpoint every ``checkpoint_every`` steps and at the end (weights, optimiser, torch
  RNG, step and the stage's ``extra_state``), written atomically
  (:mod:`founder_gym.common.training_state`);
* a progress bar, TensorBoard scalars under ``OUT/tb`` and the same scalars as JSON lines in
  ``OUT/metrics.jsonl`` (on resume, lines past the checkpoint's step are dropped);
* a stop with :class:`~founder_gym.common.errors.NonFiniteLossError` naming the term as soon
  as a metric is NaN or infinite (the last good checkpoint stays on disk);
* an optional learning-rate schedule;
* data-parallel ranks (``torchrun``, :mod:`founder_gym.common.distributed`): every rank
  starts from rank 0's weights, the logged scalars are means over ranks, and rank 0 alone
  writes the checkpoint, TensorBoard and ``metrics.jsonl``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar

import torch
from tqdm import tqdm

from founder_gym.common import distributed
from founder_gym.common.errors import NonFiniteLossError
from founder_gym.common.training_state import (
    CHECKPOINT_DIR,
    load_training_state,
    write_checkpoint,
)

METRICS_FILE = "metrics.jsonl"  # one JSON line per log step (plots and health checks read it)
TB_DIR = "tb"
log = logging.getLogger("founder_gym")
C = TypeVar("C")
Metrics = Mapping[str, "torch.Tensor | float"]


class StateDictLike(Protocol):
    """What a checkpoint stores: anything with ``state_dict`` / ``load_state_dict``."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> Any: ...


@dataclass(frozen=True)
class LoopSettings:
    """How a stage's loop runs.

    Attributes:
        steps: train up to this total step count.
        log_every: steps between logged scalars (and the last step).
        checkpoint_every: steps between checkpoints (and the last step).
        desc: the stage's name in the progress bar and in errors, e.g. ``"world model"``.
        tag: TensorBoard prefix of the scalars, e.g. ``"wm"``.
        postfix: metrics shown on the progress bar.
        log_first: also log the first step of a fresh run (step 1: the metrics of the
            untrained module, the baseline a trend is judged against).
    """

    steps: int
    log_every: int
    checkpoint_every: int
    desc: str
    tag: str
    postfix: tuple[str, ...] = ("loss",)
    log_first: bool = False

    def __post_init__(self) -> None:
        for name in ("steps", "log_every", "checkpoint_every"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{self.desc}: {name} must be an integer >= 1, got {value!r}")


@dataclass
class LoopResult:
    """What :meth:`TrainingLoop.run` did: the final ``step``, the ``steps_run`` by this call,
    their wall-clock ``seconds`` and the ``last`` logged metrics."""

    step: int
    steps_run: int
    seconds: float
    last: dict[str, float]


def check_finite(metrics: Metrics, desc: str, step: int) -> None:
    """Raise :class:`NonFiniteLossError` naming the first NaN or infinite value of ``metrics``."""
    for name, value in metrics.items():
        if torch.is_tensor(value):
            finite = bool(torch.isfinite(value.detach()).all())
        else:
            finite = math.isfinite(float(value))
        if not finite:
            number = float(value.detach().float().mean()) if torch.is_tensor(value) else value
            raise NonFiniteLossError(
                f"{desc} loss term {name!r} is {number} at step {step}; "
                "the last good checkpoint is kept"
            )


def gradient_step(
    loss: torch.Tensor,
    parameters: list[torch.nn.Parameter],
    optimizer: torch.optim.Optimizer,
    grad_clip: float | None,
    desc: str,
    step: int,
) -> torch.Tensor | None:
    """One optimiser update of ``loss``: backward, average the gradients over data-parallel
    ranks (:mod:`founder_gym.common.distributed`; nothing in one process), clip the global
    gradient norm to ``grad_clip`` (none when ``None``), step.

    Returns:
        The gradient norm before clipping (``None`` without clipping).

    Raises:
        NonFiniteLossError: the loss or the gradient norm is not finite (checked before the
            weights change).
    """
    check_finite({"total": loss}, desc, step)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    distributed.average_gradients(parameters)  # data-parallel ranks: the global batch's mean
    norm = None
    if grad_clip is not None:
        norm = torch.nn.utils.clip_grad_norm_(parameters, grad_clip)
        if not torch.isfinite(norm):
            raise NonFiniteLossError(
                f"{desc} gradient norm is {float(norm)} at step {step}; "
                "the last good checkpoint is kept"
            )
    optimizer.step()
    return norm


def resume_config(stored: C, given: C | None, desc: str) -> C:
    """The config a resumed stage trains with: the checkpoint's own (its sizes and seed made
    the weights), with the step budget of ``given`` when one is given.

    Says what it does: a warning when the budget changes, and for every other field of
    ``given`` that differs from the checkpoint's (those keep the checkpoint's value).
    """
    if given is None:
        return stored
    kept = [
        f.name
        for f in dataclasses.fields(stored)  # type: ignore[arg-type]
        if f.name != "steps" and getattr(stored, f.name) != getattr(given, f.name)
    ]
    if kept:
        values = ", ".join(f"{k}={getattr(stored, k)!r}" for k in kept)
        log.warning("%s: resuming with the checkpoint's own %s", desc, values)
    old, new = getattr(stored, "steps"), getattr(given, "steps")  # noqa: B009
    if old != new:
        log.warning("%s: step budget %d -> %d (the new budget is honoured)", desc, old, new)
    return dataclasses.replace(stored, steps=new)  # type: ignore[type-var]


class TrainingLoop:
    """The resumable loop of one stage writing into ``out``.

    Args:
        out: the stage's directory (checkpoint, ``tb/``, ``metrics.jsonl``).
        module: what the checkpoint's weights file holds.
        optimizer: its optimiser (anything with ``state_dict`` / ``load_state_dict``).
        settings: steps, logging and checkpoint cadence, names.
        progress: show a progress bar.
        lr_schedule: ``step -> learning rate`` set on every parameter group before a step.
        extra_state: ``() -> dict`` stored in ``state.json`` beside the step (e.g. a
            sampler's RNG state); :meth:`restore` returns it.
    """

    def __init__(
        self,
        out: str | Path,
        module: torch.nn.Module,
        optimizer: StateDictLike,
        settings: LoopSettings,
        progress: bool = True,
        lr_schedule: Callable[[int], float] | None = None,
        extra_state: Callable[[], dict[str, Any]] | None = None,
    ) -> None:
        self.out = Path(out)
        self.module, self.optimizer, self.settings = module, optimizer, settings
        self.progress, self.lr_schedule, self.extra_state = progress, lr_schedule, extra_state
        self.step = 0

    def fresh(self) -> dict[str, Any]:
        """Start at step 0.

        Raises:
            FileExistsError: ``out`` already holds a checkpoint.
        """
        if (self.out / CHECKPOINT_DIR).exists():
            raise FileExistsError(
                f"{self.out} already holds a trained {self.settings.desc}; "
                "pass --resume (resume=True) to continue it or remove the folder"
            )
        if distributed.is_main():
            self.out.mkdir(parents=True, exist_ok=True)
        distributed.broadcast_parameters(self.module)
        self.step = 0
        return {"step": 0}

    def restore(self) -> dict[str, Any]:
        """Load weights, optimiser and RNG state from ``out``'s checkpoint; returns its
        ``state.json`` (``step`` and the stage's extra state).

        Raises:
            CheckpointError: no checkpoint, or one written for another model.
        """
        state = load_training_state(self.out, self.module, self.optimizer)  # type: ignore[arg-type]
        self.step = int(state["step"])
        if self.step >= self.settings.steps:
            log.info(
                "%s: checkpoint at step %d, budget %d: nothing to train",
                self.settings.desc,
                self.step,
                self.settings.steps,
            )
        if distributed.is_main():
            self._drop_metrics_after(self.step)
        distributed.broadcast_parameters(self.module)
        return state

    def _drop_metrics_after(self, step: int) -> None:
        path = self.out / METRICS_FILE
        if not path.exists():
            return
        lines = [
            line
            for line in path.read_text().splitlines()
            if line.strip() and json.loads(line).get("step", 0) <= step
        ]
        path.write_text("".join(line + "\n" for line in lines))

    def _checkpoint(self) -> None:
        if distributed.is_main():
            extra = self.extra_state() if self.extra_state is not None else {}
            write_checkpoint(self.out, self.module, self.optimizer, {**extra, "step": self.step})  # type: ignore[arg-type]
        distributed.barrier()  # no rank reads the stage's files before they are complete

    def run(
        self,
        step_fn: Callable[[int], Metrics],
        on_step: Callable[[int], None] | None = None,
    ) -> LoopResult:
        """Train from the current step to ``settings.steps``.

        Args:
            step_fn: ``step -> metrics`` of one update (batch ``step``).
            on_step: called with the new step count after each step (e.g. videos).

        Raises:
            NonFiniteLossError: a metric became NaN or infinite.
        """
        from torch.utils.tensorboard import SummaryWriter

        s = self.settings
        main = distributed.is_main()
        writer = SummaryWriter(str(self.out / TB_DIR), purge_step=self.step) if main else None
        start, t0 = self.step, time.perf_counter()
        last: dict[str, float] = {}
        show = self.progress and main
        bar = tqdm(total=s.steps, initial=self.step, desc=s.desc, disable=not show)
        try:
            while self.step < s.steps:
                if self.lr_schedule is not None:
                    for group in self.optimizer.param_groups:  # type: ignore[attr-defined]
                        group["lr"] = self.lr_schedule(self.step)
                self.module.train()
                metrics = step_fn(self.step)
                check_finite(metrics, s.desc, self.step)
                self.step += 1
                bar.update(1)
                first = s.log_first and self.step == 1
                if self.step % s.log_every == 0 or self.step == s.steps or first:
                    last = distributed.mean_over_ranks({k: float(v) for k, v in metrics.items()})
                    last["steps_per_s"] = (self.step - start) / max(time.perf_counter() - t0, 1e-9)
                    if writer is not None:
                        self._log(writer, last)
                    bar.set_postfix({k: f"{last[k]:.4g}" for k in s.postfix if k in last})
                if on_step is not None:
                    on_step(self.step)
                if self.step % s.checkpoint_every == 0 or self.step == s.steps:
                    self._checkpoint()
        finally:
            bar.close()
            if writer is not None:
                writer.close()
        return LoopResult(self.step, self.step - start, time.perf_counter() - t0, last)

    def _log(self, writer: Any, values: dict[str, float]) -> None:
        for name, value in values.items():
            writer.add_scalar(f"{self.settings.tag}/{name}", value, self.step)
        with (self.out / METRICS_FILE).open("a") as f:
            f.write(json.dumps({"step": self.step, **values}) + "\n")
