"""Typed configuration of the world model and its training, with presets.

Presets: ``tiny`` (tests, seconds), ``small`` (a 2-core CPU: the largest model that still
trains at a useful speed there), ``paper`` (GenRL/FOUNDER's DreamerV3 sizes, for a GPU).
The optimiser and loss constants are DreamerV3 v1's, which GenRL and FOUNDER use.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from founder_gym.common.precision import check_precision
from founder_gym.common.presets import choose

IMAGE_LOSSES = ("mse", "symlog")
# What the posterior q(s_t | ...) sees: "history" (DreamerV3, FOUNDER: h_t and the image
# embedding) or "observation" (GenRL: the image embedding alone, so s_t holds one frame).
POSTERIORS = ("history", "observation")


def _positive(name: str, value: float) -> None:
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class WorldModelConfig:
    """Sizes and loss constants of the RSSM world model.

    Attributes:
        image_size: side ``S`` of the square ``(S, S, 3)`` images; ``S / 2**len(cnn_mults)``
            must be a whole number (the encoder's last feature map side).
        cnn_depth: channels of the first conv layer; layer ``i`` has ``cnn_depth * cnn_mults[i]``.
        cnn_mults: depth multipliers of the stride-2 conv layers.
        kernel: conv kernel size.
        deter: GRU (deterministic state ``h``) size.
        hidden: width of the RSSM's input and output layers.
        stoch: categorical variables of the stochastic state ``s``.
        classes: classes of each variable.
        units: width of the continue head's MLP.
        mlp_layers: hidden layers of the continue head.
        unimix: uniform mixture of the categorical probabilities.
        image_loss: ``mse`` on pixels in ``[-0.5, 0.5]`` or ``symlog`` (MSE in symlog space).
        kl_dyn: scale of the dynamics KL (trains the prior).
        kl_rep: scale of the representation KL (trains the posterior).
        free_bits: KL (nats, summed over variables) below which neither KL term is trained.
        cont_scale: scale of the continue loss.
        posterior: what the posterior sees: ``history`` (``q(s_t | h_t, embed(o_t))``,
            DreamerV3 and FOUNDER) or ``observation`` (``q(s_t | embed(o_t))``, GenRL's: the
            stochastic state holds the current frame only).
    """

    image_size: int = 64
    cnn_depth: int = 16
    cnn_mults: tuple[int, ...] = (1, 2, 4, 8)
    kernel: int = 4
    deter: int = 256
    hidden: int = 256
    stoch: int = 32
    classes: int = 32
    units: int = 256
    mlp_layers: int = 2
    unimix: float = 0.01
    image_loss: str = "mse"
    kl_dyn: float = 0.5
    kl_rep: float = 0.1
    free_bits: float = 1.0
    cont_scale: float = 1.0
    posterior: str = "history"

    def __post_init__(self) -> None:
        if self.posterior not in POSTERIORS:
            raise ValueError(f"posterior must be one of {POSTERIORS}, got {self.posterior!r}")
        for name in ("image_size", "cnn_depth", "kernel", "deter", "hidden", "stoch", "classes"):
            _positive(name, getattr(self, name))
        _positive("units", self.units)
        if not self.cnn_mults or any(m < 1 for m in self.cnn_mults):
            raise ValueError(f"cnn_mults must be positive integers, got {self.cnn_mults!r}")
        side = self.image_size / 2 ** len(self.cnn_mults)
        if side != int(side) or side < 1:
            raise ValueError(
                f"image_size {self.image_size} is not divisible by 2**{len(self.cnn_mults)} "
                f"(one halving per entry of cnn_mults {self.cnn_mults})"
            )
        if not 0.0 <= self.unimix < 1.0:
            raise ValueError(f"unimix must be in [0, 1), got {self.unimix!r}")
        if self.image_loss not in IMAGE_LOSSES:
            raise ValueError(f"image_loss must be one of {IMAGE_LOSSES}, got {self.image_loss!r}")
        if self.mlp_layers < 0 or self.free_bits < 0:
            raise ValueError("mlp_layers and free_bits must be >= 0")

    @property
    def stoch_size(self) -> int:
        """Flat size of the stochastic state, ``stoch * classes``."""
        return self.stoch * self.classes

    @property
    def feat_size(self) -> int:
        """Size of a state's features ``concat(h, s)``."""
        return self.deter + self.stoch_size

    @property
    def min_side(self) -> int:
        """Side of the encoder's last feature map."""
        return self.image_size // 2 ** len(self.cnn_mults)


@dataclass(frozen=True)
class TrainConfig:
    """How the world model is trained.

    Attributes:
        steps: gradient steps of the run (``--resume`` continues up to this many).
        batch_size: sequences per batch ``B``.
        seq_len: steps per sequence ``T``.
        lr: Adam learning rate.
        eps: Adam epsilon.
        grad_clip: gradient norm clip.
        precision: ``auto`` (bf16 where this machine runs it faster, see
            :mod:`founder_gym.common.precision`), ``fp32`` or ``bf16`` (autocast of the conv
            encoder and decoder).
        compile: ``torch.compile`` the encoder and decoder.
        channels_last: channels-last memory format for the convolutions.
        recompute: keep only the inputs of the conv encoder and decoder in training and
            recompute their activations in the backward pass (activation checkpointing):
            less memory for about one more forward pass of each.
        log_every: steps between TensorBoard scalars.
        video_every: steps between open-loop prediction GIFs (0: only at the end).
        checkpoint_every: steps between checkpoints (one is always written at the end).
        context: open-loop videos: observed frames before imagination starts.
        openloop_horizon: open-loop videos: imagined steps.
        prefetch: batches the sampler prepares ahead.
        seed: seed of the initial weights, the batches and the latent samples.
    """

    steps: int = 2000
    batch_size: int = 16
    seq_len: int = 32
    lr: float = 1e-4
    eps: float = 1e-8
    grad_clip: float = 1000.0
    precision: str = "auto"
    compile: bool = False
    channels_last: bool = False
    recompute: bool = False
    log_every: int = 25
    video_every: int = 500
    checkpoint_every: int = 250
    context: int = 5
    openloop_horizon: int = 15
    prefetch: int = 2
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "seq_len", "lr", "eps", "grad_clip", "log_every"):
            _positive(name, getattr(self, name))
        for name in ("checkpoint_every", "context", "openloop_horizon"):
            _positive(name, getattr(self, name))
        check_precision(self.precision)
        if self.video_every < 0 or self.prefetch < 0:
            raise ValueError("video_every and prefetch must be >= 0")


@dataclass(frozen=True)
class Preset:
    """A named pair of model and training configs."""

    model: WorldModelConfig = field(default_factory=WorldModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)


PRESETS: dict[str, Preset] = {
    # tiny: the toy reach task learned in under a minute on 2 cores. A 16x16 stochastic
    # state (8x8 carried less than the free-bits nat and never encoded the point) and a high
    # learning rate: 800 steps reconstruct the point better than copying the last frame.
    "tiny": Preset(
        WorldModelConfig(
            cnn_depth=8, deter=64, hidden=64, stoch=16, classes=16, units=64, mlp_layers=1
        ),
        TrainConfig(
            steps=800,
            batch_size=8,
            seq_len=8,
            lr=2e-3,
            log_every=10,
            video_every=0,
            checkpoint_every=100,
            context=3,
            openloop_horizon=4,
            prefetch=0,
        ),
    ),
    "small": Preset(WorldModelConfig(), TrainConfig()),
    "paper": Preset(
        WorldModelConfig(cnn_depth=48, deter=1024, hidden=1024, units=1024),
        TrainConfig(
            steps=500_000,
            batch_size=48,
            seq_len=48,
            log_every=100,
            video_every=5000,
            checkpoint_every=5000,
        ),
    ),
}


def preset(name: str, image_size: int | None = None, **train_overrides: Any) -> Preset:
    """The preset ``name``, for images of ``image_size`` and with training fields replaced.

    Raises:
        ValueError: unknown preset or a bad override value.
    """
    chosen = choose(PRESETS, name, "world-model")
    model = chosen.model if image_size is None else replace(chosen.model, image_size=image_size)
    known = {f.name for f in fields(TrainConfig)}
    unknown = set(train_overrides) - known
    if unknown:
        raise ValueError(f"unknown training options {sorted(unknown)}")
    given = {k: v for k, v in train_overrides.items() if v is not None}
    return Preset(model, replace(chosen.train, **given))


def to_json(config: WorldModelConfig | TrainConfig) -> str:
    """The config as JSON."""
    return json.dumps(asdict(config), sort_keys=True)


def model_config_from_dict(values: dict[str, Any]) -> WorldModelConfig:
    """Rebuild a :class:`WorldModelConfig` stored by :func:`to_json`.

    Raises:
        ValueError: unknown fields or bad values.
    """
    known = {f.name for f in fields(WorldModelConfig)}
    unknown = set(values) - known
    if unknown:
        raise ValueError(f"unknown world-model config fields {sorted(unknown)}")
    values = dict(values)
    if "cnn_mults" in values:
        values["cnn_mults"] = tuple(values["cnn_mults"])
    return WorldModelConfig(**values)


def train_config_from_dict(values: dict[str, Any]) -> TrainConfig:
    """Rebuild a :class:`TrainConfig` stored by :func:`to_json`."""
    known = {f.name for f in fields(TrainConfig)}
    unknown = set(values) - known
    if unknown:
        raise ValueError(f"unknown training config fields {sorted(unknown)}")
    return TrainConfig(**values)
