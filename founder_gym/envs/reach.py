"""``reach``: a fast toy task family (a point in a 2D arena, drawn with numpy).

The point starts uniformly in the arena ``[-1, 1]^2`` and moves by ``SPEED * clip(action)``
per step (actions in [-1, 1]^2), staying inside the arena. ``actions=`` picks the action
space (:data:`ACTION_KINDS`): ``"box"`` (default, ``Box(-1, 1, (2,))``), ``"discrete"``
(``Discrete(5)``: stay, up, down, left, right, each a full-speed step along one axis) or
``"multi_discrete"`` (``MultiDiscrete([3, 3])``: per axis x, y, 0 = minus, 1 = still,
2 = plus). The image shows the point, never
the target, so the goal must come from the prompt. Each id has a fixed target; the
ground-truth reward is minus the Euclidean distance to it, whatever prompt the agent is
told. ``y`` points up: "top left" is ``(-0.7, 0.7)``.

It has the same spaces, prompt options and metadata as the simulator tasks, and runs at
thousands of steps per second, so every stage of the pipeline can be tested in seconds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from founder_gym.envs.prompt_env import PromptEnv

TARGETS: dict[str, tuple[float, float]] = {
    "top-left": (-0.7, 0.7),
    "top-right": (0.7, 0.7),
    "bottom-left": (-0.7, -0.7),
    "bottom-right": (0.7, -0.7),
    "center": (0.0, 0.0),
}
# Fast enough that a uniform random policy's 100-step episode wanders about a third of the
# arena (0.05 covered a tenth): the temporal distances of a random dataset then span the
# distances between the corners and the rest, which the distance predictor learns from.
SPEED = 0.15
EPISODE_STEPS = 100
# In arena units (side 2): 0.3 is 10 pixels at 64x64, about 7% of the image, so the tiny
# world model learns to draw it in a few hundred steps (0.08, about 0.5% of the image, was
# left out of its reconstructions: they matched the dataset's mean image).
POINT_RADIUS = 0.3
BACKGROUND = (40, 44, 52)
FLOOR = (70, 90, 110)
POINT_COLOR = (250, 180, 60)
BORDER_PX = 2
ACTION_KINDS = ("box", "discrete", "multi_discrete")
# Discrete(5): the move of each index (stay, up, down, left, right), in units of SPEED.
DISCRETE_MOVES = np.array([[0, 0], [0, 1], [0, -1], [-1, 0], [1, 0]], np.float64)
AXIS_CHOICES = 3  # MultiDiscrete per axis: index - 1 in {-1, 0, +1}


class ReachEnv(PromptEnv):
    """Move a point to a fixed target of the arena (``founder/reach-{target}-v0``).

    Args:
        target: one of :data:`TARGETS`.
        image_size: side of the square ``image`` observation.
        prompt: default text prompt (default: the task table's).
        render_mode: ``"rgb_array"`` or None.
        all_tasks: also report every reach task's reward in ``info["task_rewards"]``
            (data collection; privileged).
        point_radius: radius of the drawn point, in arena units (a larger point is easier
            to see at small image sizes).
        actions: ``"box"``, ``"discrete"`` or ``"multi_discrete"`` (see the module).
    """

    def __init__(
        self,
        target: str,
        image_size: int = 64,
        prompt: str | None = None,
        render_mode: str | None = None,
        all_tasks: bool = False,
        point_radius: float = POINT_RADIUS,
        actions: str = "box",
    ) -> None:
        if target not in TARGETS:
            raise ValueError(f"unknown reach target {target!r}; known: {sorted(TARGETS)}")
        if actions not in ACTION_KINDS:
            raise ValueError(f"actions must be one of {ACTION_KINDS}, got {actions!r}")
        self.action_kind = actions
        space: spaces.Space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        if actions == "discrete":
            space = spaces.Discrete(len(DISCRETE_MOVES))
        elif actions == "multi_discrete":
            space = spaces.MultiDiscrete([AXIS_CHOICES, AXIS_CHOICES])
        super().__init__(
            f"reach-{target}",
            space,
            state_dim=2,
            image_size=image_size,
            prompt=prompt,
            render_mode=render_mode,
        )
        self.target = np.asarray(TARGETS[target], np.float64)
        self.position = np.zeros(2)
        self._t = 0
        self.all_tasks = all_tasks
        if not 0 < point_radius < 1:
            raise ValueError(f"point_radius must be in (0, 1), got {point_radius!r}")
        self.point_radius = point_radius
        self._canvas = self._draw_arena(image_size)
        # Pixel-centre coordinates in arena units, for drawing the point.
        centres = (np.arange(image_size) + 0.5) / image_size * 2 - 1
        self._px_x = centres[None, :]
        self._px_y = -centres[:, None]

    @staticmethod
    def _draw_arena(size: int) -> np.ndarray:
        canvas = np.empty((size, size, 3), np.uint8)
        canvas[:] = BACKGROUND
        canvas[BORDER_PX:-BORDER_PX, BORDER_PX:-BORDER_PX] = FLOOR
        return canvas

    def _reset_world(self) -> None:
        self.position = self.np_random.uniform(-1.0, 1.0, size=2)
        self._t = 0

    def move(self, action: Any) -> np.ndarray:
        """The ``(2,)`` move of an action of the env's space, in [-1, 1] per axis."""
        if self.action_kind == "discrete":
            return DISCRETE_MOVES[int(action)]
        if self.action_kind == "multi_discrete":
            return np.asarray(action, np.float64) - (AXIS_CHOICES // 2)
        return np.clip(action, -1.0, 1.0)

    def _step_world(self, action: Any) -> tuple[float, bool, bool, dict[str, Any]]:
        self.position = np.clip(self.position + SPEED * self.move(action), -1.0, 1.0)
        self._t += 1
        distance = float(np.linalg.norm(self.position - self.target))
        info: dict[str, Any] = {"distance": distance}
        if self.all_tasks:
            info["task_rewards"] = {
                f"reach-{name}": -float(np.linalg.norm(self.position - np.asarray(xy)))
                for name, xy in TARGETS.items()
            }
        return -distance, False, self._t >= EPISODE_STEPS, info

    def _image(self) -> np.ndarray:
        image = self._canvas.copy()
        x, y = self.position
        mask = (self._px_x - x) ** 2 + (self._px_y - y) ** 2 <= self.point_radius**2
        image[mask] = POINT_COLOR
        return image

    def _state(self) -> np.ndarray:
        return self.position.astype(np.float32)

    def expert_action(self) -> Any:
        """The scripted expert, in the env's action space: straight at the target at full
        speed (``(2,)`` float32); with integer actions, a step along the axis farther from
        the target (``Discrete``) or along both axes that are off by over half a step."""
        wanted = np.clip((self.target - self.position) / SPEED, -1.0, 1.0)
        if self.action_kind == "box":
            return wanted.astype(np.float32)
        steps = np.where(np.abs(wanted) > 0.5, np.sign(wanted), 0.0)
        if self.action_kind == "multi_discrete":
            return (steps + AXIS_CHOICES // 2).astype(np.int64)
        if not steps.any():
            return 0
        axis = int(np.argmax(np.abs(wanted)))
        move = np.zeros(2)
        move[axis] = steps[axis]
        return int(np.flatnonzero((move == DISCRETE_MOVES).all(1))[0])
