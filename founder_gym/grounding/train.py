"""Training the grounding modules on a world-model run's encoded dataset.

``founder-gym pretrain mapping RUN --vlm NAME`` and ``founder-gym pretrain distance RUN``.
Both are resumable (checkpoint = safetensors weights, Adam state, step, torch RNG; batch
``k`` drawn from a generator seeded by ``(seed, k)``), log to TensorBoard and end with a
held-out diagnostic written to ``diagnostic.json``::

    RUN/grounding/distance/                       D(z_t, z_g) (does not depend on the VLM)
    RUN/grounding/mapping-{vlm identity}/         Q(z | e) for one VLM

(paths: :class:`~founder_gym.common.run_layout.WorldModelRun`). The baselines' own modules
(WM-CLIP's reverse map, GenRL's connector) train with the same helpers in
:mod:`founder_gym.methods`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from founder_gym.common import distributed
from founder_gym.common.checkpoint_io import config_from_dict, load_weights, require_keys
from founder_gym.common.errors import CheckpointError
from founder_gym.common.health import distance_health, mapping_health, warn_if_unhealthy
from founder_gym.common.precision import autocast
from founder_gym.common.precision import resolve as resolve_precision
from founder_gym.common.run_layout import WorldModelRun
from founder_gym.common.stats import spearman
from founder_gym.common.training_loop import (
    LoopSettings,
    TrainingLoop,
    gradient_step,
    resume_config,
)
from founder_gym.common.training_state import (
    CHECKPOINT_DIR,
    CONFIG_FILE,
    WEIGHTS_FILE,
    read_run_config,
    read_state,
    stage_done,
    write_run_config,
)
from founder_gym.data.dataset import OfflineDataset
from founder_gym.grounding.config import DistanceConfig, MappingConfig, StageTraining
from founder_gym.grounding.distance import PairSampler, TemporalDistance
from founder_gym.grounding.mapping import MappingFunction
from founder_gym.grounding.states import EncodedStates, rows_of, split_rows
from founder_gym.worldmodel.config import WorldModelConfig, model_config_from_dict


def load_states(
    run: str | Path, dataset: OfflineDataset | None = None
) -> tuple[EncodedStates, OfflineDataset, WorldModelConfig]:
    """The encoded states of the dataset a world-model run trained on.

    Args:
        run: the world-model run.
        dataset: that dataset, already open (checked against the run's record); default:
            opened from the path the run recorded.

    Raises:
        DatasetError: ``dataset`` is not the one the run trained on.
        FileNotFoundError: the dataset is not encoded by the run.
    """
    from founder_gym.worldmodel.encode import load_encoded
    from founder_gym.worldmodel.trainer import check_same_dataset

    config = read_run_config(run)
    if dataset is None:
        dataset = OfflineDataset(config["dataset"]["root"])
    else:
        check_same_dataset(Path(run), config["dataset"], dataset)
    states = EncodedStates.from_episodes(load_encoded(run, dataset))
    return states, dataset, model_config_from_dict(config["model"])


# The world-model step a grounding stage trained on (its ``config.json``): a stage trained on
# other states of the world model (one trained further since) is refused, never reused.
WM_STEP_KEY = "world_model_step"


def check_world_model_step(out: Path, run: str | Path) -> None:
    """Refuse the grounding stage in ``out`` when it was trained on another step of ``run``'s
    world model (records from before :data:`WM_STEP_KEY` pass; nothing in ``out`` passes).

    Raises:
        CheckpointError: the recorded step is not the world model's, naming both.
    """
    if not (Path(out) / CONFIG_FILE).exists():
        return
    recorded = read_run_config(out).get(WM_STEP_KEY)
    current = int(read_state(run)["step"])
    if recorded is not None and int(recorded) != current:
        raise CheckpointError(
            f"{out} was trained on the world model of {run} at step {recorded}, which is now "
            f"at step {current}: its states are not this model's; remove {out} to train it "
            "again, or train the world model further in another run directory"
        )


def world_model_record(run: str | Path) -> dict[str, int]:
    """The ``{WM_STEP_KEY: step}`` entry of a grounding stage's ``config.json``."""
    return {WM_STEP_KEY: int(read_state(run)["step"])}


def grounding_done(out: Path, run: str | Path, steps: int) -> bool:
    """Whether the grounding stage in ``out`` has trained ``steps`` on ``run``'s world model
    as it is now (:func:`check_world_model_step` raises when it trained on another step)."""
    check_world_model_step(out, run)
    return stage_done(out, steps)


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
    """Adam over ``batch_loss(step)`` in the shared resumable loop; returns (final step,
    last metrics). ``meta`` (with the config actually trained) becomes ``out/config.json``.
    ``batch_loss`` runs under the config's precision and, with data-parallel ranks, on this
    rank's shard of the global batch (it slices with :func:`distributed.shard`).

    Raises:
        FileExistsError: ``out`` holds a run and ``resume`` is not set.
        CheckpointError: ``resume`` without a checkpoint.
        NonFiniteLossError: a non-finite loss (the last checkpoint is kept).
    """
    choice = resolve_precision(config.precision)
    line = distributed.describe(choice.describe(), "cpu", str(config.batch_size))
    distributed.announce(desc, line)
    optimizer = torch.optim.Adam(module.parameters(), lr=config.lr)
    settings = LoopSettings(config.steps, config.log_every, config.checkpoint_every, desc, out.name)
    loop = TrainingLoop(out, module, optimizer, settings, progress)
    loop.restore() if resume else loop.fresh()
    write_run_config(out, meta)
    parameters = list(module.parameters())

    def step_fn(step: int) -> dict[str, torch.Tensor]:
        with autocast(choice):
            loss, metrics = batch_loss(step)
        loss = loss.float()
        norm = gradient_step(loss, parameters, optimizer, config.grad_clip, desc, step)
        return {"loss": loss.detach(), **metrics, "grad_norm": norm}

    result = loop.run(step_fn)
    return result.step, result.last


def split_train_held(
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
    """A stage's config: when resuming, the one its checkpoint was trained with and the step
    budget of ``config`` (say so when it differs); else ``config`` (default ``cls()``)."""
    if not resume:
        return config or cls()
    source = out / CONFIG_FILE
    stored = config_from_dict(cls, read_run_config(out).get("config"), source)
    return resume_config(stored, config, f"{out.name} ({out})")


def paired_states(
    run: str | Path, vlm_identity: str, dataset: OfflineDataset | None = None
) -> tuple[EncodedStates, torch.Tensor, int, WorldModelConfig]:
    """Encoded states, the flat ``(R, E)`` clip embeddings of the same rows, clip length."""
    from founder_gym.vlm.embed import MANIFEST, cache_dir, load_embeddings

    states, dataset, wm = load_states(run, dataset)
    embed = torch.cat(load_embeddings(dataset.root, vlm_identity))
    manifest = json.loads((cache_dir(dataset.root, vlm_identity) / MANIFEST).read_text())
    if len(embed) != len(states):
        raise ValueError(
            f"{len(embed)} embeddings but {len(states)} encoded states in {dataset.root}"
        )
    return states, embed, int(manifest["frames"]), wm


def load_trained(
    out: Path,
    build: Callable[[dict[str, Any], Any], torch.nn.Module],
    missing: str,
    config_cls: type,
    keys: tuple[str, ...] = (),
) -> Any:
    """Rebuild a trained module with ``build(meta, config)`` from ``out/config.json`` (its
    ``config`` read as ``config_cls``; ``keys`` must be present) and load its weights.

    Raises:
        CheckpointError: ``missing`` (what to run) when the config or checkpoint is absent;
            the file and the key when the config or the weights do not fit the module.
    """
    try:
        meta = read_run_config(out)
        read_state(out)
    except CheckpointError as error:
        raise CheckpointError(missing) from error
    source = out / CONFIG_FILE
    require_keys(meta, ("config", *keys), source)
    module = build(meta, config_from_dict(config_cls, meta["config"], source))
    return load_weights(module, out / CHECKPOINT_DIR / WEIGHTS_FILE).eval()


def train_mapping(
    run: str | Path,
    vlm_identity: str,
    config: MappingConfig | None = None,
    resume: bool = False,
    progress: bool = True,
    dataset: OfflineDataset | None = None,
) -> dict[str, Any]:
    """Train Q(z | e) on the run's encoded states paired with the dataset's cached clip
    embeddings of ``vlm_identity`` (``dataset``: the run's, already open). Returns the
    held-out diagnostic."""
    out = WorldModelRun(run).mapping(vlm_identity)
    check_world_model_step(out, run)
    config = stage_config(out, resume, config, MappingConfig)
    states, embed, frames, wm = paired_states(run, vlm_identity, dataset)
    train_rows, held_rows, _, _ = split_train_held(states, config.holdout_every, frames - 1)
    torch.manual_seed(config.seed)
    module = MappingFunction(embed.shape[1], wm, config)

    def batch_loss(index: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        rng = np.random.default_rng((config.seed, index))
        draw = rng.integers(0, len(train_rows), config.batch_size)
        draw = draw[distributed.shard(config.batch_size)]
        rows = train_rows[torch.from_numpy(draw)]
        return module.loss(embed[rows], states.deter[rows], states.probs[rows].float())

    meta = {
        "kind": "mapping",
        "vlm": vlm_identity,
        "embed_dim": int(embed.shape[1]),
        **world_model_record(run),
        "config": asdict(config),
    }
    fit(module, batch_loss, out, meta, config, resume, "mapping", progress)
    result = mapping_diagnostic(module, embed, states, held_rows)
    if distributed.is_main():
        (out / "diagnostic.json").write_text(json.dumps(result, indent=2))
    warn_if_unhealthy(mapping_health(result, f"mapping {vlm_identity}"))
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
    dataset: OfflineDataset | None = None,
) -> dict[str, Any]:
    """Train D(z_t, z_g) on the run's encoded states (``dataset``: the run's, already
    open). Returns the held-out diagnostic."""
    config = config or DistanceConfig()
    out = WorldModelRun(run).distance(config.stoch_only)
    check_world_model_step(out, run)
    config = stage_config(out, resume, config, DistanceConfig)
    states, _, _ = load_states(run, dataset)
    _, _, train_eps, held_eps = split_train_held(states, config.holdout_every, 0)
    sampler = PairSampler(states, train_eps, config)
    torch.manual_seed(config.seed)
    feat_size = states.feat_size - (states.deter.shape[1] if config.stoch_only else 0)
    module = TemporalDistance(feat_size, config)

    def batch_loss(index: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        state, goal, target, _ = sampler.sample(index)
        rows = distributed.shard(len(state))
        return module.loss(state[rows], goal[rows], target[rows])

    meta = {
        "kind": "distance",
        "feat_size": feat_size,
        **world_model_record(run),
        "config": asdict(config),
    }
    fit(module, batch_loss, out, meta, config, resume, "distance", progress)
    held = PairSampler(states, held_eps if len(held_eps) >= 2 else train_eps, config)
    result = distance_diagnostic(module, held)
    if distributed.is_main():
        (out / "diagnostic.json").write_text(json.dumps(result, indent=2))
    warn_if_unhealthy(distance_health(result, out.name))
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
    out = WorldModelRun(run).mapping(vlm_identity)
    check_world_model_step(out, run)
    return load_trained(
        out,
        lambda m, c: MappingFunction(int(m["embed_dim"]), wm, c),
        f"no mapping function for {vlm_identity} in {run}; run `founder-gym pretrain mapping {run}`",
        MappingConfig,
        ("embed_dim",),
    )


def load_distance(run: str | Path, stoch_only: bool = False) -> TemporalDistance:
    """The trained temporal-distance predictor of a run (raises CheckpointError)."""
    out = WorldModelRun(run).distance(stoch_only)
    check_world_model_step(out, run)
    return load_trained(
        out,
        lambda m, c: TemporalDistance(int(m["feat_size"]), c),
        f"no distance predictor in {run}; run `founder-gym pretrain distance {run}`",
        DistanceConfig,
        ("feat_size",),
    )
