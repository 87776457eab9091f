"""Reward consistency on the offline dataset's episodes (``reward-eval --dataset-episodes``):
a quick check of a run that has no trained policies yet, not the paper's protocol (that
is :mod:`founder_gym.eval.reward_eval`, on the policies' test episodes).

For each chosen dataset episode the world model encodes the observations (posterior
states), every method's reward scores ``z_1 .. z_T`` against the prompt's goal (sequence
rewards over the whole episode), and the ground truth is the task's privileged per-step
reward ``r_1 .. r_T`` recorded in the dataset; both sides are averaged per episode, as in
the paper's metrics.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from founder_gym.data.dataset import OfflineDataset
from founder_gym.eval.reward_eval import MethodReward, consistency_table, score_trajectory
from founder_gym.worldmodel.encode import encode_episodes
from founder_gym.worldmodel.model import WorldModel


@torch.no_grad()
def dataset_step_rewards(
    models: dict[str, WorldModel],
    methods: Sequence[MethodReward],
    dataset: OfflineDataset,
    task: str,
    episodes: Sequence[int],
) -> tuple[list[np.ndarray], dict[str, list[np.ndarray]]]:
    """``(true, pseudo)``: per episode the ``(T,)`` privileged rewards of ``task``, and per
    method its ``(T,)`` rewards of the episode's posterior states under its own world model
    (``models``: kind -> world model, see ``MethodReward.world_model``).

    Raises:
        KeyError: an episode without the task's privileged reward.
    """
    from founder_gym.grounding.states import state_features
    from founder_gym.tasks import get_task

    key = f"reward/{get_task(task).name}"
    true: list[np.ndarray] = []
    pseudo: dict[str, list[np.ndarray]] = {m.name: [] for m in methods}
    for i in episodes:
        privileged = dataset.privileged(i)
        if key not in privileged:
            raise KeyError(
                f"{dataset.root}: episode {i} has no ground-truth {key!r}; known: {sorted(privileged)}"
            )
        feats = {}
        for kind in {m.world_model for m in methods}:
            states = encode_episodes(models[kind], dataset, [i])[0]
            feats[kind] = state_features(states["deter"], states["probs"].float(), sample=False)
        true.append(np.asarray(privileged[key][1:], np.float64))
        for m in methods:
            pseudo[m.name].append(score_trajectory(m, feats[m.world_model]))
    return true, pseudo


def evaluate_reward_on_dataset(
    models: dict[str, WorldModel],
    methods: Sequence[MethodReward],
    dataset: OfflineDataset,
    task: str,
    episodes: Sequence[int] | None = None,
) -> dict[str, dict]:
    """Each method's metrics on ``episodes`` (default: all) of ``dataset``."""
    episodes = list(range(len(dataset))) if episodes is None else list(episodes)
    true, pseudo = dataset_step_rewards(models, methods, dataset, task, episodes)
    return consistency_table(true, pseudo)
