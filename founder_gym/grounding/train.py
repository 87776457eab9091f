"""Training the grounding modules on a world-model run's encoded dataset.

``founder-gym pretrain mapping RUN --vlm NAME`` and ``founder-gym pretrain distance RUN``.
Both are resumable (checkpoint = safetensors weights, Adam state, step, torch RNG; batch
``k`` drawn from a generator seeded by ``(seed, k)``), log to TensorBoard and end with a
held-out diagnostic written to ``diagnostic.json``::

    RUN/grounding/distance/                       D(z_t, z_g) (does not depend on the VLM)
    RUN/grounding/mapping-{vlm identity}/         Q(z | e) for one VLM
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from founder_gym.common.errors import CheckpointError
from founder_gym.common.stats import spearman
from founder_gym.common.training_state import (
    load_training_state,
    read_run_config,
    write_checkpoint,
    write_run_config,
)
from founder_gym.data.dataset import OfflineDataset
from founder_gym.grounding.config import DistanceConfig, MappingConfig, StageTraining
from founder_gym.grounding.distance import PairSampler, TemporalDistance
from founder_gym.grounding.mapping import MappingFunction
from founder_gym.grounding.states import EncodedStates, rows_of, split_rows
from founder_gym.worldmodel.config import WorldModelConfig, model_config_from_dict

GROUNDING_DIR = "grounding"


def distance_dir(run: str | Path, stoch_only: bool = False) -> Path:
    return Path(run) / GROUNDING_DIR / ("distance-stoch" if stoch_only else "distance")


def mapping_dir(run: str | Path, vlm_identity: str) -> Path:
    return Path(run) / GROUNDING_DIR / f"mapping-{vlm_identity}"


def reverse_dir(run: str | Path, vlm_identity: str) -> Path:
    return Path(run) / GROUNDING_DIR / f"reverse-{vlm_identity}"


def load_states(run: str | Path) -> tuple[EncodedStates, OfflineDataset, WorldModelConfig]:
    """The encoded states of the dataset a world-model run trained on."""
    from founder_gym.worldmodel.encode import load_encoded

    config = read_run_config(run)
    dataset = OfflineDataset(config["dataset"]["root"])
    states = EncodedStates.from_episodes(load_encoded(run, dataset))
    return states, dataset, model_config_from_dict(config["model"])


def fit(
    module: torch.nn.Module,
    batch_loss: Callable[[int], tuple[torch.Tensor, dict[str, torch.Tensor]]],
    out: Path,
    meta: dict[str, Any],
    config: StageTraining,
    resume: bool,
    desc: str,
    progress: bool = True,
) -> tuple[int, dict[str, float]]:
    """A resumable Adam loop over ``batch_loss(step)``; returns (final step, last metrics).

    Raises:
        FileExistsError: ``out`` holds a run and ``resume`` is not set.
        CheckpointError: ``resume`` without a checkpoint.
        FloatingPointError: a non-finite loss (the last checkpoint is kept).
    """
    steps, log_every, checkpoint_every = config.steps, config.log_every, config.checkpoint_every
    optimizer = torch.optim.Adam(module.parameters(), lr=config.lr)
    step = 0
    if resume:
        step = int(load_training_state(out, module, optimizer)["step"])
    elif (out / "checkpoint").exists():
        raise FileExistsError(f"{out} already holds a trained module; pass --resume or remove it")
    else:
        write_run_config(out, meta)
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(out / "tb"), purge_step=step)
    last: dict[str, float] = {}
    start, t0 = step, time.perf_counter()
    bar = tqdm(total=steps, initial=step, desc=desc, disable=not progress)
    while step < steps:
        module.train()
        loss, metrics = batch_loss(step)
        if not torch.isfinite(loss):
            raise FloatingPointError(
                f"{desc}: loss is {float(loss)} at step {step}; the last checkpoint is kept"
            )
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(module.parameters(), 100.0)
        optimizer.step()
        step += 1
        bar.update(1)
        if step % log_every == 0 or step == steps:
            last = {k: float(v) for k, v in metrics.items()}
            last["steps_per_s"] = (step - start) / max(time.perf_counter() - t0, 1e-9)
            for name, value in last.items():
                writer.add_scalar(f"{out.name}/{name}", value, step)
            bar.set_postfix(loss=f"{float(loss.detach()):.3f}")
        if step % checkpoint_every == 0 or step == steps:
            write_checkpoint(out, module, optimizer, {"step": step})
    bar.close()
    writer.close()
    return step, last


def _rows(
    states: EncodedStates, holdout_every: int, min_step: int
) -> tuple[torch.Tensor, torch.Tensor, np.ndarray, np.ndarray]:
    train_eps, held_eps = split_rows(states, holdout_every)
    if len(held_eps) == 0:
        held_eps = train_eps
    return (
        rows_of(states, train_eps, min_step),
        rows_of(states, held_eps, min_step),
        train_eps,
        held_eps,
    )


def stage_config(out: Path, resume: bool, config: Any, cls: type) -> Any:
    """A stage's config: the one its checkpoint was trained with when resuming, else
    ``config`` (default ``cls()``)."""
    return cls(**read_run_config(out)["config"]) if resume else (config or cls())


def _paired(
    run: str | Path, vlm_identity: str
) -> tuple[EncodedStates, torch.Tensor, int, WorldModelConfig]:
    """Encoded states, the flat ``(R, E)`` clip embeddings of the same rows, clip length."""
    from founder_gym.vlm.embed import MANIFEST, cache_dir, load_embeddings

    states, dataset, wm = load_states(run)
    embed = torch.cat(load_embeddings(dataset.root, vlm_identity))
    manifest = json.loads((cache_dir(dataset.root, vlm_identity) / MANIFEST).read_text())
    if len(embed) != len(states):
        raise ValueError(
            f"{len(embed)} embeddings but {len(states)} encoded states in {dataset.root}"
        )
    return states, embed, int(manifest["frames"]), wm


def train_reverse(
    run: str | Path,
    vlm_identity: str,
    config: MappingConfig | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Train WM-CLIP's reverse map R(z) -> e (MSE). Returns the held-out mean cosine."""
    from founder_gym.grounding.reverse import ReverseMap

    out = reverse_dir(run, vlm_identity)
    config = stage_config(out, resume, config, MappingConfig)
    states, embed, frames, _ = _paired(run, vlm_identity)
    train_rows, held_rows, _, _ = _rows(states, config.holdout_every, frames - 1)
    torch.manual_seed(config.seed)
    module = ReverseMap(states.feat_size, embed.shape[1], config)

    def batch_loss(index: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        rng = np.random.default_rng((config.seed, index))
        gen = torch.Generator().manual_seed(int(rng.integers(2**31)))
        rows = train_rows[torch.from_numpy(rng.integers(0, len(train_rows), config.batch_size))]
        return module.loss(states.features(rows, generator=gen), embed[rows])

    meta = {
        "kind": "reverse",
        "vlm": vlm_identity,
        "embed_dim": int(embed.shape[1]),
        "feat_size": states.feat_size,
        "config": asdict(config),
    }
    fit(module, batch_loss, out, meta, config, resume, "reverse map", progress)
    with torch.no_grad():
        module.eval()
        pick = held_rows[:4096]
        _, metrics = module.loss(states.features(pick, sample=False), embed[pick])
    result = {"pairs": len(pick), "held_out_cosine": float(metrics["cosine"])}
    (out / "diagnostic.json").write_text(json.dumps(result, indent=2))
    return result


def load_trained(
    out: Path, build: Callable[[dict[str, Any]], torch.nn.Module], missing: str
) -> Any:
    """Rebuild a trained module from ``out/config.json`` with ``build`` and load its weights.

    Raises:
        CheckpointError: ``missing`` (what to run) when the config or checkpoint is absent.
    """
    from safetensors.torch import load_file

    from founder_gym.common.training_state import CHECKPOINT_DIR, WEIGHTS_FILE, read_state

    try:
        meta = read_run_config(out)
        read_state(out)
    except CheckpointError as error:
        raise CheckpointError(missing) from error
    module = build(meta)
    module.load_state_dict(load_file(str(out / CHECKPOINT_DIR / WEIGHTS_FILE)))
    return module.eval()


def load_reverse(run: str | Path, vlm_identity: str) -> Any:
    """The trained WM-CLIP reverse map of a run for a VLM (raises CheckpointError)."""
    from founder_gym.grounding.reverse import ReverseMap

    return load_trained(
        reverse_dir(run, vlm_identity),
        lambda m: ReverseMap(
            int(m["feat_size"]), int(m["embed_dim"]), MappingConfig(**m["config"])
        ),
        f"no WM-CLIP reverse map for {vlm_identity} in {run}",
    )


def train_mapping(
    run: str | Path,
    vlm_identity: str,
    config: MappingConfig | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Train Q(z | e) on the run's encoded states paired with the dataset's cached clip
    embeddings of ``vlm_identity``. Returns the held-out diagnostic."""
    out = mapping_dir(run, vlm_identity)
    config = stage_config(out, resume, config, MappingConfig)
    states, embed, frames, wm = _paired(run, vlm_identity)
    train_rows, held_rows, _, _ = _rows(states, config.holdout_every, frames - 1)
    torch.manual_seed(config.seed)
    module = MappingFunction(embed.shape[1], wm, config)

    def batch_loss(index: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        rng = np.random.default_rng((config.seed, index))
        rows = train_rows[torch.from_numpy(rng.integers(0, len(train_rows), config.batch_size))]
        return module.loss(embed[rows], states.deter[rows], states.probs[rows].float())

    meta = {
        "kind": "mapping",
        "vlm": vlm_identity,
        "embed_dim": int(embed.shape[1]),
        "config": asdict(config),
    }
    fit(module, batch_loss, out, meta, config, resume, "mapping", progress)
    result = mapping_diagnostic(module, embed, states, held_rows)
    (out / "diagnostic.json").write_text(json.dumps(result, indent=2))
    return result


@torch.no_grad()
def mapping_diagnostic(
    module: MappingFunction,
    embed: torch.Tensor,
    states: EncodedStates,
    rows: torch.Tensor,
    count: int = 2048,
) -> dict[str, Any]:
    """Held-out: L2 distance in feature space between Q's mean state for ``e_t`` and the true
    ``z_t`` (class probabilities), against the distance to a random other held-out state."""
    module.eval()
    gen = np.random.default_rng(0)
    pick = rows[torch.from_numpy(gen.integers(0, len(rows), min(count, len(rows))))]
    other = rows[torch.from_numpy(gen.integers(0, len(rows), len(pick)))]
    goal = module.goal(embed[pick])
    own = (goal - states.features(pick, sample=False)).norm(dim=-1)
    rand = (goal - states.features(other, sample=False)).norm(dim=-1)
    return {
        "pairs": len(pick),
        "distance_to_true_state": float(own.mean()),
        "distance_to_random_state": float(rand.mean()),
        "ratio": float(own.mean() / rand.mean()),
        "closer_to_true_than_random": float((own < rand).float().mean()),
    }


def train_distance(
    run: str | Path,
    config: DistanceConfig | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Train D(z_t, z_g) on the run's encoded states. Returns the held-out diagnostic."""
    config = config or DistanceConfig()
    out = distance_dir(run, config.stoch_only)
    config = stage_config(out, resume, config, DistanceConfig)
    states, _, _ = load_states(run)
    _, _, train_eps, held_eps = _rows(states, config.holdout_every, 0)
    sampler = PairSampler(states, train_eps, config)
    torch.manual_seed(config.seed)
    feat_size = states.feat_size - (states.deter.shape[1] if config.stoch_only else 0)
    module = TemporalDistance(feat_size, config)

    def batch_loss(index: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        state, goal, target, _ = sampler.sample(index)
        return module.loss(state, goal, target)

    meta = {"kind": "distance", "feat_size": feat_size, "config": asdict(config)}
    fit(module, batch_loss, out, meta, config, resume, "distance", progress)
    held = PairSampler(states, held_eps if len(held_eps) >= 2 else train_eps, config)
    result = distance_diagnostic(module, held)
    (out / "diagnostic.json").write_text(json.dumps(result, indent=2))
    return result


@torch.no_grad()
def distance_diagnostic(
    module: TemporalDistance, sampler: PairSampler, batches: int = 8
) -> dict[str, Any]:
    """Held-out: Spearman correlation of predicted distance against the true step gap of
    positive pairs, and the mean prediction on positives and negatives."""
    module.eval()
    preds, targets, positive = [], [], []
    for k in range(batches):
        state, goal, target, pos = sampler.sample(10**6 + k)
        preds.append(module(state, goal))
        targets.append(target)
        positive.append(pos)
    pred, target, pos = torch.cat(preds), torch.cat(targets), torch.cat(positive)
    return {
        "pairs": len(pred),
        "spearman_positive_gap": spearman(pred[pos].numpy(), target[pos].numpy()),
        "mean_pred_positive": float(pred[pos].mean()),
        "mean_pred_negative": float(pred[~pos].mean()) if (~pos).any() else float("nan"),
    }


def load_mapping(run: str | Path, vlm_identity: str) -> MappingFunction:
    """The trained mapping function of a run for a VLM (raises CheckpointError)."""
    wm = model_config_from_dict(read_run_config(run)["model"])
    return load_trained(
        mapping_dir(run, vlm_identity),
        lambda m: MappingFunction(int(m["embed_dim"]), wm, MappingConfig(**m["config"])),
        f"no mapping function for {vlm_identity} in {run}; run `founder-gym pretrain mapping {run}`",
    )


def load_distance(run: str | Path, stoch_only: bool = False) -> TemporalDistance:
    """The trained temporal-distance predictor of a run (raises CheckpointError)."""
    return load_trained(
        distance_dir(run, stoch_only),
        lambda m: TemporalDistance(int(m["feat_size"]), DistanceConfig(**m["config"])),
        f"no distance predictor in {run}; run `founder-gym pretrain distance {run}`",
    )
