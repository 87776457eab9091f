"""Offline world-model training: ``founder-gym pretrain wm``.

Resumable: a run checkpoints weights, Adam state, step and the torch RNG state; batches are
drawn per step index (:class:`~founder_gym.data.sampler.SequenceSampler`), so on CPU a run
that is stopped and resumed ends with the same weights as one that never stopped. Videos
and evaluations run under a forked RNG and never disturb training.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from founder_gym.common.errors import NonFiniteLossError
from founder_gym.common.training_state import (
    CONFIG_FILE,
    load_training_state,
    read_state,
    write_checkpoint,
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
    }


def _check_same_dataset(run: Path, recorded: dict[str, Any], dataset: OfflineDataset) -> None:
    now = dataset_summary(dataset)
    for key in ("domain", "episodes", "total_steps", "image_size", "action_dim"):
        if recorded.get(key) != now[key]:
            raise DatasetError(
                f"{run / CONFIG_FILE}: the run trained on a dataset with {key}={recorded.get(key)!r}, "
                f"{dataset.root} has {key}={now[key]!r}"
            )


def _check_finite(metrics: dict[str, torch.Tensor], total: torch.Tensor, step: int) -> None:
    for name in (*LOSS_TERMS, "total"):
        value = total if name == "total" else metrics.get(name)
        if value is not None and not torch.isfinite(value).all():
            raise NonFiniteLossError(
                f"world-model loss term {name!r} is {float(value)} at step {step}; "
                "the last good checkpoint is kept"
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
        _check_same_dataset(run, recorded["dataset"], data)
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
    if total_steps < 1:
        raise ValueError(f"steps must be >= 1, got {total_steps}")

    torch.manual_seed(train_config.seed)
    model = WorldModel(model_config, data.action_dim, train_config.precision).to(device)
    if train_config.channels_last:
        model.set_channels_last(True)
    optimizer = torch.optim.Adam(model.parameters(), lr=train_config.lr, eps=train_config.eps)
    step = 0
    if resume:
        step = int(load_training_state(run, model, optimizer)["step"])
    else:
        write_run_config(
            run,
            run_config_payload(model_config, train_config, data.action_dim, dataset_summary(data)),
        )
    train_eps, held_eps = split_episodes(len(data), HOLDOUT_EVERY)
    eval_eps = held_eps if len(held_eps) else train_eps
    loss_fn = torch.compile(model.loss) if train_config.compile else model.loss

    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(run / "tb"), purge_step=step)
    sampler = SequenceSampler(
        data,
        train_config.batch_size,
        train_config.seq_len,
        seed=train_config.seed,
        prefetch=train_config.prefetch,
        start_batch=step,
        episodes=train_eps,
    )
    start_step, start_time = step, time.perf_counter()
    last: dict[str, float] = {}
    bar = tqdm(
        total=total_steps, initial=step, desc=f"world model {run.name}", disable=not progress
    )
    try:
        while step < total_steps:
            batch = {k: v.to(device) for k, v in sampler.sample().items()}
            model.train()
            total, metrics, _ = loss_fn(batch)
            _check_finite(metrics, total, step)
            optimizer.zero_grad(set_to_none=True)
            total.backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(model.parameters(), train_config.grad_clip)
            if not torch.isfinite(grad_norm):
                raise NonFiniteLossError(
                    f"world-model gradient norm is {float(grad_norm)} at step {step}; "
                    "the last good checkpoint is kept"
                )
            optimizer.step()
            step += 1
            bar.update(1)
            if step % train_config.log_every == 0 or step == total_steps:
                elapsed = time.perf_counter() - start_time
                last = {k: float(v) for k, v in metrics.items()}
                last.update(total=float(total.detach()), grad_norm=float(grad_norm))
                last["steps_per_s"] = (step - start_step) / max(elapsed, 1e-9)
                for name, value in last.items():
                    writer.add_scalar(f"wm/{name}", value, step)
                bar.set_postfix(loss=f"{last['total']:.1f}", mse=f"{last['image_mse']:.4f}")
            if train_config.video_every and step % train_config.video_every == 0:
                _write_video(model, data, eval_eps, train_config, run, step, writer)
            if step % train_config.checkpoint_every == 0 or step == total_steps:
                write_checkpoint(run, model, optimizer, {"step": step})
    finally:
        bar.close()
        sampler.close()
    quality = None
    if evaluate_at_end and step > start_step:
        model.eval()
        _write_video(model, data, eval_eps, train_config, run, step, writer)
        quality = evaluate(
            model, data, eval_eps, train_config.context, train_config.openloop_horizon
        )
        for name, value in quality.as_dict().items():
            if isinstance(value, float):
                writer.add_scalar(f"eval/{name}", value, step)
        (run / "eval.json").write_text(json.dumps({"step": step, **quality.as_dict()}, indent=2))
    writer.close()
    return TrainResult(
        run, step, step - start_step, time.perf_counter() - start_time, last, quality
    )


def _write_video(
    model: WorldModel,
    data: OfflineDataset,
    episodes: np.ndarray,
    config: TrainConfig,
    run: Path,
    step: int,
    writer: Any,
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
    writer.add_scalar("wm/video_written", 1.0, step)
