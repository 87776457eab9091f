"""FOUNDER's pretraining stages on disk, each skipped when already done and resumed when
started (a larger step budget than the checkpoint's is trained on). Where each stage lives:
:class:`~founder_gym.common.run_layout.RunLayout`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from founder_gym.behavior.config import BehaviorConfig, UniversalConfig
from founder_gym.common import distributed
from founder_gym.common.errors import CheckpointError
from founder_gym.common.run_layout import RunLayout, WorldModelRun
from founder_gym.common.training_state import CONFIG_FILE, stage_done, stage_started
from founder_gym.data.dataset import OfflineDataset
from founder_gym.grounding.config import DistanceConfig, MappingConfig
from founder_gym.vlm.aligner import AlignerConfig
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
    aligner: AlignerConfig
    universal: UniversalConfig


def preset(
    name: str, image_size: int = 64, seed: int = 0, domain: str | None = None
) -> FounderConfig:
    """The configs of every stage for preset ``name`` (each stage's own ``preset(name)``),
    for images of ``image_size``, every stage seeded with ``seed``; ``domain`` (when known)
    picks domain budgets (``paper``: 100K behaviour steps for crafter and minedojo).

    Raises:
        ValueError: unknown preset.
    """
    from founder_gym.behavior import config as behavior
    from founder_gym.grounding import config as grounding
    from founder_gym.vlm import aligner
    from founder_gym.worldmodel import config as worldmodel

    wm = worldmodel.preset(name, image_size=image_size, seed=seed)
    ground = grounding.preset(name, seed=seed)
    return FounderConfig(
        wm.model,
        wm.train,
        ground.mapping,
        ground.distance,
        behavior.preset(name, domain=domain, seed=seed),
        aligner.preset(name),
        behavior.universal_preset(name),
    )


STAGES = ("wm", "mapping", "distance", "behavior", "aligner", "universal")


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
        if name == "wm":
            changes["wm_train"] = replace(config.wm_train, steps=int(steps))
        else:
            changes[name] = replace(getattr(config, name), steps=int(steps))
    return replace(config, **changes)


# The posterior of each world-model kind (run_layout.WORLD_MODEL_DIRS): FOUNDER's sees h_t,
# GenRL's the observation alone; everything else is the preset's.
POSTERIOR_OF_KIND = {"founder": "history", "genrl": "observation"}


def world_model_config(config: FounderConfig, kind: str) -> WorldModelConfig:
    """The world-model config of ``kind``: the preset's, with that kind's posterior.

    Raises:
        ValueError: an unknown kind.
    """
    from dataclasses import replace

    if kind not in POSTERIOR_OF_KIND:
        raise ValueError(f"unknown world-model kind {kind!r}; kinds: {sorted(POSTERIOR_OF_KIND)}")
    return replace(config.wm, posterior=POSTERIOR_OF_KIND[kind])


def pretrain_world_model(
    layout: RunLayout,
    dataset: OfflineDataset,
    config: FounderConfig,
    progress: bool,
    kind: str = "founder",
) -> None:
    """Train (or finish) the run's world model of ``kind`` up to ``config.wm_train.steps``."""
    from founder_gym.worldmodel.trainer import train_world_model

    model = world_model_config(config, kind)
    wm_dir = layout.world_model(kind).root
    steps = config.wm_train.steps
    if stage_done(wm_dir, steps):
        return
    started = (wm_dir / CONFIG_FILE).exists()
    if started and not stage_started(wm_dir):
        raise CheckpointError(f"{wm_dir} holds a world-model run without a checkpoint; remove it")
    train_world_model(
        dataset, wm_dir, model, config.wm_train, resume=started, steps=steps, progress=progress
    )


def pretrain_grounding(
    layout: RunLayout,
    dataset: OfflineDataset,
    vlm: VideoLanguageModel,
    config: FounderConfig,
    progress: bool,
    kind: str = "founder",
    stages: tuple[str, ...] = ("mapping", "distance"),
) -> None:
    """The stages every method shares, each only if missing: encoding (by the world model
    of ``kind``), clip embeddings, aligner, and of ``stages`` the mapping Q(z | e) and the
    distance D (a reward method adds its own afterwards). With data-parallel ranks, rank 0
    alone encodes, embeds and fits the aligner (files the others then read); all ranks
    train the mapping and the distance together."""
    from founder_gym.grounding.train import grounding_done, train_distance, train_mapping

    wm = layout.world_model(kind)
    if distributed.is_main():
        _encode_embed_align(layout, wm, dataset, vlm, config, progress)
    distributed.barrier()
    target = wm.mapping(vlm.identity)
    if "mapping" in stages and not grounding_done(target, wm.root, config.mapping.steps):
        train_mapping(
            wm.root,
            vlm.identity,
            config.mapping,
            resume=stage_started(target),
            progress=progress,
            dataset=dataset,
        )
    target = wm.distance()
    if "distance" in stages and not grounding_done(target, wm.root, config.distance.steps):
        train_distance(
            wm.root,
            config.distance,
            resume=stage_started(target),
            progress=progress,
            dataset=dataset,
        )


def _encode_embed_align(
    layout: RunLayout,
    wm: WorldModelRun,
    dataset: OfflineDataset,
    vlm: VideoLanguageModel,
    config: FounderConfig,
    progress: bool,
) -> None:
    """The encoded states, the clip embeddings and the aligner, each only if missing."""
    from founder_gym.vlm.aligner import (
        aligner_split,
        diagnose_aligner,
        for_vlm,
        save_aligner,
        train_aligner,
    )
    from founder_gym.vlm.embed import embed_dataset, load_embeddings
    from founder_gym.worldmodel.encode import encode_dataset

    encode_dataset(wm.root, dataset, progress=progress)
    embed_dataset(dataset.root, vlm, progress=progress)
    aligner = layout.aligner(vlm.identity)
    if not aligner.exists():
        embeddings = load_embeddings(dataset.root, vlm.identity)
        train_eps, held_eps = aligner_split(len(embeddings))
        model = train_aligner(
            torch.cat([embeddings[i] for i in train_eps]),
            for_vlm(config.aligner, vlm),
            progress=progress,
        )
        save_aligner(model, aligner, vlm.identity)
        out = layout.aligner_diagnostic(vlm.identity)
        diagnose_aligner(model, vlm, dataset, embeddings, held_eps, out, train_eps == held_eps)


def record_pretraining(
    layout: RunLayout,
    data: OfflineDataset,
    domain: str,
    preset_name: str,
    vlm_identity: str,
    seed: int,
) -> None:
    """``RUN/founder.json``: what the shared pretraining is (written by the first agent;
    later agents of any reward and seed must match its domain, preset, VLM and dataset).

    Raises:
        ValueError: another domain, preset or VLM than the run's.
        DatasetError: another dataset than the run's (the message names both).
    """
    import json

    from founder_gym.data.storage import DatasetError
    from founder_gym.worldmodel.trainer import dataset_summary

    summary = dataset_summary(data)
    meta = {
        "domain": domain,
        "preset": preset_name,
        "vlm": vlm_identity,
        "dataset": summary["root"],
        "dataset_summary": summary,
        "pretraining_seed": seed,
    }
    path = layout.meta
    if not path.exists() and distributed.is_main():
        path.write_text(json.dumps(meta, indent=2))
    distributed.barrier()  # data-parallel ranks check what rank 0 wrote
    old = json.loads(path.read_text())
    for key in ("domain", "preset", "vlm"):
        if old.get(key) != meta[key]:
            raise ValueError(
                f"{path}: the run was made with {key}={old.get(key)!r}, this agent has "
                f"{meta[key]!r}; use another run_dir"
            )
    recorded = old.get("dataset_summary") or {"root": old.get("dataset")}
    same = {k: v for k, v in recorded.items() if k != "root"} == {
        k: v for k, v in summary.items() if k != "root" and k in recorded
    }
    if recorded.get("root") != summary["root"] or not same:
        root = layout.root
        raise DatasetError(
            f"{root} holds the pretraining of dataset {recorded.get('root')} "
            f"({recorded}); {data.root} is another dataset ({summary}). Give this "
            "dataset another run directory (run_dir=..., --run DIR), or remove "
            f"{root} to pretrain on it there"
        )
