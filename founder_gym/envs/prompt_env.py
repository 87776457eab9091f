"""The base class of every task env: pixels, a prompt goal and ground-truth reward.

Observation (``gymnasium.spaces.Dict``):
    - ``image``: uint8 ``(S, S, 3)``, the agent's only view of the world.
    - ``prompt``: the episode's text goal (``""`` when the goal is a video).
    - ``prompt_video``: uint8 ``(8, S, S, 3)``, the episode's video goal (zeros for a text goal).
    - ``state``: float32 ``(D,)`` privileged simulator features, for data collection and
      privileged baselines only. FOUNDER never reads it.

``reward`` is the task's ground-truth reward, for evaluation and oracle baselines only: a
custom prompt changes what the agent is told, never what it is scored on.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from founder_gym.envs.prompts import (
    PromptGoal,
    goal_from_options,
    text_prompt_space,
    validate_text_prompt,
    video_prompt_space,
)
from founder_gym.tasks import TaskSpec, get_task


def check_positive_int(name: str, value: Any) -> int:
    """Return ``value`` if it is a positive int, else raise ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive int, got {value!r}")
    return value


class PromptEnv(gym.Env):
    """Shared prompt-goal machinery; subclasses provide the simulator.

    Subclasses implement :meth:`_reset_world`, :meth:`_step_world`, :meth:`_image` and
    :meth:`_state`, and call ``super().__init__`` with the state dimension and action space.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        task: str,
        action_space: spaces.Space,
        state_dim: int,
        image_size: int = 64,
        prompt: str | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        if not isinstance(image_size, int) or image_size < 8:
            raise ValueError(f"image_size must be an int >= 8, got {image_size!r}")
        self.task_spec: TaskSpec = get_task(task)
        self.default_prompt = validate_text_prompt(prompt or self.task_spec.prompt)
        self.image_size = image_size
        self.render_mode = render_mode
        self.action_space = action_space
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (image_size, image_size, 3), np.uint8),
                "prompt": text_prompt_space(),
                "prompt_video": video_prompt_space(image_size),
                "state": spaces.Box(-np.inf, np.inf, (state_dim,), np.float32),
            }
        )
        self._no_video = np.zeros(self.observation_space["prompt_video"].shape, np.uint8)
        self.goal = PromptGoal(self.default_prompt)
        self._last_image: np.ndarray | None = None

    # -- subclass hooks -------------------------------------------------------------------
    def _reset_world(self) -> None:
        """Start a new episode; randomness comes from ``self.np_random``."""
        raise NotImplementedError

    def _step_world(self, action: np.ndarray) -> tuple[float, bool, bool, dict[str, Any]]:
        """Advance one agent step; return ``(reward, terminated, truncated, info)``."""
        raise NotImplementedError

    def _image(self) -> np.ndarray:
        """Render the agent's view, uint8 ``(S, S, 3)``."""
        raise NotImplementedError

    def _state(self) -> np.ndarray:
        """Privileged features, float32 ``(D,)``."""
        raise NotImplementedError

    def _blank_image(self) -> np.ndarray:
        """The all-zero ``image`` of envs made with ``pixels=False``."""
        return np.zeros(self.observation_space["image"].shape, np.uint8)

    # -- gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode, optionally with a custom goal.

        Args:
            seed: seeds ``np_random`` (and through it the simulator's initial state).
            options: ``{"prompt": str}`` or ``{"prompt_video": uint8 (8, H, W, 3)}``.

        Raises:
            ValueError: bad options (wrong type, shape, unknown key).
        """
        goal = goal_from_options(options, self.default_prompt, self.image_size)
        super().reset(seed=seed)
        self.goal = goal
        self._reset_world()
        return self._observation(), {"prompt": goal.text, "video_prompt": goal.is_video}

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """One agent step with the task's ground-truth reward.

        Raises:
            ValueError: the action does not fit the action space (shape, or integer range).
        """
        reward, terminated, truncated, info = self._step_world(self._check_action(action))
        return self._observation(), float(reward), terminated, truncated, info

    def _check_action(self, action: Any) -> Any:
        """Convert an action to the space's type; raise where it does not fit."""
        space = self.action_space
        if isinstance(space, spaces.Box):
            action = np.asarray(action, dtype=np.float32)
            if action.shape != space.shape:
                raise ValueError(f"action must have shape {space.shape}, got {action.shape}")
            return action
        if isinstance(space, spaces.Discrete):
            value = np.asarray(action)
            if value.shape != () or not np.issubdtype(value.dtype, np.integer):
                raise ValueError(f"action must be one integer in [0, {space.n}), got {action!r}")
            if not space.contains(value.astype(space.dtype)):
                raise ValueError(f"action must be in [0, {space.n}), got {int(value)}")
            return int(value)
        if isinstance(space, spaces.MultiDiscrete):
            value = np.asarray(action)
            if value.shape != space.shape or not np.issubdtype(value.dtype, np.integer):
                raise ValueError(f"action must be integers of shape {space.shape}, got {action!r}")
            if not space.contains(value.astype(space.dtype)):
                raise ValueError(f"action {value.tolist()} is outside {space.nvec.tolist()}")
            return value.astype(np.int64)
        raise TypeError(f"unsupported action space {space}")

    def render(self) -> np.ndarray | None:
        """The latest agent view (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        if self._last_image is None:
            raise RuntimeError("call reset() before render()")
        return self._last_image.copy()

    def _observation(self) -> dict[str, Any]:
        image = self._image()
        self._last_image = image
        video = self.goal.video
        return {
            "image": image,
            "prompt": self.goal.text,
            # A fresh copy every call: users keep what they are given.
            "prompt_video": (self._no_video if video is None else video).copy(),
            "state": self._state(),
        }
