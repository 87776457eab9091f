"""FOUNDER's pretraining stages on disk, each skipped when already done.

A FOUNDER run directory::

    RUN/founder.json                 domain, VLM (name and identity), preset, dataset
    RUN/wm/                          world-model run (checkpoint, encoded/, grounding/)
    RUN/aligner-{vlm}.safetensors    text -> video embedding aligner for this VLM
    RUN/behavior/{reward}-{prompt}/  one policy per prompt and reward
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from founder_gym.behavior.config import BehaviorConfig
from founder_gym.common.errors import CheckpointError
from founder_gym.common.training_state import read_state
from founder_gym.data.dataset import OfflineDataset
from founder_gym.grounding.config import DistanceConfig, MappingConfig
from founder_gym.vlm.base import VideoLanguageModel
from founder_gym.worldmodel.config import TrainConfig, WorldModelConfig


@dataclass(frozen=True)
class FounderConfig:
    """Every stage's config (one preset name gives all of them)."""

    wm: WorldModelConfig
    wm_train: TrainConfig
    mapping: MappingConfig
    distance: DistanceConfig
    behavior: BehaviorConfig
    aligner_steps: int


ALIGNER_STEPS = {"tiny": 300, "small": 2000, "paper": 10_000}


def founder_config(preset: str, image_size: int = 64, seed: int = 0) -> FounderConfig:
    """The configs of every stage for preset ``preset``.

    Raises:
        ValueError: unknown preset.
    """
    from founder_gym.behavior.config import behavior_preset
    from founder_gym.grounding.config import grounding_preset
    from founder_gym.worldmodel.config import preset as wm_preset

    wm = wm_preset(preset, image_size=image_size, seed=seed)
    mapping, distance = grounding_preset(preset, seed=seed)
    behavior = behavior_preset(preset, seed=seed)
    return FounderConfig(wm.model, wm.train, mapping, distance, behavior, ALIGNER_STEPS[preset])


STAGES = ("wm", "mapping", "distance", "behavior", "aligner")


def with_stage_steps(config: FounderConfig, stage_steps: dict[str, int]) -> FounderConfig:
    """``config`` with the gradient-step budgets of ``stage_steps`` (stage name -> steps).

    Raises:
        ValueError: an unknown stage name or a budget below 1.
    """
    from dataclasses import replace

    for name, steps in stage_steps.items():
        if name not in STAGES:
            raise ValueError(f"unknown stage {name!r} in stage steps; stages are {STAGES}")
        if int(steps) < 1:
            raise ValueError(f"stage {name!r}: steps must be at least 1, got {steps}")
    changes = {}
    for name, steps in stage_steps.items():
        if name == "aligner":
            changes["aligner_steps"] = int(steps)
        elif name == "wm":
            changes["wm_train"] = replace(config.wm_train, steps=int(steps))
        else:
            changes[name] = replace(getattr(config, name), steps=int(steps))
    return replace(config, **changes)


def _done(directory: Path, steps: int) -> bool:
    try:
        return int(read_state(directory)["step"]) >= steps
    except CheckpointError:
        return False


def _started(directory: Path) -> bool:
    return (directory / "config.json").exists()


def pretrain_world_model(
    run: Path, dataset: OfflineDataset, config: FounderConfig, progress: bool
) -> None:
    from founder_gym.worldmodel.trainer import train_world_model

    wm_dir = run / "wm"
    steps = config.wm_train.steps
    if _done(wm_dir, steps):
        return
    resume = _started(wm_dir) and (wm_dir / "checkpoint").exists()
    if _started(wm_dir) and not resume:
        raise CheckpointError(f"{wm_dir} holds a world-model run without a checkpoint; remove it")
    train_world_model(
        dataset, wm_dir, config.wm, config.wm_train, resume=resume, steps=steps, progress=progress
    )


def pretrain_grounding(
    run: Path,
    dataset: OfflineDataset,
    vlm: VideoLanguageModel,
    config: FounderConfig,
    progress: bool,
    reward: str = "temporal_distance",
) -> None:
    """Encode, embed, aligner, mapping and distance (each only if missing), and what the
    baseline ``reward`` needs: WM-CLIP's reverse map, GenRL's connector, GenRL-TempD's
    distance over stochastic states."""
    from dataclasses import replace

    from founder_gym.grounding.train import (
        distance_dir,
        mapping_dir,
        reverse_dir,
        train_distance,
        train_mapping,
        train_reverse,
    )
    from founder_gym.grounding.train_genrl import connector_dir, train_connector
    from founder_gym.vlm.aligner import AlignerConfig, save_aligner, train_aligner
    from founder_gym.vlm.embed import embed_dataset, load_embeddings
    from founder_gym.worldmodel.encode import encode_dataset

    wm_dir = run / "wm"
    encode_dataset(wm_dir, dataset, progress=progress)
    embed_dataset(dataset.root, vlm, progress=progress)
    aligner = aligner_path(run, vlm)
    if not aligner.exists():
        model = train_aligner(
            torch.cat(load_embeddings(dataset.root, vlm.identity)),
            AlignerConfig(steps=config.aligner_steps),
            progress=progress,
        )
        save_aligner(model, aligner, vlm.identity)
    target = mapping_dir(wm_dir, vlm.identity)
    if not _done(target, config.mapping.steps):
        train_mapping(
            wm_dir, vlm.identity, config.mapping, resume=_started(target), progress=progress
        )
    target = distance_dir(wm_dir)
    if not _done(target, config.distance.steps):
        train_distance(wm_dir, config.distance, resume=_started(target), progress=progress)
    if reward in ("genrl", "genrl_tempd"):
        target = connector_dir(wm_dir, vlm.identity)
        if not _done(target, config.mapping.steps):
            train_connector(wm_dir, vlm.identity, config.mapping, _started(target), progress)
    if reward == "genrl_tempd":
        stoch = replace(config.distance, stoch_only=True)
        target = distance_dir(wm_dir, stoch_only=True)
        if not _done(target, stoch.steps):
            train_distance(wm_dir, stoch, resume=_started(target), progress=progress)
    target = reverse_dir(wm_dir, vlm.identity)
    if reward == "wm_clip" and not _done(target, config.mapping.steps):
        train_reverse(
            wm_dir, vlm.identity, config.mapping, resume=_started(target), progress=progress
        )


def aligner_path(run: Path, vlm: VideoLanguageModel) -> Path:
    return run / f"aligner-{vlm.identity}.safetensors"
