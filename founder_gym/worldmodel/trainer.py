"""Offline world-model training: ``founder-gym pretrain wm``.

Resumable: a run checkpoints weights, Adam state, step and the torch RNG state; batches are
drawn per step index (:class:`~founder_gym.data.sampler.SequenceSampler`), so on CPU a run
that is stopped and resumed ends with the same weights as one that never stopped. Videos
and evaluations run under a forked RNG and never disturb training.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from founder_gym.common import distributed
from founder_gym.common.health import warn_if_unhealthy, world_model_health
from founder_gym.common.precision import resolve as resolve_precision
from founder_gym.common.training_loop import (
    LoopSettings,
    TrainingLoop,
    check_finite,
    gradient_step,
)
from founder_gym.common.training_state import (
    CONFIG_FILE,
    read_state,
    write_run_config,
)
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.sampler import SequenceSampler
from founder_gym.data.storage import DatasetError
from founder_gym.worldmodel.checkpoint import read_run_config, run_config_payload
from founder_gym.worldmodel.config import (
    TrainConfig,
    WorldModelConfig,
    model_config_from_dict,
    train_config_from_dict,
)
from founder_gym.worldmodel.evaluate import Quality, evaluate, openloop_video, split_episodes
from founder_gym.worldmodel.model import LOSS_TERMS, WorldModel

log = logging.getLogger("founder_gym")
HOLDOUT_EVERY = 10  # every 10th episode is held out for evaluation


@dataclass
class TrainResult:
    """What a training call did."""

    run: Path
    step: int
    steps_run: int
    seconds: float
    metrics: dict[str, float]
    quality: Quality | None


def dataset_summary(dataset: OfflineDataset) -> dict[str, Any]:
    """What a run records about its dataset (checked again on resume)."""
    return {
        "root": str(dataset.root.resolve()),
        "domain": dataset.domain,
        "episodes": len(dataset),
        "total_steps": dataset.total_steps,
        "image_size": dataset.image_size,
        "action_dim": dataset.action_dim,
        "actions": dataset.action_spec.to_dict(),
    }


def check_same_dataset(run: Path, recorded: dict[str, Any], dataset: OfflineDataset) -> None:
    """Raise :class:`DatasetError` naming both datasets when ``dataset`` is not the one
    ``run`` recorded (its summary, :func:`dataset_summary`)."""
    now = dataset_summary(dataset)
    for key in ("domain", "episodes", "total_steps", "image_size", "action_dim", "actions"):
        if key == "actions" and key not in recorded:  # a run recorded before action kinds
            continue
        if recorded.get(key) != now[key]:
            raise DatasetError(
                f"{run / CONFIG_FILE}: the run trained on a dataset with {key}={recorded.get(key)!r}, "
                f"{dataset.root} has {key}={now[key]!r}"
            )


def train_world_model(
    dataset: OfflineDataset | str | Path,
    run: str | Path,
    model_config: WorldModelConfig | None = None,
    train_config: TrainConfig | None = None,
    resume: bool = False,
    steps: int | None = None,
    device: str = "cpu",
    progress: bool = True,
    evaluate_at_end: bool = True,
) -> TrainResult:
    """Train (or, with ``resume``, continue training) a world model on an offline dataset.

    Args:
        dataset: the dataset (or its directory).
        run: the run directory (created; see :mod:`founder_gym.worldmodel.checkpoint`).
        model_config, train_config: a new run's configs (ignored on resume: the run's own
            are used).
        resume: continue the run in ``run`` from its checkpoint.
        steps: train up to this total step count (default: the config's ``steps``).
        device: torch device.
        progress: show a progress bar.
        evaluate_at_end: measure held-out quality at the end (written to ``RUN/eval.json``).

    Raises:
        FileExistsError: ``run`` already holds a run and ``resume`` is not set.
        CheckpointError: ``resume`` without a checkpoint.
        DatasetError: the dataset does not match the run's.
        NonFiniteLossError: a loss term became non-finite (the last checkpoint is kept).
    """
    data = dataset if isinstance(dataset, OfflineDataset) else OfflineDataset(dataset)
    run = Path(run)
    if resume:
        recorded = read_run_config(run)
        check_same_dataset(run, recorded["dataset"], data)
        model_config = model_config_from_dict(recorded["model"])
        train_config = train_config_from_dict(recorded["train"])
        read_state(run)
    else:
        if (run / CONFIG_FILE).exists():
            raise FileExistsError(
                f"{run} already holds a world-model run; pass --resume to continue it or "
                "choose another --out"
            )
        model_config = model_config or WorldModelConfig(image_size=data.image_size)
        train_config = train_config or TrainConfig()
        if model_config.image_size != data.image_size:
            raise DatasetError(
                f"{data.root}: images are {data.image_size}x{data.image_size}, the model's "
                f"image_size is {model_config.image_size}"
            )
    total_steps = steps if steps is not None else train_config.steps
    if resume and total_steps != train_config.steps:
        log.warning(
            "world model %s: step budget %d -> %d (the new budget is honoured)",
            run,
            train_config.steps,
            total_steps,
        )
    if total_steps < 1:
        raise ValueError(f"steps must be >= 1, got {total_steps}")

    distributed.barrier()  # every rank has checked the folder before rank 0 writes to it
    choice = resolve_precision(train_config.precision, device)
    rows = distributed.shard(train_config.batch_size)
    distributed.announce(
        f"world model {run.name}",
        distributed.describe(
            choice.describe(), device, f"{train_config.batch_size}x{train_config.seq_len}"
        ),
    )
    torch.manual_seed(train_config.seed)
    model = WorldModel(model_config, data.action_dim, choice.precision, data.action_spec)
    model = model.to(device)
    if train_config.channels_last:
        model.set_channels_last(True)
    model.recompute = train_config.recompute
    optimizer = torch.optim.Adam(model.parameters(), lr=train_config.lr, eps=train_config.eps)
    settings = LoopSettings(
        total_steps,
        train_config.log_every,
        train_config.checkpoint_every,
        f"world model {run.name}",
        "wm",
        postfix=("total", "image_mse"),
    )
    loop = TrainingLoop(run, model, optimizer, settings, progress)
    if resume:
        loop.restore()
    else:
        write_run_config(
            run,
            run_config_payload(model_config, train_config, data.action_dim, dataset_summary(data)),
        )
    step = start_step = loop.step
    train_eps, held_eps = split_episodes(len(data), HOLDOUT_EVERY)
    eval_eps = held_eps if len(held_eps) else train_eps
    loss_fn = torch.compile(model.loss) if train_config.compile else model.loss
    sampler = SequenceSampler(
        data,
        train_config.batch_size,
        train_config.seq_len,
        seed=train_config.seed,
        prefetch=train_config.prefetch,
        start_batch=step,
        episodes=train_eps,
        shard=rows,
    )

    def step_fn(index: int) -> dict[str, torch.Tensor]:
        batch = {k: v.to(device) for k, v in sampler.sample().items()}
        total, metrics, _ = loss_fn(batch)
        check_finite({k: metrics[k] for k in LOSS_TERMS if k in metrics}, settings.desc, index)
        norm = gradient_step(
            total, list(model.parameters()), optimizer, train_config.grad_clip, "world-model", index
        )
        return {**metrics, "total": total.detach(), "grad_norm": norm}

    def on_step(index: int) -> None:
        if not distributed.is_main():
            return
        if train_config.video_every and index % train_config.video_every == 0:
            _write_video(model, data, eval_eps, train_config, run, index)

    try:
        result = loop.run(step_fn, on_step)
    finally:
        sampler.close()
    step, last = result.step, result.last
    quality = None
    if evaluate_at_end and step > start_step and distributed.is_main():
        model.eval()
        _write_video(model, data, eval_eps, train_config, run, step)
        quality = evaluate(
            model, data, eval_eps, train_config.context, train_config.openloop_horizon
        )
        _log_quality(run, step, quality)
        warn_if_unhealthy(world_model_health({"step": step, **quality.as_dict()}))
    return TrainResult(run, step, step - start_step, result.seconds, last, quality)


def _log_quality(run: Path, step: int, quality: Quality) -> None:
    """``RUN/eval.json`` and the ``eval/`` TensorBoard scalars of the held-out quality."""
    from torch.utils.tensorboard import SummaryWriter

    with SummaryWriter(str(run / "tb")) as writer:
        for name, value in quality.as_dict().items():
            if isinstance(value, float):
                writer.add_scalar(f"eval/{name}", value, step)
    (run / "eval.json").write_text(json.dumps({"step": step, **quality.as_dict()}, indent=2))


def _write_video(
    model: WorldModel,
    data: OfflineDataset,
    episodes: np.ndarray,
    config: TrainConfig,
    run: Path,
    step: int,
) -> None:
    from founder_gym.common.media import write_gif

    length = config.context + config.openloop_horizon
    if int(data.lengths[episodes].max(initial=-1)) + 1 < length:
        return
    sampler = SequenceSampler(data, 4, length, seed=config.seed + 1, episodes=episodes)
    was_training = model.training
    model.eval()
    video = openloop_video(model, sampler.sample(), config.context, config.openloop_horizon)
    model.train(was_training)
    write_gif(run / "videos" / f"openloop_{step:07d}.gif", video, fps=5)
