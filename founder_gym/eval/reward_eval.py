"""Reward consistency of a method's reward function on trajectories with ground truth.

For each test episode the world model encodes the observations (posterior states), the
method's reward function scores every step against the prompt's goal, and the pseudo
return is the mean step reward; the true return is the task's ground-truth return from the
dataset's privileged rewards. The metrics are :mod:`founder_gym.eval.reward_metrics`'.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from founder_gym.data.dataset import OfflineDataset
from founder_gym.eval.reward_metrics import RewardConsistency, reward_consistency
from founder_gym.worldmodel.encode import encode_episodes
from founder_gym.worldmodel.model import WorldModel

RewardFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


@torch.no_grad()
def pseudo_and_true_returns(
    wm: WorldModel,
    reward_fn: RewardFn,
    goal: torch.Tensor,
    dataset: OfflineDataset,
    task: str,
    episodes: list[int],
) -> tuple[np.ndarray, np.ndarray]:
    """``(pseudo, true)`` per episode: mean step reward of ``reward_fn`` toward ``goal``
    ``(1, G)``, and the sum of the task's privileged rewards."""
    from founder_gym.grounding.states import state_features
    from founder_gym.tasks import get_task

    key = f"reward/{get_task(task).name}"
    pseudo, true = [], []
    for i in episodes:
        privileged = dataset.privileged(i)
        if key not in privileged:
            raise KeyError(
                f"{dataset.root}: episode {i} has no ground-truth {key!r}; known: {sorted(privileged)}"
            )
        states = encode_episodes(wm, dataset, [i])[0]
        feat = state_features(states["deter"], states["probs"].float(), sample=False)
        rewards = reward_fn(feat[None], goal.expand(1, -1))[0]
        pseudo.append(float(rewards.mean()))
        true.append(float(np.sum(privileged[key][1:])))
    return np.array(pseudo), np.array(true)


def evaluate_reward(
    wm: WorldModel,
    reward_fn: RewardFn,
    goal: torch.Tensor,
    dataset: OfflineDataset,
    task: str,
    episodes: list[int] | None = None,
) -> RewardConsistency:
    """The reward-consistency table row of one method on ``episodes`` (default: all)."""
    episodes = list(range(len(dataset))) if episodes is None else episodes
    pseudo, true = pseudo_and_true_returns(wm, reward_fn, goal, dataset, task, episodes)
    return reward_consistency(true, pseudo)
