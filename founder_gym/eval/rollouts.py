"""Random-policy rollouts of registered tasks (the demo's baseline table)."""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from founder_gym.tasks import get_task, normalized_score


@dataclass
class RolloutResult:
    """One episode of one task.

    Attributes:
        env_id: the gymnasium id.
        episode_return: sum of ground-truth rewards.
        normalized: :func:`founder_gym.normalized_score` of the return.
        steps: agent steps taken.
        frames: uint8 ``(N, S, S, 3)``, the first ``N`` images of the episode.
    """

    env_id: str
    episode_return: float
    normalized: float
    steps: int
    frames: np.ndarray = field(repr=False)


def random_rollout(env_id: str, seed: int = 0, keep_frames: int = 32) -> RolloutResult:
    """Run one episode of uniform random actions.

    Args:
        env_id: a founder-gym id.
        seed: seeds the env reset and the action sampler.
        keep_frames: how many leading frames to keep for videos.
    """
    get_task(env_id)  # a clear error for unknown tasks before gymnasium's
    env = gym.make(env_id)
    try:
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        frames = [obs["image"]]
        total, steps, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            total += reward
            steps += 1
            done = terminated or truncated
            if len(frames) < keep_frames:
                frames.append(obs["image"])
    finally:
        env.close()
    return RolloutResult(env_id, total, normalized_score(env_id, total), steps, np.stack(frames))
