"""Typed configuration of the grounding stage: mapping function and temporal distance.

Presets ``tiny`` / ``small`` / ``paper`` as for the world model. The ensemble of five
stochastic heads is the paper's; network sizes follow the world model's MLP widths.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

from founder_gym.common.precision import check_precision
from founder_gym.common.presets import choose


def _check_positive(config: Any, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(config, name)
        if value <= 0:
            raise ValueError(f"{type(config).__name__}.{name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class StageTraining:
    """Training settings shared by the grounding modules.

    Attributes:
        steps, batch_size, lr: training.
        grad_clip: bound of the global gradient norm.
        checkpoint_every, log_every: steps between checkpoints / TensorBoard scalars.
        holdout_every: every n-th episode is held out for the diagnostic.
        seed: seed of weights and batches.
        precision: ``auto`` (bf16 autocast where this machine runs it faster), ``fp32`` or
            ``bf16`` (:mod:`founder_gym.common.precision`).
    """

    steps: int = 5000
    batch_size: int = 256
    lr: float = 3e-4
    grad_clip: float = 100.0
    checkpoint_every: int = 1000
    log_every: int = 50
    holdout_every: int = 10
    seed: int = 0
    precision: str = "auto"

    def __post_init__(self) -> None:
        _check_positive(
            self, ("steps", "batch_size", "lr", "grad_clip", "checkpoint_every", "log_every")
        )
        check_precision(self.precision, f"{type(self).__name__}.precision")


@dataclass(frozen=True)
class MappingConfig(StageTraining):
    """The mapping function Q(z | e) and its autoencoder decoder P(e | z) (also the sizes of
    WM-CLIP's reverse map and GenRL's connector), plus :class:`StageTraining`'s fields.

    Attributes:
        units: width of the hidden layers.
        layers: hidden layers of the encoder Q and of the decoder P.
        ensemble: stochastic output heads (Plan2Explore-style ensemble).
        min_std: lower bound of the Gaussian std of the deterministic part.
        kl_scale: weight of the KL terms.
        recon_scale: weight of the embedding reconstruction (MSE of the L2-normalised
            embedding, i.e. a unit-variance Gaussian log-likelihood up to a constant).
    """

    units: int = 512
    layers: int = 2
    ensemble: int = 5
    min_std: float = 0.1
    kl_scale: float = 1.0
    recon_scale: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_positive(self, ("units", "ensemble", "min_std"))
        if self.layers < 1:
            raise ValueError(f"MappingConfig.layers must be >= 1, got {self.layers!r}")


@dataclass(frozen=True)
class DistanceConfig(StageTraining):
    """The temporal-distance predictor D(z_t, z_g), plus :class:`StageTraining`'s fields.

    Attributes:
        units, layers: MLP over ``concat(z_t, z_g)``.
        stoch_only: predict from the stochastic parts only (GenRL-TempD's variant).
        bins: two-hot bins evenly spaced in ``[0, 1]``.
        seq_len: ``T``: positives are pairs ``(z_t, z_{t+c})``, ``0 <= c < T`` of one episode,
            target ``c / T``.
        negative_fraction: share of each batch drawn from two different episodes (target 1).
        goal_probs_fraction: share of pairs whose goal side is given as class probabilities
            instead of a one-hot sample (goals from the mapping function are means).
    """

    units: int = 512
    layers: int = 3
    stoch_only: bool = False
    bins: int = 51
    seq_len: int = 64
    negative_fraction: float = 0.25
    goal_probs_fraction: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_positive(self, ("units", "layers", "seq_len"))
        if self.bins < 2:
            raise ValueError(f"DistanceConfig.bins must be >= 2, got {self.bins!r}")
        for name in ("negative_fraction", "goal_probs_fraction"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"DistanceConfig.{name} must be in [0, 1], got {value!r}")


@dataclass(frozen=True)
class GroundingConfig:
    """The grounding stage's two modules: the mapping function and the distance predictor."""

    mapping: MappingConfig
    distance: DistanceConfig


PRESETS: dict[str, GroundingConfig] = {
    "tiny": GroundingConfig(
        MappingConfig(
            units=64,
            layers=1,
            ensemble=2,
            steps=300,
            batch_size=64,
            lr=1e-3,
            checkpoint_every=100,
            log_every=20,
        ),
        DistanceConfig(
            units=64,
            layers=2,
            bins=21,
            seq_len=48,  # pairs up to 48 steps apart: half a reach episode, the arena's span
            steps=300,
            batch_size=64,
            lr=1e-3,
            checkpoint_every=100,
            log_every=20,
        ),
    ),
    "small": GroundingConfig(MappingConfig(), DistanceConfig()),
    # The paper pretrains every component for 500K gradient steps (its experiments
    # section); GenRL's connector and WM-CLIP's reverse map train with the mapping's config.
    "paper": GroundingConfig(
        MappingConfig(units=1024, steps=500_000, batch_size=512, checkpoint_every=5000),
        DistanceConfig(units=1024, layers=4, steps=500_000, batch_size=512, checkpoint_every=5000),
    ),
}


def preset(name: str, **overrides: Any) -> GroundingConfig:
    """The grounding configs of preset ``name``; ``overrides`` set fields of both modules
    where they exist (e.g. ``steps``, ``seed``).

    Raises:
        ValueError: unknown preset or override.
    """
    chosen = choose(PRESETS, name, "grounding")
    given = {k: v for k, v in overrides.items() if v is not None}
    mapping_fields = {f.name for f in fields(MappingConfig)}
    distance_fields = {f.name for f in fields(DistanceConfig)}
    unknown = sorted(set(given) - mapping_fields - distance_fields)
    if unknown:
        raise ValueError(f"unknown grounding options {unknown}")
    return GroundingConfig(
        replace(chosen.mapping, **{k: v for k, v in given.items() if k in mapping_fields}),
        replace(chosen.distance, **{k: v for k, v in given.items() if k in distance_fields}),
    )
