"""Goal-conditioned actor and critic over ``concat(z_t, z_g)`` features, and the return
utilities of DreamerV3's actor-critic.

Shapes: features ``(..., 2F)`` (state and goal features of size ``F`` each), actions
``(..., A)`` in the model form of :class:`~founder_gym.common.actions.ActionSpec`: in
``[-1, 1]`` (``box``) or one one-hot per slot, concatenated (``discrete``: ``A = n``;
``multi_discrete``: ``A = sum(nvec)``).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from founder_gym.behavior.config import BehaviorConfig
from founder_gym.common import distributed
from founder_gym.common.actions import ActionSpec
from founder_gym.common.distributions import TwoHot
from founder_gym.worldmodel.networks import goal_projection, mlp, split_forward


class Actor(nn.Module):
    """pi(a | z_t, z_g): tanh-squashed Gaussian (``box``), or a factorised unimix categorical,
    one per slot, with straight-through one-hot samples (``discrete``: one slot;
    ``multi_discrete``: ``K`` independent slots, log-probabilities and entropies summed).

    Args:
        inp: input size ``2F`` (or ``F + G``).
        actions: the action space (a plain int ``A`` is a box of that size).
        config: behaviour settings (sizes, std range, unimix).
    """

    def __init__(self, inp: int, actions: ActionSpec | int, config: BehaviorConfig) -> None:
        super().__init__()
        if isinstance(actions, int):
            actions = ActionSpec("box", (actions,))
        self.actions = actions
        self.discrete = actions.discrete
        self.action_dim = actions.dim
        self.config = config
        out = actions.dim if actions.discrete else 2 * actions.dim
        self.net = mlp(inp, config.units, config.layers, out)

    def forward(
        self,
        x: torch.Tensor,
        deterministic: bool = False,
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Returns ``(action (..., A), log_prob (...), entropy (...))`` for features
        ``x`` ``(..., 2F)``; continuous actions carry gradients (reparameterised), integer
        ones straight-through (the one-hot's value, the probabilities' gradient).

        Args:
            x: ``(..., 2F)`` features.
            deterministic: the mode (the tanh of the mean, or each slot's most likely index).
            generator: the RNG of the sample (on ``x``'s device); torch's global RNG when None.
        """
        return self._act(self.net(x), deterministic, generator)

    def goal_part(self, goal: torch.Tensor) -> torch.Tensor:
        """The goal half of the first layer, ``(N, G) -> (N, units)``: computed once per
        rollout and reused at every step by :meth:`act_split`."""
        return goal_projection(self.net, goal)

    def act_split(
        self,
        feat: torch.Tensor,
        goal_part: torch.Tensor,
        deterministic: bool = False,
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``forward(concat(feat, goal))`` from ``(N, F)`` features and the goal's
        :meth:`goal_part` (a Linear over a concatenation is the sum of its halves)."""
        return self._act(split_forward(self.net, feat, goal_part), deterministic, generator)

    def _slot(
        self, logits: torch.Tensor, deterministic: bool, generator: torch.Generator | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One categorical slot: logits ``(..., n)`` -> straight-through one-hot ``(..., n)``,
        log-probability and entropy ``(...)``."""
        n = logits.shape[-1]
        probs = logits.softmax(-1)
        probs = (1 - self.config.unimix) * probs + self.config.unimix / n
        logp_all = probs.log()
        if deterministic:
            index = probs.argmax(-1)
        else:
            flat = probs.detach().reshape(-1, n)
            index = torch.multinomial(flat, 1, generator=generator).reshape(probs.shape[:-1])
        onehot = F.one_hot(index, n).to(probs.dtype)
        action = onehot + probs - probs.detach()
        return action, (logp_all * onehot).sum(-1), -(probs * logp_all).sum(-1)

    def _act(
        self, raw: torch.Tensor, deterministic: bool, generator: torch.Generator | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        c = self.config
        if self.discrete:
            slots = [
                self._slot(logits, deterministic, generator)
                for logits in raw.split(self.actions.nvec, -1)
            ]
            if len(slots) == 1:
                return slots[0]
            actions, logps, ents = zip(*slots, strict=True)
            return torch.cat(actions, -1), torch.stack(logps).sum(0), torch.stack(ents).sum(0)
        mean, raw_std = raw.chunk(2, -1)
        std = (c.max_std - c.min_std) * torch.sigmoid(raw_std + 2.0) + c.min_std
        if deterministic:
            pre = mean
        elif generator is None:
            pre = mean + std * torch.randn_like(std)
        else:
            noise = torch.randn(std.shape, generator=generator, dtype=std.dtype, device=std.device)
            pre = mean + std * noise
        action = torch.tanh(pre)
        normal_logp = -0.5 * ((pre - mean) / std).pow(2) - std.log() - 0.5 * math.log(2 * math.pi)
        logp = (normal_logp - torch.log1p(-action.pow(2) + 1e-6)).sum(-1)
        if c.squash_entropy:
            # one-sample estimate of the squashed distribution's entropy, -log pi(a): its
            # log-Jacobian term falls without bound as tanh saturates, so the bonus keeps
            # the mean off the action bounds (where the return's gradient vanishes)
            entropy = -logp
        else:
            entropy = (0.5 + 0.5 * math.log(2 * math.pi) + std.log()).sum(-1)
        return action, logp, entropy


class Critic(nn.Module):
    """v(z_t, z_g) with a two-hot symlog output."""

    def __init__(self, inp: int, config: BehaviorConfig) -> None:
        super().__init__()
        self.net = mlp(inp, config.units, config.layers, config.critic_bins)
        nn.init.zeros_(self.net[-1].weight)
        nn.init.zeros_(self.net[-1].bias)
        self.twohot = TwoHot(config.critic_bins, -20.0, 20.0, symlog_space=True)

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Value ``(...)``."""
        return self.twohot.mean(self.net(x))

    def goal_part(self, goal: torch.Tensor) -> torch.Tensor:
        """The goal half of the first layer, ``(N, G) -> (N, units)``."""
        return goal_projection(self.net, goal)

    def logits_split(self, feat: torch.Tensor, goal_part: torch.Tensor) -> torch.Tensor:
        """``logits(concat(feat, goal))`` for ``(N, L, F)`` features of one goal per row."""
        return split_forward(self.net, feat, goal_part[:, None])


def lambda_returns(
    rewards: torch.Tensor, values: torch.Tensor, discounts: torch.Tensor, lam: float
) -> torch.Tensor:
    """TD(lambda) returns ``(N, H)``.

    Args:
        rewards: ``(N, H)``, reward of reaching step ``t + 1``.
        values: ``(N, H + 1)`` values of steps ``0..H``.
        discounts: ``(N, H)`` discount applied after step ``t``.
        lam: lambda.
    """
    returns = []
    last = values[:, -1]
    for t in reversed(range(rewards.shape[1])):
        last = rewards[:, t] + discounts[:, t] * ((1 - lam) * values[:, t + 1] + lam * last)
        returns.append(last)
    return torch.stack(returns[::-1], 1)


class Moments(nn.Module):
    """EMA of the 5th and 95th percentile of returns (DreamerV3's return normalisation)."""

    def __init__(self, decay: float, low: float = 0.05, high: float = 0.95) -> None:
        super().__init__()
        self.decay, self.low_q, self.high_q = decay, low, high
        self.register_buffer("low", torch.zeros(()))
        self.register_buffer("high", torch.zeros(()))
        self.register_buffer("count", torch.zeros(()))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Fold in the percentiles of ``x`` ``(N, ...)`` (of the global batch: the
        data-parallel ranks' shards are gathered first)."""
        flat = distributed.gather(x.detach().float()).flatten()
        low, high = torch.quantile(flat, self.low_q), torch.quantile(flat, self.high_q)
        if self.count == 0:
            self.low.copy_(low)
            self.high.copy_(high)
        else:
            self.low.mul_(self.decay).add_((1 - self.decay) * low)
            self.high.mul_(self.decay).add_((1 - self.decay) * high)
        self.count.add_(1)

    def scale(self) -> torch.Tensor:
        return torch.clamp(self.high - self.low, min=1.0)


class RunningStats(nn.Module):
    """EMA mean and std (reward normalisation)."""

    def __init__(self, decay: float = 0.99) -> None:
        super().__init__()
        self.decay = decay
        self.register_buffer("mean", torch.zeros(()))
        self.register_buffer("var", torch.ones(()))
        self.register_buffer("count", torch.zeros(()))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Fold in the mean and variance of ``x`` ``(N, ...)`` (over every rank's shard)."""
        flat = distributed.gather(x.detach().float())
        mean, var = flat.mean(), flat.var()
        if self.count == 0:
            self.mean.copy_(mean)
            self.var.copy_(var)
        else:
            self.mean.mul_(self.decay).add_((1 - self.decay) * mean)
            self.var.mul_(self.decay).add_((1 - self.decay) * var)
        self.count.add_(1)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / (self.var.sqrt() + 1e-6)
