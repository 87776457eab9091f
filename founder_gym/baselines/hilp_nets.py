"""HILP's settings and networks (Park et al. 2024, "Foundation Policies with Hilbert
Representations"), as the paper's zero-shot HILP baseline uses them.

- :class:`HilbertRepresentation`: the DrQ-v2 pixel encoder ``h(s)`` and two Hilbert heads
  ``phi_1, phi_2 : h -> R^d`` (with slowly tracking target copies). Each head defines a
  goal-conditioned value ``V_i(s, g) = -||phi_i(s) - phi_i(g)||``, trained by IQL's
  expectile regression, so that ``||phi(s) - phi(g)||`` approximates the temporal distance.
- :class:`SuccessorFeatures`: twin ``F_i(x, z, a) in R^d`` on ``x = (h, phi(s))`` with ``Q(s, a, z) = F(s, a, z)^T z``
  for the intrinsic reward ``phi(s')^T z`` (or ``(phi(s') - phi(s))^T z``).
- :class:`LatentActor`: the latent-conditioned policy ``pi(a | x, z)``, tanh-squashed.

``z`` lies on the sphere of radius ``sqrt(d)``, as in HILP's zero-shot RL code.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import torch
import torch.nn.functional as F
from torch import nn

from founder_gym.baselines.drq import DrQEncoder
from founder_gym.common.precision import check_precision
from founder_gym.common.presets import choose

FEATURE_TYPES = ("state", "diff")
ACTOR_LOSSES = ("ddpg", "awr")


@dataclass(frozen=True)
class HILPConfig:
    """HILP settings (defaults: HILP's zero-shot RL code where it has one).

    Attributes:
        frames: frame stack ``K`` of the pixel observation.
        steps: pretraining gradient steps (the Hilbert representation and the policy).
        batch_size: transitions per gradient step.
        lr: learning rate of the encoder, the successor features and the actor.
        phi_lr_scale: the Hilbert heads' learning rate is ``lr * phi_lr_scale``.
        latent_dim: ``d``, the size of ``phi(s)`` and of the latent ``z``.
        hidden_dim: hidden width of the heads, the successor features and the actor.
        features_dim: DrQ-v2 encoder output size.
        channels: channels of the encoder's convolutions (32 in DrQ-v2).
        pool: frames are average-pooled by this factor before the encoder (1: none).
        pad: random-shift padding in pixels (of the pooled frames).
        discount: discount of the Hilbert value and of the successor features.
        expectile: IQL expectile of the Hilbert value loss.
        phi_tau: Polyak rate of the target Hilbert heads.
        sf_tau: Polyak rate of the target successor features.
        mean_rate: rate of the running mean that centres ``phi`` (``phi(s) - mean``).
        p_trajectory_goal: chance that a Hilbert goal is a future step of the same episode
            (offset ``~ Geometric(1 - discount)``); otherwise a random dataset step.
        mix_ratio: share of the batch whose ``z`` is the task latent of a batch state
            (``Sigma^-1 phi(s')``) instead of a uniform draw on the sphere.
        feature_type: features of the task-latent regression: ``state`` (``phi(s')``, HILP's
            zero-shot default) or ``diff`` (``phi(s') - phi(s)``, the paper's equation).
        intrinsic_reward: the policy's reward ``w^T z``: ``w = phi(s')`` (``state``) or
            ``phi(s') - phi(s)`` (``diff``). Both have the same optimal policy (the ``diff``
            return is ``(1 - gamma) / gamma`` times the ``state`` one, less ``phi(s_0)^T z``).
        policy_noise, noise_clip: TD3 target-policy smoothing.
        policy_updates: successor-feature and actor steps per Hilbert step, on the same
            encoded batch with fresh latents (the small heads are cheap next to the encoder).
        actor_loss: ``ddpg`` (maximise ``Q(s, pi(s, z), z)``, HILP's zero-shot code) or
            ``awr`` (regress onto dataset actions weighted by ``exp(beta A / std(A))``,
            ``A = Q(s, a, z) - Q(s, pi(s, z), z)``).
        awr_temperature, awr_max_weight: AWR's ``beta`` and weight clip.
        bc_alpha: add TD3+BC's behaviour cloning with this alpha (``None``: plain DDPG, as
            HILP's code).
        inference_samples: reward-labelled transitions of the task-latent regression.
        inference_ridge: ridge of that regression, as a share of the largest eigenvalue of
            the features' second moment (0: plain least squares, as HILP's code). A ridge
            keeps the latent off the directions in which ``phi`` barely varies, which the
            plain fit can weight heavily and the policy cannot act on.
        checkpoint_every: pretraining steps between resumable checkpoints.
        log_every: pretraining steps between TensorBoard records.
        seed: seed.
        precision: ``auto``, ``fp32`` or ``bf16`` (autocast of the updates).
    """

    frames: int = 3
    steps: int = 20_000
    batch_size: int = 256
    lr: float = 1e-4
    phi_lr_scale: float = 5.0
    latent_dim: int = 50
    hidden_dim: int = 256
    features_dim: int = 50
    channels: int = 32
    pool: int = 1
    pad: int = 4
    discount: float = 0.98
    expectile: float = 0.5
    phi_tau: float = 0.005
    sf_tau: float = 0.01
    mean_rate: float = 0.005
    p_trajectory_goal: float = 0.625
    mix_ratio: float = 0.5
    feature_type: str = "state"
    intrinsic_reward: str = "state"
    policy_noise: float = 0.2
    noise_clip: float = 0.3
    policy_updates: int = 1
    actor_loss: str = "ddpg"
    awr_temperature: float = 3.0
    awr_max_weight: float = 100.0
    bc_alpha: float | None = None
    inference_samples: int = 10_000
    inference_ridge: float = 0.0
    checkpoint_every: int = 1000
    log_every: int = 50
    seed: int = 0
    precision: str = "auto"

    def __post_init__(self) -> None:
        check_precision(self.precision, "HILPConfig.precision")
        for name in (
            "frames",
            "steps",
            "batch_size",
            "lr",
            "phi_lr_scale",
            "latent_dim",
            "hidden_dim",
            "features_dim",
            "channels",
            "pool",
            "policy_updates",
            "awr_temperature",
            "awr_max_weight",
            "inference_samples",
            "checkpoint_every",
            "log_every",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"HILPConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("discount", "expectile", "phi_tau", "sf_tau", "mean_rate"):
            if not 0 < getattr(self, name) < 1:
                raise ValueError(
                    f"HILPConfig.{name} must be in (0, 1), got {getattr(self, name)!r}"
                )
        for name in ("p_trajectory_goal", "mix_ratio"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(
                    f"HILPConfig.{name} must be in [0, 1], got {getattr(self, name)!r}"
                )
        if not math.isfinite(self.inference_ridge) or self.inference_ridge < 0:
            raise ValueError(
                f"HILPConfig.inference_ridge must be >= 0, got {self.inference_ridge!r}"
            )
        if self.pad < 0 or self.policy_noise < 0 or self.noise_clip < 0:
            raise ValueError(
                "HILPConfig.pad, policy_noise and noise_clip must be >= 0, got "
                f"{self.pad!r}, {self.policy_noise!r}, {self.noise_clip!r}"
            )
        for name in ("feature_type", "intrinsic_reward"):
            if getattr(self, name) not in FEATURE_TYPES:
                raise ValueError(
                    f"HILPConfig.{name} must be one of {FEATURE_TYPES}, got {getattr(self, name)!r}"
                )
        if self.actor_loss not in ACTOR_LOSSES:
            raise ValueError(
                f"HILPConfig.actor_loss must be one of {ACTOR_LOSSES}, got {self.actor_loss!r}"
            )
        if self.bc_alpha is not None and self.bc_alpha <= 0:
            raise ValueError(f"HILPConfig.bc_alpha must be > 0 or None, got {self.bc_alpha!r}")


PRESETS: dict[str, HILPConfig] = {
    # A few minutes on 2 CPU cores: one frame pooled to 32x32 without random shifts (they
    # slowed the toy task's representation most), a short horizon (its arena is crossed in
    # about 13 steps), fast-tracking targets, and AWR with 4 policy steps per Hilbert step
    # (DDPG's tanh actor saturated before its critic ranked actions on the toy task).
    # 1600 steps: at 800 the prompted latent's policy beat random on the AVX2 CPU but not
    # on an AVX-512 one (final distance 1.08 against random's 1.30, same code and seed).
    # A ridge on the latent regression: the plain fit put 90-99.8% of the latent on the
    # directions of phi with variance under 1% of the largest, where the policy does not
    # act; it beat random (the test's 0.7x) on 4 of 9 seed and step pairs, a ridge of 0.1 on
    # 15 of 18 and one of 1.0 on 17 of 18 (results/issue19/session29).
    "tiny": HILPConfig(
        frames=1,
        steps=1600,
        batch_size=64,
        lr=1e-3,
        latent_dim=8,
        hidden_dim=64,
        features_dim=32,
        channels=8,
        pool=2,
        pad=0,
        discount=0.9,
        expectile=0.9,
        phi_tau=0.05,
        sf_tau=0.05,
        policy_updates=4,
        actor_loss="awr",
        inference_samples=1500,
        inference_ridge=1.0,
        checkpoint_every=200,
    ),
    "small": HILPConfig(),
    "paper": HILPConfig(steps=500_000, batch_size=1024, hidden_dim=1024),
}


def preset(name: str, **overrides: Any) -> HILPConfig:
    """The HILP config of preset ``name`` with fields replaced (raises ValueError)."""
    return choose(PRESETS, name, "HILP", **overrides)


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers of ``sizes`` with ReLU between them (none after the last)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def sample_sphere(n: int, dim: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """``(n, dim)`` latents uniform on the sphere of radius ``sqrt(dim)``."""
    return to_sphere(torch.randn(n, dim, generator=generator))


def to_sphere(z: torch.Tensor) -> torch.Tensor:
    """``(..., d)`` latents scaled onto the sphere of radius ``sqrt(d)``."""
    return math.sqrt(z.shape[-1]) * F.normalize(z, dim=-1)


class HilbertRepresentation(nn.Module):
    """Pixel encoder and the two Hilbert heads with their targets.

    Args:
        config: sizes.
        image_size: side ``S`` of the square frames.
    """

    def __init__(self, config: HILPConfig, image_size: int) -> None:
        super().__init__()
        if image_size % config.pool:
            raise ValueError(
                f"HILPConfig.pool={config.pool} does not divide the image size {image_size}"
            )
        side = image_size // config.pool
        space = gym.spaces.Box(0, 255, (3 * config.frames, side, side))
        self.pool = config.pool
        self.encoder = DrQEncoder(space, config.features_dim, config.pad, config.channels)
        sizes = [config.features_dim, config.hidden_dim, config.hidden_dim, config.latent_dim]
        self.phi1, self.phi2 = mlp(sizes), mlp(sizes)
        self.target_phi1, self.target_phi2 = copy.deepcopy(self.phi1), copy.deepcopy(self.phi2)
        for p in (*self.target_phi1.parameters(), *self.target_phi2.parameters()):
            p.requires_grad_(False)
        self.register_buffer("mean", torch.zeros(config.latent_dim))

    def encode(self, stacks: torch.Tensor) -> torch.Tensor:
        """uint8 frame stacks ``(B, 3K, S, S)`` -> features ``(B, features_dim)`` (pooled,
        then randomly shifted while training)."""
        x = stacks.float()
        if self.pool > 1:
            x = F.avg_pool2d(x, self.pool)
        return self.encoder(x.mul_(1.0 / 255.0).sub_(0.5))

    def phi(self, h: torch.Tensor) -> torch.Tensor:
        """The centred Hilbert representation ``(B, d)`` of features ``h`` ``(B, F)``."""
        return self.phi1(h) - self.mean

    def values(self, h: torch.Tensor, g: torch.Tensor, target: bool = False) -> torch.Tensor:
        """``(2, B)``: ``-||phi_i(s) - phi_i(g)||`` of both heads (``target``: detached)."""
        heads = (self.target_phi1, self.target_phi2) if target else (self.phi1, self.phi2)
        out = []
        for head in heads:
            sq = (head(h) - head(g)).pow(2).sum(-1)
            out.append(-torch.sqrt(sq + 1e-6))
        v = torch.stack(out)
        return v.detach() if target else v

    def soft_update(self, tau: float, mean_rate: float, h: torch.Tensor) -> None:
        """Polyak-update the target heads and the running mean of ``phi_1(h)``."""
        with torch.no_grad():
            for online, target in ((self.phi1, self.target_phi1), (self.phi2, self.target_phi2)):
                for p, q in zip(online.parameters(), target.parameters(), strict=True):
                    q.lerp_(p, tau)
            self.mean.lerp_(self.phi1(h).float().mean(0), mean_rate)


class SuccessorFeatures(nn.Module):
    """Twin successor features ``F_i(x, z, a)``, each ``(B, d)``, of the policy input
    ``x = (h, phi(s))`` ``(B, F + d)``."""

    def __init__(self, config: HILPConfig, action_dim: int) -> None:
        super().__init__()
        width = config.hidden_dim
        sizes = [config.features_dim + 2 * config.latent_dim + action_dim, width, width]
        self.f1 = mlp([*sizes, config.latent_dim])
        self.f2 = mlp([*sizes, config.latent_dim])

    def forward(
        self, h: torch.Tensor, z: torch.Tensor, a: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([h, z, a], -1)
        return self.f1(x), self.f2(x)


class LatentActor(nn.Module):
    """The deterministic latent-conditioned policy ``tanh(MLP(x, z))``, ``(B, A)``, of the
    policy input ``x = (h, phi(s))``."""

    def __init__(self, config: HILPConfig, action_dim: int) -> None:
        super().__init__()
        width = config.hidden_dim
        self.net = mlp([config.features_dim + 2 * config.latent_dim, width, width, action_dim])

    def forward(self, h: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(torch.cat([h, z], -1)))


class HILPNetworks(nn.Module):
    """Everything HILP pretrains, as one module (one checkpoint, one optimiser).

    Args:
        config: sizes.
        image_size: frame side ``S``.
        action_dim: ``A``.
    """

    def __init__(self, config: HILPConfig, image_size: int, action_dim: int) -> None:
        super().__init__()
        self.hilbert = HilbertRepresentation(config, image_size)
        self.sf = SuccessorFeatures(config, action_dim)
        self.target_sf = copy.deepcopy(self.sf)
        for p in self.target_sf.parameters():
            p.requires_grad_(False)
        self.actor = LatentActor(config, action_dim)

    def policy_input(self, h: torch.Tensor) -> torch.Tensor:
        """``(B, F + d)``: encoder features ``h`` ``(B, F)`` and ``phi(s)``, detached (the
        successor features and the actor never train the representation)."""
        return torch.cat([h, self.hilbert.phi(h)], -1).detach()

    def optimizer(self, config: HILPConfig) -> torch.optim.Adam:
        """Adam over the trained parameters; the Hilbert heads at ``phi_lr_scale`` x lr."""
        heads = [*self.hilbert.phi1.parameters(), *self.hilbert.phi2.parameters()]
        rest = [
            *self.hilbert.encoder.parameters(),
            *self.sf.parameters(),
            *self.actor.parameters(),
        ]
        return torch.optim.Adam(
            [
                {"params": rest, "lr": config.lr},
                {"params": heads, "lr": config.lr * config.phi_lr_scale},
            ]
        )
