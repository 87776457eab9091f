"""Where reach episodes end: the measure the end-to-end tests compare agents by."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from founder_gym.envs.reach import TARGETS
from founder_gym.tasks import get_task


def final_distance(
    agent: Any,
    target: str,
    episodes: int,
    steps: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
) -> float:
    """Mean distance to reach ``target`` after ``steps`` steps of ``episodes`` episodes
    (``agent`` None: uniform random actions of the env's action space drawn with ``seed``)."""
    env_id = get_task(f"reach-{target}").env_id
    kwargs = env_kwargs or {}
    env = gym.vector.SyncVectorEnv([lambda: gym.make(env_id, **kwargs)] * episodes)
    obs, _ = env.reset(seed=seed)
    state, start = None, np.ones(episodes, bool)
    rng = np.random.default_rng(seed)
    env.action_space.seed(seed)
    box = isinstance(env.single_action_space, gym.spaces.Box)
    for _ in range(steps):
        if agent is None and box:
            action = rng.uniform(-1, 1, (episodes, 2)).astype(np.float32)
        elif agent is None:
            action = env.action_space.sample()
        else:
            action, state = agent.predict(obs, state, start, deterministic=True)
        obs, _, term, trunc, _ = env.step(action)
        start = term | trunc
    return float(np.linalg.norm(obs["state"][:, :2] - np.asarray(TARGETS[target]), axis=1).mean())
