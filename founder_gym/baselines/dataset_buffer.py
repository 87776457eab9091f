"""An SB3 replay buffer that samples straight from an offline dataset on disk.

Nothing is copied into memory: each batch reads its frames from the memory-mapped episodes,
so a 100k-step pixel dataset costs its batch, not 2 x 100k frame stacks (SB3's own buffer
stores observations and next observations separately). Transition ``t`` of an episode is
``(stack(o_{t-K+1..t}), a_t, r_{t+1}, stack(o_{t-K+2..t+1}), done)`` with frames before
the first repeated, ``r_{t+1}`` a per-step reward array (the VLM reward of arriving at
``t + 1``) and ``done`` true only on a terminal last step.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from founder_gym.data.dataset import OfflineDataset


class DatasetReplayBuffer(ReplayBuffer):
    """Sample TD3 batches from ``dataset``.

    Args:
        dataset: the offline dataset.
        rewards: per episode a float32 ``(N + 1,)`` array: entry ``t`` rewards arriving at
            step ``t``.
        observation_space: channel-first ``Box(0, 255, (3 * K, S, S), uint8)``.
        action_space: the env's action space.
        frames: ``K``, the frame stack.
        seed: seed of the transition choice.
    """

    def __init__(
        self,
        dataset: OfflineDataset,
        rewards: list[np.ndarray],
        observation_space: gym.spaces.Box,
        action_space: gym.spaces.Box,
        frames: int = 3,
        device: str = "cpu",
        seed: int = 0,
    ) -> None:
        super().__init__(1, observation_space, action_space, device=device)
        if len(rewards) != len(dataset):
            raise ValueError(f"{len(rewards)} reward arrays for {len(dataset)} episodes")
        for i, r in enumerate(rewards):
            if len(r) != dataset.lengths[i] + 1:
                raise ValueError(
                    f"episode {i}: {len(r)} rewards for {dataset.lengths[i] + 1} steps"
                )
        self.dataset, self.rewards, self.frames = dataset, rewards, frames
        self._cumulative = np.cumsum(dataset.lengths)
        self._rng = np.random.default_rng(seed)
        self.full = True  # SB3 asks; sampling never depends on it here

    def size(self) -> int:
        return int(self._cumulative[-1])

    def _stack(self, images: np.ndarray, t: int) -> np.ndarray:
        idx = np.clip(np.arange(t - self.frames + 1, t + 1), 0, None)
        return np.concatenate([images[i].transpose(2, 0, 1) for i in idx], 0)

    def sample(self, batch_size: int, env: object = None) -> ReplayBufferSamples:
        flat = self._rng.integers(0, self.size(), batch_size)
        episodes = np.searchsorted(self._cumulative, flat, side="right")
        starts = self._cumulative - self.dataset.lengths
        steps = flat - starts[episodes]
        obs, nxt, act, rew, done = [], [], [], [], []
        for e, t in zip(episodes, steps, strict=True):
            e, t = int(e), int(t)
            images = self.dataset.images(e)
            obs.append(self._stack(images, t))
            nxt.append(self._stack(images, t + 1))
            act.append(self.dataset.actions(e)[t])
            rew.append(self.rewards[e][t + 1])
            done.append(t + 1 == self.dataset.lengths[e] and self.dataset.episode_terminated(e))

        def tensor(x: list, dtype: torch.dtype) -> torch.Tensor:
            return torch.as_tensor(np.stack(x), device=self.device).to(dtype)

        return ReplayBufferSamples(
            observations=tensor(obs, torch.uint8).float(),
            actions=tensor(act, torch.float32),
            next_observations=tensor(nxt, torch.uint8).float(),
            dones=tensor(done, torch.float32)[:, None],
            rewards=tensor(rew, torch.float32)[:, None],
            discounts=None,
        )
