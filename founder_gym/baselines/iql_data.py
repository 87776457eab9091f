"""The offline dataset as IQL transitions on clip embeddings, held in memory.

Transition ``t`` of an episode is ``(e_t, a_t, r_{t+1}, e_{t+1}, done)``: ``e_t`` the
cached embedding of the clip ending at step ``t`` (:mod:`founder_gym.vlm.embed`), ``a_t``
the action taken there, ``r_{t+1}`` the prompt reward of arriving at ``t + 1`` and
``done`` true only on the last transition of an episode that ended in a terminal state.
Each step's embedding is stored once; transitions index into it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from founder_gym.baselines.iql_networks import ActionCodec
from founder_gym.data.dataset import OfflineDataset


@dataclass
class Transitions:
    """All transitions of a dataset.

    Attributes:
        embeddings: float32 ``(S, D)``, every step of every episode in order.
        index: int64 ``(T,)``, row of ``e_t`` in ``embeddings`` (``e_{t+1}`` is the next row).
        actions: the codec's targets, float32 ``(T, A)`` or int64 ``(T, k)``.
        rewards: float32 ``(T,)``.
        dones: float32 ``(T,)``.
    """

    embeddings: torch.Tensor
    index: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    dones: torch.Tensor

    def __len__(self) -> int:
        return len(self.index)

    def batch(
        self, size: int, seed: int, step: int, device: torch.device
    ) -> dict[str, torch.Tensor]:
        """Batch ``step`` (a function of ``(seed, step)`` alone, so a resumed run draws the
        same batches): ``obs`` and ``next_obs`` ``(B, D)``, ``action``, ``reward`` and
        ``done`` ``(B,)``."""
        rows = torch.from_numpy(np.random.default_rng([seed, step]).integers(0, len(self), size))
        at = self.index[rows]
        return {
            "obs": self.embeddings[at].to(device),
            "next_obs": self.embeddings[at + 1].to(device),
            "action": self.actions[rows].to(device),
            "reward": self.rewards[rows].to(device),
            "done": self.dones[rows].to(device),
        }


def build_transitions(
    data: OfflineDataset,
    embeddings: list[torch.Tensor],
    rewards: list[torch.Tensor],
    codec: ActionCodec,
) -> Transitions:
    """Transitions of ``data`` from per-episode ``(N + 1, D)`` embeddings and ``(N + 1,)``
    rewards (entry ``t`` rewards arriving at step ``t``).

    Raises:
        ValueError: an episode whose embeddings or rewards do not have ``N + 1`` rows.
    """
    if len(embeddings) != len(data) or len(rewards) != len(data):
        raise ValueError(
            f"{data.root}: {len(embeddings)} embedded and {len(rewards)} rewarded episodes "
            f"for {len(data)} in the dataset"
        )
    index, actions, rew, done = [], [], [], []
    offset = 0
    for i in range(len(data)):
        n = int(data.lengths[i])
        if len(embeddings[i]) != n + 1 or len(rewards[i]) != n + 1:
            raise ValueError(
                f"{data.root}: episode {i} has {n + 1} steps but {len(embeddings[i])} "
                f"embeddings and {len(rewards[i])} rewards"
            )
        if n == 0:  # a lone first step: no transition
            offset += 1
            continue
        index.append(torch.arange(offset, offset + n))
        actions.append(codec.targets(data.actions(i)))
        rew.append(rewards[i][1:].float())
        flags = torch.zeros(n)
        flags[-1] = float(data.episode_terminated(i))
        done.append(flags)
        offset += n + 1
    return Transitions(
        torch.cat(embeddings).float(),
        torch.cat(index),
        torch.cat(actions),
        torch.cat(rew),
        torch.cat(done),
    )
