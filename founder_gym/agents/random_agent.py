"""The uniform random policy as an agent: ``predict`` like SB3, saved as ``random.json``
(its seed) so it is evaluated and compared like every other agent folder."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

RANDOM_FILE = "random.json"


class RandomPolicy:
    """Uniform random actions behind SB3's ``predict`` signature (seeded)."""

    def __init__(self, action_space: gym.Space, seed: int = 0) -> None:
        self.action_space = action_space
        self.seed = seed
        self.action_space.seed(seed)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, None]:
        """Actions for one ``(S, S, 3)`` or a batch ``(N, S, S, 3)`` of observations."""
        image = observation["image"] if isinstance(observation, dict) else observation
        n = len(image) if np.ndim(image) == 4 else 1
        actions = np.stack([self.action_space.sample() for _ in range(n)])
        return (actions if np.ndim(image) == 4 else actions[0]), None

    @staticmethod
    def save_seed(path: str | Path, seed: int) -> Path:
        """Write the agent folder ``path`` of a random policy with ``seed``."""
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        (path / RANDOM_FILE).write_text(json.dumps({"seed": int(seed)}))
        return path

    @classmethod
    def load(
        cls, path: str | Path, env: str, env_kwargs: dict[str, Any] | None = None
    ) -> RandomPolicy:
        """The random policy of folder ``path`` over the action space of task ``env``.

        Raises:
            FileNotFoundError: no ``random.json``.
            ValueError: it holds no integer seed.
        """
        from founder_gym.tasks import get_task

        file = Path(path) / RANDOM_FILE
        if not file.is_file():
            raise FileNotFoundError(f"{path} is not a random-policy folder ({file} is missing)")
        seed = json.loads(file.read_text()).get("seed")
        if not isinstance(seed, int):
            raise ValueError(f"{file}: 'seed' must be an integer, got {seed!r}")
        space = gym.make(get_task(env).env_id, **(env_kwargs or {})).action_space
        return cls(space, seed)
