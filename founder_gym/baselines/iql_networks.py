"""IQL's networks on VLM clip embeddings, for every action space.

An :class:`ActionCodec` turns a gymnasium action space into what the networks use:

- ``Box``: actions scaled to ``[-1, 1]`` where the bounds are finite (raw otherwise); the
  policy is a Gaussian whose mean goes through ``tanh`` (bounded spaces), with a
  state-independent log standard deviation; its mode is the mean, samples are clipped.
- ``Discrete``: one categorical; ``MultiDiscrete``: one categorical per slot. The critics
  see one-hot actions (concatenated over slots), the policy's log-probability of a
  MultiDiscrete action is the sum over its slots.

:class:`IQLNetworks` holds the observation normalisation (the dataset's per-dimension mean
and standard deviation, as buffers), the twin ``Q(s, a)``, their target copies, ``V(s)``
and the policy, so that one safetensors file holds everything an agent acts with.
"""

from __future__ import annotations

import copy
import itertools
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

CRITICS = 2  # IQL's twin critics


def mlp(inputs: int, hidden: tuple[int, ...], outputs: int) -> nn.Sequential:
    """``Linear -> ReLU`` per hidden layer, then a linear output layer."""
    layers: list[nn.Module] = []
    width = inputs
    for h in hidden:
        layers += [nn.Linear(width, h), nn.ReLU()]
        width = h
    layers.append(nn.Linear(width, outputs))
    return nn.Sequential(*layers)


class EnsembleMLP(nn.Module):
    """``members`` MLPs of the same shape evaluated in one batched matmul per layer:
    ``(M, N, inputs)`` -> ``(M, N, outputs)`` (IQL's twin critics in one pass)."""

    def __init__(self, members: int, inputs: int, hidden: tuple[int, ...], outputs: int) -> None:
        super().__init__()
        widths = (inputs, *hidden, outputs)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in itertools.pairwise(widths):
            bound = 1.0 / fan_in**0.5  # nn.Linear's default initialisation
            self.weights.append(
                nn.Parameter(torch.empty(members, fan_in, fan_out).uniform_(-bound, bound))
            )
            self.biases.append(
                nn.Parameter(torch.empty(members, 1, fan_out).uniform_(-bound, bound))
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(b, x, w)
            if i < last:
                x = F.relu(x)
        return x


@dataclass(frozen=True)
class ActionCodec:
    """How the networks see one action space.

    Attributes:
        kind: ``box``, ``discrete`` or ``multidiscrete``.
        low, high: Box bounds ``(A,)`` (``None`` for the discrete kinds).
        nvec: choices per slot (``(n,)`` for Discrete).
        start: first value of each slot (gymnasium's ``start``).
    """

    kind: str
    low: np.ndarray | None = None
    high: np.ndarray | None = None
    nvec: tuple[int, ...] = ()
    start: tuple[int, ...] = ()

    @classmethod
    def of(cls, space: gym.Space) -> ActionCodec:
        """The codec of ``space``.

        Raises:
            TypeError: not a Box, Discrete or MultiDiscrete space.
        """
        if isinstance(space, gym.spaces.Box):
            if len(space.shape) != 1:
                raise TypeError(f"IQL needs a 1-d Box action space, got shape {space.shape}")
            return cls("box", space.low.astype(np.float32), space.high.astype(np.float32))
        if isinstance(space, gym.spaces.Discrete):
            return cls("discrete", nvec=(int(space.n),), start=(int(space.start),))
        if isinstance(space, gym.spaces.MultiDiscrete):
            if space.nvec.ndim != 1:
                raise TypeError(f"IQL needs a 1-d MultiDiscrete space, got nvec {space.nvec}")
            start = getattr(space, "start", np.zeros_like(space.nvec))
            return cls(
                "multidiscrete",
                nvec=tuple(int(n) for n in space.nvec),
                start=tuple(int(s) for s in start),
            )
        raise TypeError(f"IQL handles Box, Discrete and MultiDiscrete action spaces, got {space!r}")

    @property
    def bounded(self) -> bool:
        """A Box whose every bound is finite (actions are scaled to ``[-1, 1]``)."""
        return (
            self.kind == "box"
            and bool(np.isfinite(self.low).all())
            and bool(np.isfinite(self.high).all())
        )

    @property
    def critic_dim(self) -> int:
        """Width of the action as the critics see it."""
        return len(self.low) if self.kind == "box" else int(sum(self.nvec))

    def targets(self, actions: np.ndarray) -> torch.Tensor:
        """Stored actions -> what the networks train on.

        Args:
            actions: ``(N, A)`` floats (Box); ``(N,)`` ints or ``(N, n)`` one-hots
                (Discrete); ``(N, k)`` ints or floats (MultiDiscrete).

        Returns:
            Box: float32 ``(N, A)`` (in ``[-1, 1]`` when bounded); discrete kinds: int64
            ``(N, k)`` choice indices counted from 0 (``k = 1`` for Discrete).

        Raises:
            ValueError: a shape or a value the space does not hold.
        """
        actions = np.asarray(actions)
        n = len(actions)
        if self.kind == "box":
            x = actions.reshape(n, -1).astype(np.float32)
            if x.shape[1] != len(self.low):
                raise ValueError(f"actions of width {x.shape[1]}, the space's is {len(self.low)}")
            if self.bounded:
                x = np.clip(x, self.low, self.high)
                span = np.where(self.high > self.low, self.high - self.low, 1.0)
                x = 2.0 * (x - self.low) / span - 1.0
            return torch.from_numpy(x)
        if self.kind == "discrete" and actions.ndim == 2 and actions.shape[1] == self.nvec[0] > 1:
            index = actions.argmax(1)[:, None]  # one-hot rows
        else:
            index = np.rint(actions.reshape(n, -1)).astype(np.int64) - np.asarray(self.start)
        if index.shape[1] != len(self.nvec):
            raise ValueError(f"actions with {index.shape[1]} slots, the space has {len(self.nvec)}")
        if (index < 0).any() or (index >= np.asarray(self.nvec)).any():
            raise ValueError(f"actions outside the space's choices {list(self.nvec)}")
        return torch.from_numpy(index)

    def critic_input(self, target: torch.Tensor) -> torch.Tensor:
        """Targets (see :meth:`targets`) -> float ``(N, critic_dim)`` (one-hots for discrete)."""
        if self.kind == "box":
            return target
        return torch.cat(
            [F.one_hot(target[:, i], n).float() for i, n in enumerate(self.nvec)], dim=1
        )

    def to_env(self, target: torch.Tensor) -> np.ndarray:
        """Policy outputs -> env actions: float32 ``(N, A)``, int64 ``(N,)`` (Discrete) or
        int64 ``(N, k)`` (MultiDiscrete)."""
        x = target.detach().cpu().numpy()
        if self.kind == "box":
            if self.bounded:
                x = self.low + (np.clip(x, -1.0, 1.0) + 1.0) / 2.0 * (self.high - self.low)
            return x.astype(np.float32)
        x = x + np.asarray(self.start)
        return x[:, 0] if self.kind == "discrete" else x


class GaussianPolicy(nn.Module):
    """``pi(a | s)`` for Box actions: ``N(mean(s), exp(log_std))`` per dimension."""

    def __init__(
        self,
        obs_dim: int,
        hidden: tuple[int, ...],
        codec: ActionCodec,
        log_std: tuple[float, float],
    ) -> None:
        super().__init__()
        self.net = mlp(obs_dim, hidden, codec.critic_dim)
        self.log_std = nn.Parameter(torch.zeros(codec.critic_dim))
        self.squash, self.log_std_range = codec.bounded, log_std

    def _dist(self, obs: torch.Tensor) -> torch.distributions.Normal:
        mean = self.net(obs)
        if self.squash:
            mean = torch.tanh(mean)
        std = self.log_std.clamp(*self.log_std_range).exp()
        return torch.distributions.Normal(mean, std.expand_as(mean))

    def log_prob(self, obs: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """``(N, D)``, ``(N, A)`` -> ``(N,)``."""
        return self._dist(obs).log_prob(target).sum(-1)

    def act(
        self, obs: torch.Tensor, deterministic: bool, generator: torch.Generator
    ) -> torch.Tensor:
        """``(N, D)`` -> ``(N, A)``: the mean, or a sample (clipped to ``[-1, 1]`` when bounded)."""
        dist = self._dist(obs)
        if deterministic:
            return dist.mean
        sample = dist.mean + dist.stddev * torch.randn(
            dist.mean.shape, generator=generator, device=obs.device
        )
        return sample.clamp(-1.0, 1.0) if self.squash else sample


class CategoricalPolicy(nn.Module):
    """``pi(a | s)`` for discrete actions: one categorical per slot (one for Discrete)."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...], codec: ActionCodec) -> None:
        super().__init__()
        self.nvec = codec.nvec
        self.net = mlp(obs_dim, hidden, int(sum(codec.nvec)))

    def _logits(self, obs: torch.Tensor) -> list[torch.Tensor]:
        return list(torch.split(self.net(obs), list(self.nvec), dim=1))

    def log_prob(self, obs: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """``(N, D)``, int64 ``(N, k)`` -> ``(N,)``, summed over slots."""
        logps = [
            F.log_softmax(logits, 1).gather(1, target[:, i : i + 1])[:, 0]
            for i, logits in enumerate(self._logits(obs))
        ]
        return torch.stack(logps, 1).sum(1)

    def act(
        self, obs: torch.Tensor, deterministic: bool, generator: torch.Generator
    ) -> torch.Tensor:
        """``(N, D)`` -> int64 ``(N, k)``: each slot's most likely choice, or a sample."""
        picks = [
            logits.argmax(1)
            if deterministic
            else torch.multinomial(F.softmax(logits, 1), 1, generator=generator)[:, 0]
            for logits in self._logits(obs)
        ]
        return torch.stack(picks, 1)


class IQLNetworks(nn.Module):
    """Everything IQL trains and acts with.

    Args:
        obs_dim: ``D``, the VLM's embedding size.
        codec: the action space's codec.
        hidden: hidden layers of every network.
        log_std: the Gaussian policy's log standard deviation range.
    """

    def __init__(
        self,
        obs_dim: int,
        codec: ActionCodec,
        hidden: tuple[int, ...],
        log_std: tuple[float, float],
    ) -> None:
        super().__init__()
        self.codec = codec
        self.register_buffer("obs_mean", torch.zeros(obs_dim))
        self.register_buffer("obs_std", torch.ones(obs_dim))
        self.critics = EnsembleMLP(CRITICS, obs_dim + codec.critic_dim, hidden, 1)
        self.critics_target = copy.deepcopy(self.critics)
        for p in self.critics_target.parameters():
            p.requires_grad_(False)
        self.value = mlp(obs_dim, hidden, 1)
        self.policy: GaussianPolicy | CategoricalPolicy = (
            GaussianPolicy(obs_dim, hidden, codec, log_std)
            if codec.kind == "box"
            else CategoricalPolicy(obs_dim, hidden, codec)
        )

    def set_normalisation(self, observations: torch.Tensor, min_std: float) -> None:
        """Per-dimension mean and standard deviation (at least ``min_std``) of ``(N, D)``."""
        self.obs_mean.copy_(observations.mean(0))
        self.obs_std.copy_(observations.std(0).clamp_min(min_std))

    def normalise(self, obs: torch.Tensor) -> torch.Tensor:
        """Raw embeddings ``(N, D)`` -> standardised ``(N, D)``."""
        return (obs - self.obs_mean) / self.obs_std

    def q(self, obs: torch.Tensor, action: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Normalised ``(N, D)`` and critic actions ``(N, C)`` -> ``(2, N)`` twin values."""
        x = torch.cat([obs, action], 1).expand(CRITICS, -1, -1)
        return (self.critics_target if target else self.critics)(x)[..., 0]

    @torch.no_grad()
    def update_targets(self, tau: float) -> None:
        """Polyak-average the critics into their targets by ``tau``."""
        for p, t in zip(self.critics.parameters(), self.critics_target.parameters(), strict=True):
            t.lerp_(p, tau)
