"""The temporal-distance predictor D(z_t, z_g) and its pair sampler.

Positives: ``(z_t, z_{t+c})`` of one episode, ``0 <= c < T``, target ``c / T``; negatives:
states of two different episodes, target 1 (the largest distance). The output is a two-hot
distribution over bins in ``[0, 1]``; the prediction is its mean. FOUNDER's reward is
``-D(z_t, z_g)``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from founder_gym.common.distributions import TwoHot
from founder_gym.grounding.config import DistanceConfig
from founder_gym.grounding.states import EncodedStates
from founder_gym.worldmodel.networks import goal_projection, mlp, split_forward


class TemporalDistance(nn.Module):
    """D(z, g) over world-model features ``(N, F)`` of a state and a goal."""

    def __init__(self, feat_size: int, config: DistanceConfig) -> None:
        super().__init__()
        self.feat_size = feat_size
        self.config = config
        self.net = mlp(2 * feat_size, config.units, config.layers, config.bins)
        self.twohot = TwoHot(config.bins, 0.0, 1.0)

    def logits(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """``(..., F)`` state and goal features -> ``(..., bins)`` logits.

        ``goal`` may broadcast against ``state`` (e.g. ``(N, 1, F)`` goals for ``(N, H, F)``
        imagined states): the first layer, linear in ``concat(state, goal)``, is split into
        its state and goal halves so each goal row is multiplied once.
        """
        if state.shape[-1] != self.feat_size or goal.shape[-1] != self.feat_size:
            raise ValueError(
                f"distance inputs must have {self.feat_size} features, got "
                f"{state.shape[-1]} and {goal.shape[-1]}"
            )
        return split_forward(self.net, state, goal_projection(self.net, goal))

    def forward(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Predicted normalised distance ``(...)`` in ``[0, 1]``."""
        return self.twohot.mean(self.logits(state, goal))

    def loss(
        self, state: torch.Tensor, goal: torch.Tensor, target: torch.Tensor
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        logits = self.logits(state, goal)
        loss = self.twohot.loss(logits, target).mean()
        pred = self.twohot.mean(logits.detach())
        return loss, {"loss": loss.detach(), "mae": (pred - target).abs().mean()}


class PairSampler:
    """Training pairs of :class:`TemporalDistance` from encoded states.

    Batch ``k`` is drawn from a generator seeded by ``(seed, k)``.

    Args:
        states: the encoded dataset.
        episodes: the episodes to draw from (at least two, each with ``>= seq_len`` steps
            for positives).
        config: ``seq_len``, fractions, batch size, seed.
    """

    def __init__(self, states: EncodedStates, episodes: np.ndarray, config: DistanceConfig) -> None:
        self.states = states
        self.config = config
        episodes = np.asarray(episodes, np.int64)
        long = episodes[states.lengths[episodes] >= config.seq_len]
        if len(episodes) < 2 or len(long) == 0:
            raise ValueError(
                f"the distance predictor needs >= 2 episodes and one of >= {config.seq_len} "
                f"steps (seq_len), got {len(episodes)} episodes, {len(long)} long enough"
            )
        self.episodes = episodes
        self.long = long

    def sample(self, index: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(state, goal, target, is_positive)``: features ``(B, F)``, targets ``(B,)``."""
        c = self.config
        rng = np.random.default_rng((c.seed, index))
        gen = torch.Generator().manual_seed(int(rng.integers(2**31)))
        s = self.states
        n_neg = round(c.batch_size * c.negative_fraction)
        n_pos = c.batch_size - n_neg
        ep = self.long[rng.integers(0, len(self.long), n_pos)]
        start = rng.integers(0, s.lengths[ep] - c.seq_len + 1)
        gap = rng.integers(0, c.seq_len, n_pos)
        a_pos = s.starts[ep] + start
        b_pos = a_pos + gap
        ea = self.episodes[rng.integers(0, len(self.episodes), n_neg)]
        shift = rng.integers(1, len(self.episodes), n_neg)
        eb = self.episodes[(np.searchsorted(self.episodes, ea) + shift) % len(self.episodes)]
        a_neg = s.starts[ea] + rng.integers(0, s.lengths[ea])
        b_neg = s.starts[eb] + rng.integers(0, s.lengths[eb])
        rows_a = torch.from_numpy(np.concatenate([a_pos, a_neg]))
        rows_b = torch.from_numpy(np.concatenate([b_pos, b_neg]))
        target = torch.from_numpy(
            np.concatenate([gap / c.seq_len, np.ones(n_neg)]).astype(np.float32)
        )
        state = s.features(rows_a, sample=True, generator=gen)
        as_probs = torch.from_numpy(rng.random(c.batch_size) < c.goal_probs_fraction)
        goal_sample = s.features(rows_b, sample=True, generator=gen)
        goal_mean = s.features(rows_b, sample=False)
        goal = torch.where(as_probs[:, None], goal_mean, goal_sample)
        if c.stoch_only:  # GenRL-TempD: visual (stochastic) states only
            deter = s.deter.shape[1]
            state, goal = state[:, deter:], goal[:, deter:]
        positive = torch.cat(
            [torch.ones(n_pos, dtype=torch.bool), torch.zeros(n_neg, dtype=torch.bool)]
        )
        return state, goal, target, positive
