"""Random-policy rollouts of registered tasks (the demo's baseline table)."""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from founder_gym.tasks import episode_score, get_task, normalized_score


@dataclass
class RolloutResult:
    """One episode of one task.

    Attributes:
        env_id: the gymnasium id.
        episode_return: sum of ground-truth rewards.
        success: whether ``info["success"]`` was true at any step (None for tasks without it).
        normalized: :func:`founder_gym.normalized_score` of the episode's score (its return,
            or its success for success-rate tasks).
        steps: agent steps taken.
        frames: uint8 ``(N, S, S, 3)``, the first ``N`` images of the episode.
    """

    env_id: str
    episode_return: float
    success: bool | None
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
        total, steps, done, success = 0.0, 0, False, None
        while not done:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            total += reward
            if "success" in info:
                success = bool(success) or bool(info["success"])
            steps += 1
            done = terminated or truncated
            if len(frames) < keep_frames:
                frames.append(obs["image"])
    finally:
        env.close()
    score = episode_score(env_id, total, bool(success))
    return RolloutResult(
        env_id, total, success, normalized_score(env_id, score), steps, np.stack(frames)
    )
