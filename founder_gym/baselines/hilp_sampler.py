"""HILP's training batches, read straight from an offline dataset on disk.

A batch holds transitions ``(stack(o_{t-K+1..t}), a_t, stack(o_{t-K+2..t+1}))`` (frames before
an episode's first repeated, as :mod:`founder_gym.baselines.dataset_buffer`) and a Hilbert
goal per transition: with probability ``p_trajectory_goal`` the step ``t + k`` of the same
episode with ``k ~ Geometric(1 - discount)`` (clipped to its last step), else a uniformly
random dataset step. ``at_goal`` marks goals that are the transition's own state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from founder_gym.data.dataset import OfflineDataset


@dataclass
class HILPBatch:
    """One batch: uint8 ``obs``, ``next_obs``, ``goal`` ``(B, 3K, S, S)``, float32 ``action``
    ``(B, A)``, bool ``at_goal`` ``(B,)`` and ``terminal`` ``(B,)`` (``o_{t+1}`` ends its episode
    by termination)."""

    obs: torch.Tensor
    action: torch.Tensor
    next_obs: torch.Tensor
    goal: torch.Tensor
    at_goal: torch.Tensor
    terminal: torch.Tensor


def frame_stack(images: np.ndarray, t: int, frames: int) -> np.ndarray:
    """Channel-first ``(3K, S, S)`` stack of ``images[t-K+1..t]`` (``(N + 1, S, S, 3)``)."""
    idx = np.clip(np.arange(t - frames + 1, t + 1), 0, None)
    return np.ascontiguousarray(images[idx].transpose(0, 3, 1, 2)).reshape(-1, *images.shape[1:3])


class TransitionSampler:
    """Draw :class:`HILPBatch` es (and reward-labelled transitions) from ``dataset``.

    Args:
        dataset: the offline dataset (Box actions).
        frames: ``K``.
        discount: goal offsets are ``Geometric(1 - discount)``.
        p_trajectory_goal: chance of a goal from the transition's own episode.
        seed: seed.
    """

    def __init__(
        self,
        dataset: OfflineDataset,
        frames: int,
        discount: float,
        p_trajectory_goal: float,
        seed: int = 0,
    ) -> None:
        if dataset.total_steps == 0:
            raise ValueError(f"{dataset.root}: the dataset has no transitions")
        self.dataset, self.frames = dataset, frames
        self.discount, self.p_trajectory_goal = discount, p_trajectory_goal
        self.rng = np.random.default_rng(seed)
        self._cumulative = np.cumsum(dataset.lengths)
        self._starts = self._cumulative - dataset.lengths

    def locate(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``n`` uniform transitions as (episode ``(n,)``, step ``(n,)``)."""
        flat = self.rng.integers(0, int(self._cumulative[-1]), n)
        episodes = np.searchsorted(self._cumulative, flat, side="right")
        return episodes, flat - self._starts[episodes]

    def stacks(self, episodes: np.ndarray, steps: np.ndarray) -> torch.Tensor:
        """uint8 ``(n, 3K, S, S)`` frame stacks ending at ``steps`` of ``episodes``."""
        out = [
            frame_stack(self.dataset.images(int(e)), int(t), self.frames)
            for e, t in zip(episodes, steps, strict=True)
        ]
        return torch.from_numpy(np.stack(out))

    def sample(self, batch_size: int) -> HILPBatch:
        """A batch of ``batch_size`` transitions with their Hilbert goals."""
        episodes, steps = self.locate(batch_size)
        offsets = self.rng.geometric(1.0 - self.discount, batch_size)
        lengths = self.dataset.lengths[episodes]
        goal_ep, goal_t = episodes.copy(), np.minimum(steps + offsets, lengths)
        random_ep, random_t = self.locate(batch_size)
        use_random = self.rng.random(batch_size) >= self.p_trajectory_goal
        goal_ep[use_random], goal_t[use_random] = random_ep[use_random], random_t[use_random]
        actions = np.stack(
            [self.dataset.actions(int(e))[int(t)] for e, t in zip(episodes, steps, strict=True)]
        )
        terminal = np.array(
            [
                t + 1 == lengths[i] and self.dataset.episode_terminated(int(episodes[i]))
                for i, t in enumerate(steps)
            ],
            bool,
        )
        return HILPBatch(
            obs=self.stacks(episodes, steps),
            action=torch.from_numpy(actions.astype(np.float32)),
            next_obs=self.stacks(episodes, steps + 1),
            goal=self.stacks(goal_ep, goal_t),
            at_goal=torch.from_numpy((goal_ep == episodes) & (goal_t == steps)),
            terminal=torch.from_numpy(terminal),
        )
