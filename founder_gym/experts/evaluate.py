"""An expert scored with its task's ground-truth reward (``founder-gym expert eval``)."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from founder_gym.experts.load import Expert
from founder_gym.tasks import get_task, normalized_score

# Domains whose envs take pixels=False (physics only, nothing rendered).
PIXEL_FREE = ("cheetah", "walker", "stickman", "quadruped", "kitchen")


@dataclass(frozen=True)
class ExpertScore:
    """Episodes of an expert: mean return, success rate and the task's headline number
    (``normalized`` return for return tasks, ``success`` rate for success tasks)."""

    task: str
    episodes: int
    mean_return: float
    success_rate: float
    metric: str
    value: float

    def line(self) -> str:
        """``TASK normalized X.XX`` or ``TASK success X.XX``."""
        return f"{self.task} {self.metric} {self.value:.2f}"


def evaluate_expert(expert: Expert, task: str, episodes: int, seed: int = 0) -> ExpertScore:
    """Run ``episodes`` episodes (seeds ``seed``, ``seed + 1``, ...) without rendering.

    Raises:
        ValueError: ``episodes`` < 1.
    """
    import founder_gym.registry  # noqa: F401

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    spec = get_task(task)
    kwargs = {"pixels": False} if spec.domain in PIXEL_FREE else {}
    env = gym.make(spec.env_id, **kwargs)
    returns, successes = [], []
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=seed + episode)
            expert.reset(env, seed + episode)
            total, success, done = 0.0, False, False
            while not done:
                obs, reward, terminated, truncated, info = env.step(expert.act(env, obs))
                total += reward
                success = success or bool(info.get("success", False))
                done = terminated or truncated
            returns.append(total)
            successes.append(success)
    finally:
        env.close()
    mean = float(np.mean(returns))
    rate = float(np.mean(successes))
    if spec.metric == "success":
        return ExpertScore(task, episodes, mean, rate, "success", rate)
    return ExpertScore(task, episodes, mean, rate, "normalized", normalized_score(task, mean))
