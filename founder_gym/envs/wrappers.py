"""Wrappers that adapt the prompt-goal envs to other libraries."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
from gymnasium import spaces

SB3_KEYS: frozenset[str] = frozenset({"image", "state"})


class SB3ObservationWrapper(gym.ObservationWrapper):
    """Keep only keys stable-baselines3 can handle (no ``Text`` space).

    Args:
        env: a founder-gym env (Dict observation).
        keys: ``("image",)`` gives a plain ``Box`` observation (uint8 ``(S, S, 3)``);
            ``("image", "state")`` or ``("state",)`` give a ``Dict`` of those keys, except
            a single ``"state"`` key, which gives the float32 ``Box`` itself.

    Raises:
        ValueError: a key SB3 cannot use (``prompt``, ``prompt_video``) or one the env lacks.
    """

    def __init__(self, env: gym.Env, keys: Sequence[str] = ("image",)) -> None:
        super().__init__(env)
        keys = tuple(keys)
        bad = [k for k in keys if k not in SB3_KEYS]
        if not keys or bad:
            raise ValueError(f"keys must be a non-empty subset of {sorted(SB3_KEYS)}, got {keys}")
        missing = [k for k in keys if k not in env.observation_space.spaces]
        if missing:
            raise ValueError(f"the env's observation has no {missing}")
        self.keys = keys
        if len(keys) == 1:
            self.observation_space = env.observation_space[keys[0]]
        else:
            self.observation_space = spaces.Dict({k: env.observation_space[k] for k in keys})

    def observation(self, observation: dict[str, Any]) -> Any:
        """Select the kept keys."""
        if len(self.keys) == 1:
            return observation[self.keys[0]]
        return {k: observation[k] for k in self.keys}
