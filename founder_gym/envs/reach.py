"""``reach``: a fast toy task family (a point in a 2D arena, drawn with numpy).

The point starts uniformly in the arena ``[-1, 1]^2`` and moves by ``SPEED * clip(action)``
per step (actions in [-1, 1]^2), staying inside the arena. The image shows the point, never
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
    """

    def __init__(
        self,
        target: str,
        image_size: int = 64,
        prompt: str | None = None,
        render_mode: str | None = None,
        all_tasks: bool = False,
        point_radius: float = POINT_RADIUS,
    ) -> None:
        if target not in TARGETS:
            raise ValueError(f"unknown reach target {target!r}; known: {sorted(TARGETS)}")
        super().__init__(
            f"reach-{target}",
            spaces.Box(-1.0, 1.0, (2,), np.float32),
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

    def _step_world(self, action: np.ndarray) -> tuple[float, bool, bool, dict[str, Any]]:
        self.position = np.clip(self.position + SPEED * np.clip(action, -1.0, 1.0), -1.0, 1.0)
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

    def expert_action(self) -> np.ndarray:
        """The scripted expert: straight at the target at full speed, ``(2,)`` float32."""
        return np.clip((self.target - self.position) / SPEED, -1.0, 1.0).astype(np.float32)
