"""The reach toy task's scripted expert: straight to the target at full speed."""

from __future__ import annotations

from typing import Any

import numpy as np


class ReachScriptedExpert:
    """Moves the point straight at its target (``ReachEnv.expert_action``), with optional
    Gaussian action noise of standard deviation ``noise`` (clipped to [-1, 1])."""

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

    def act(self, env: Any, observation: dict[str, Any]) -> np.ndarray:
        """The action ``(2,)`` toward the target."""
        action = env.unwrapped.expert_action()
        if self.noise:
            action = action + self._rng.normal(0.0, self.noise, action.shape)
        return np.clip(action, -1.0, 1.0).astype(np.float32)
