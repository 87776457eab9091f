"""The reach toy task's scripted expert: straight to the target at full speed."""

from __future__ import annotations

from typing import Any

import numpy as np


class ReachScriptedExpert:
    """Moves the point straight at its target (``ReachEnv.expert_action``), with optional
    noise: Gaussian of standard deviation ``noise`` (clipped to [-1, 1]) for box actions,
    a uniformly random action with probability ``noise`` for integer ones."""

    def __init__(self, task: str, noise: float = 0.0) -> None:
        if not task.startswith("reach-"):
            raise ValueError(f"the reach expert drives reach tasks, not {task!r}")
        if noise < 0:
            raise ValueError(f"noise must be >= 0, got {noise}")
        self.task = task
        self.noise = noise
        self._rng = np.random.default_rng(0)

    def reset(self, env: Any, seed: int) -> None:
        """Start an episode (seeds the noise)."""
        self._rng = np.random.default_rng(seed)

    def act(self, env: Any, observation: dict[str, Any]) -> Any:
        """The action toward the target (``(2,)`` float32, or the env's integer action)."""
        action = env.unwrapped.expert_action()
        if env.unwrapped.action_kind != "box":
            if self.noise and self._rng.random() < self.noise:
                space = env.unwrapped.action_space
                if hasattr(space, "nvec"):
                    return self._rng.integers(0, space.nvec).astype(np.int64)
                return int(self._rng.integers(space.n))
            return action
        if self.noise:
            action = action + self._rng.normal(0.0, self.noise, action.shape)
        return np.clip(action, -1.0, 1.0).astype(np.float32)
