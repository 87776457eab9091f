"""Test buffers of behaviour learning: a trained policy's episodes in the real env, kept as
the world model's latent trajectories beside the simulator's ground-truth rewards (what the
paper's Table 3 scores).

A policy is a behaviour folder ``RUN/behavior/{reward}-{prompt}-seed{k}/`` (its actor, its
goal tensors, its ``config.json``). It acts in the env from rendered pixels: at every step
the world model's posterior filters ``z_t = (h_t, s_t)`` from the new image and the previous
action (the state the policy acts on), and the env returns the task's ground-truth reward of
the action. A trajectory holds ``z_0 .. z_T`` and ``r_1 .. r_T``: ``r_t`` is the reward of
the step that led to ``z_t``, the convention of the dataset's rewards and of imagination.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from founder_gym.behavior.config import BehaviorConfig
from founder_gym.behavior.policy import GoalPolicy
from founder_gym.behavior.train import load_behavior
from founder_gym.grounding.mapping import MappingFunction
from founder_gym.methods.base import RewardMethod
from founder_gym.tasks import get_task
from founder_gym.worldmodel.model import WorldModel


@dataclass(frozen=True)
class RolloutConfig:
    """How each policy's test episodes are run.

    Attributes:
        episodes: episodes per policy (run side by side; episode ``i`` resets with
            ``seed + i``).
        seed: first reset seed, and the seed of the policy's goal and latent samples.
        deterministic: act with the actor's mode and the posterior's mode (as ``evaluate``
            does by default); else sample both.
        max_steps: cut episodes after this many steps (default: the task's length).
    """

    episodes: int = 10
    seed: int = 0
    deterministic: bool = True
    max_steps: int | None = None

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise ValueError(f"RolloutConfig.episodes must be >= 1, got {self.episodes}")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f"RolloutConfig.max_steps must be >= 1, got {self.max_steps}")


@dataclass
class LatentTrajectory:
    """One test episode of one policy.

    Attributes:
        policy: the behaviour folder's name.
        reward: the method the policy was trained with.
        episode: its index among the policy's episodes.
        feat: ``(T + 1, F)`` posterior features ``z_0 .. z_T`` of the policy's world model.
        rewards: ``(T,)`` ground-truth rewards ``r_1 .. r_T``.
        images: uint8 ``(T + 1, S, S, 3)`` the observations ``o_0 .. o_T``.
        actions: float32 ``(T, A)`` the actions ``a_0 .. a_{T-1}`` as the world model takes
            them (one-hot for discrete actions), to encode the episode with another world
            model (:func:`encode_trajectory`).
    """

    policy: str
    reward: str
    episode: int
    feat: torch.Tensor
    rewards: np.ndarray
    images: np.ndarray
    actions: np.ndarray

    @property
    def steps(self) -> int:
        return len(self.rewards)


@dataclass
class BehaviorPolicy:
    """A behaviour folder loaded for acting.

    Attributes:
        folder: the folder.
        policy: acts from images.
        meta: its ``config.json`` (``prompt``, ``reward``, ``vlm``, ``config``, ...).
        goal: ``(1, G)`` the goal it is conditioned on.
        embedding: ``(1, E)`` its prompt's VLM embedding.
        config: its behaviour config.
    """

    folder: Path
    policy: GoalPolicy
    meta: dict[str, Any]
    goal: torch.Tensor
    embedding: torch.Tensor
    config: BehaviorConfig


def load_behavior_policy(
    folder: str | Path,
    wm: WorldModel,
    mapping: MappingFunction,
    method: RewardMethod,
    seed: int = 0,
) -> BehaviorPolicy:
    """The policy of a behaviour folder, acting toward its goals the way its agent does
    (``method.goal_fn``: the mean goal, or samples of ``Q(z | e_g)`` with ``goal_sample``).

    Raises:
        CheckpointError: not a trained behaviour folder, or one whose goal file has no
            prompt ``embedding``.
    """
    from founder_gym.common.errors import CheckpointError

    folder = Path(folder)
    learner, meta, goals = load_behavior(folder, wm.config.feat_size, wm.action_dim)
    if "embedding" not in goals:
        raise CheckpointError(
            f"{folder}: its goal file holds {sorted(goals)}, no prompt 'embedding'"
        )
    config = learner.config
    goal_fn = method.goal_fn(goals["goal"], goals["embedding"], mapping, config)
    policy = GoalPolicy(wm, learner.actor, goal_fn, config.goal_every, seed)
    return BehaviorPolicy(folder, policy, meta, goals["goal"], goals["embedding"], config)


@torch.no_grad()
def roll_out(
    behavior: BehaviorPolicy,
    task: str,
    config: RolloutConfig,
    env_kwargs: dict[str, Any] | None = None,
) -> list[LatentTrajectory]:
    """``config.episodes`` episodes of ``behavior`` on ``task``'s env (scored by the task's
    ground-truth reward), as latent trajectories.

    Raises:
        ValueError: an unknown task.
    """
    spec = get_task(task)
    n = config.episodes
    kwargs = dict(env_kwargs or {})
    envs = gym.vector.SyncVectorEnv([lambda: gym.make(spec.env_id, **kwargs) for _ in range(n)])
    try:
        obs, _ = envs.reset(seed=[config.seed + i for i in range(n)])
        action, state = behavior.policy.act(
            obs["image"], None, np.ones(n, bool), config.deterministic
        )
        feats: list[list[np.ndarray]] = [[_feat(state, i)] for i in range(n)]
        images: list[list[np.ndarray]] = [[obs["image"][i]] for i in range(n)]
        actions: list[list[np.ndarray]] = [[] for _ in range(n)]
        rewards: list[list[float]] = [[] for _ in range(n)]
        alive = np.ones(n, bool)
        for _ in range(config.max_steps or spec.episode_steps):
            taken = np.asarray(state[2], np.float32)  # the world model's form of ``action``
            # next-step autoreset: the step that ends an episode returns its last observation
            obs, reward, term, trunc, _ = envs.step(action)
            for i in np.flatnonzero(alive):
                rewards[i].append(float(reward[i]))
                actions[i].append(taken[i])
                images[i].append(obs["image"][i])
            stepped = alive.copy()
            alive &= ~(term | trunc)
            action, state = behavior.policy.act(
                obs["image"], state, np.zeros(n, bool), config.deterministic
            )
            for i in np.flatnonzero(stepped):
                feats[i].append(_feat(state, i))
            if not alive.any():
                break
    finally:
        envs.close()
    name, reward_name = behavior.folder.name, str(behavior.meta.get("reward"))
    return [
        LatentTrajectory(
            name,
            reward_name,
            i,
            torch.from_numpy(np.stack(feats[i])),
            np.asarray(rewards[i], np.float64),
            np.stack(images[i]),
            np.stack(actions[i]),
        )
        for i in range(n)
    ]


@torch.no_grad()
def encode_trajectory(wm: WorldModel, trajectory: LatentTrajectory) -> torch.Tensor:
    """``(T + 1, F)`` the posterior features (modes) of ``wm`` along ``trajectory``'s
    observations and actions: the episode seen by another world model than its policy's."""
    actions = torch.from_numpy(trajectory.actions)
    if actions.shape[-1] != wm.action_dim:
        raise ValueError(
            f"{trajectory.policy}: actions of size {actions.shape[-1]}, the world model "
            f"takes {wm.action_dim}"
        )
    shifted = torch.cat([actions.new_zeros(1, wm.action_dim), actions])[None]  # a_{t-1} at t
    first = torch.zeros(1, len(trajectory.images), dtype=torch.bool)
    first[0, 0] = True
    post, _ = wm.observe(torch.from_numpy(trajectory.images)[None], shifted, first, sample=False)
    return post.feat[0]


def _feat(state: tuple[np.ndarray, ...], i: int) -> np.ndarray:
    """``(F,)`` ``concat(h, s)`` of env ``i`` from a policy state."""
    return np.concatenate([state[0][i], state[1][i]]).astype(np.float32)
