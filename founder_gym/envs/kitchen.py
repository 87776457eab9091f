"""Franka Kitchen tasks (gymnasium-robotics ``FrankaKitchen-v1``) as prompt-goal envs.

The simulation is gymnasium-robotics' kitchen (``KitchenEnv``), unchanged; this module adds
the 64x64 pixel view GenRL and FOUNDER use, per-task success and the prompt interface.

- Action: 9-d joint velocities in [-1, 1], repeated twice (one kitchen step is 40 physics
  steps of 2 ms). Episodes last 280 kitchen steps, i.e. 140 agent steps.
- ``reward``: sparse success, 1.0 while the task's object is within its threshold of its goal
  (Euclidean distance of its joint positions: microwave 0.25, slide cabinet 0.2, light
  switch 0.5, bottom burner 0.5, kettle 0.3), also in ``info["success"]``.
- Views: ``"main"`` (distance 2.2, look-at (-0.2, 0.5, 2.0), azimuth 70, elevation -35),
  ``"right"`` and ``"top"`` for cross-view prompts.
- Rendering: the Franka arm's visual meshes hold 69k of the scene's 72k vertices, which
  software OpenGL spends most of a frame on; by default (``robot_mesh="proxy"``) the arm is
  drawn with its own collision meshes (100-150 vertices per link) in the visual colour,
  which looks the same at 64x64 and renders about twice as fast. ``robot_mesh="full"``
  draws the original meshes. Physics is unaffected either way.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium_robotics.envs.franka_kitchen.kitchen_env import (
    OBS_ELEMENT_GOALS,
    OBS_ELEMENT_INDICES,
)
from gymnasium_robotics.envs.franka_kitchen.kitchen_env import KitchenEnv as _RoboticsKitchen

from founder_gym.envs.prompt_env import PromptEnv, check_positive_int
from founder_gym.envs.rendering import CameraView, FreeCameraRenderer, RenderSettings

# task id suffix -> the kitchen's element name
TASK_ELEMENTS: dict[str, str] = {
    "light": "light switch",
    "slide": "slide cabinet",
    "microwave": "microwave",
    "burner": "bottom burner",
    "kettle": "kettle",
}
SUCCESS_THRESHOLDS: dict[str, float] = {
    "microwave": 0.25,
    "slide cabinet": 0.2,
    "light switch": 0.5,
    "bottom burner": 0.5,
    "kettle": 0.3,
}
VIEWS: dict[str, CameraView] = {
    "main": CameraView(2.2, (-0.2, 0.5, 2.0), 70.0, -35.0),
    "right": CameraView(2.2, (-0.2, 0.5, 2.0), 140.0, -30.0),
    "top": CameraView(2.4, (-0.2, 0.6, 1.8), 90.0, -75.0),
}
EPISODE_KITCHEN_STEPS = 280
DEFAULT_ACTION_REPEAT = 2
ROBOT_BODY_PREFIX = "panda0_"
VISUAL_GROUP = 0
COLLISION_GROUP = 3
HIDDEN_GROUP = 5  # not drawn by MuJoCo's default geom-group mask
PROXY_GROUP = 2
PROXY_MIN_VERTICES = 1000


def use_proxy_robot_meshes(model: mujoco.MjModel) -> int:
    """Draw the arm's collision meshes instead of its high-poly visual meshes.

    Only ``geom_group`` and ``geom_rgba`` change (visualisation); collisions are untouched.

    Returns:
        The number of visual meshes replaced.
    """
    mesh = mujoco.mjtGeom.mjGEOM_MESH
    replaced = 0
    for g in range(model.ngeom):
        body = model.geom_bodyid[g]
        heavy = (
            model.geom_type[g] == mesh
            and model.geom_group[g] == VISUAL_GROUP
            and model.mesh_vertnum[model.geom_dataid[g]] > PROXY_MIN_VERTICES
            and model.body(body).name.startswith(ROBOT_BODY_PREFIX)
        )
        if not heavy:
            continue
        rgba = model.geom_rgba[g].copy()
        model.geom_group[g] = HIDDEN_GROUP
        for h in range(model.ngeom):
            if (
                model.geom_bodyid[h] == body
                and model.geom_group[h] == COLLISION_GROUP
                and model.geom_type[h] == mesh
            ):
                model.geom_group[h] = PROXY_GROUP
                model.geom_rgba[h] = rgba
        replaced += 1
    return replaced


class KitchenEnv(PromptEnv):
    """One Franka Kitchen task (``founder/kitchen-{task}-v0``).

    Args:
        task: ``"light"``, ``"slide"``, ``"microwave"``, ``"burner"`` or ``"kettle"``.
        image_size: side of the square ``image`` observation.
        view: ``"main"``, ``"right"`` or ``"top"``.
        action_repeat: kitchen steps per agent step.
        robot_mesh: ``"proxy"`` (fast, default) or ``"full"`` (see the module docstring).
        render_settings: render quality (default: no shadows, reflections or multisampling).
        prompt: default text prompt (default: the paper's).
        render_mode: ``"rgb_array"`` or None.
        pixels: with False, ``image`` stays all zeros and nothing is rendered.
        all_tasks: also report every kitchen task's success in ``info["task_success"]``
            and ``info["task_rewards"]`` (data collection; privileged).
    """

    def __init__(
        self,
        task: str,
        image_size: int = 64,
        view: str = "main",
        action_repeat: int = DEFAULT_ACTION_REPEAT,
        robot_mesh: str = "proxy",
        render_settings: RenderSettings | None = None,
        prompt: str | None = None,
        render_mode: str | None = None,
        pixels: bool = True,
        all_tasks: bool = False,
    ) -> None:
        if task not in TASK_ELEMENTS:
            raise ValueError(f"unknown kitchen task {task!r}; known: {sorted(TASK_ELEMENTS)}")
        if view not in VIEWS:
            raise ValueError(f"unknown kitchen view {view!r}; known: {sorted(VIEWS)}")
        if robot_mesh not in ("proxy", "full"):
            raise ValueError(f"robot_mesh must be 'proxy' or 'full', got {robot_mesh!r}")
        check_positive_int("action_repeat", action_repeat)
        self.element = TASK_ELEMENTS[task]
        self.threshold = SUCCESS_THRESHOLDS[self.element]
        self._kitchen = _RoboticsKitchen(
            tasks_to_complete=[self.element], terminate_on_tasks_completed=False
        )
        self.model = self._kitchen.model
        self.data = self._kitchen.data
        state_dim = self._kitchen.observation_space["observation"].shape[0]
        super().__init__(
            f"kitchen-{task}",
            spaces.Box(-1.0, 1.0, self._kitchen.action_space.shape, np.float32),
            state_dim,
            image_size=image_size,
            prompt=prompt,
            render_mode=render_mode,
        )
        self.view = view
        self.action_repeat = action_repeat
        if robot_mesh == "proxy":
            use_proxy_robot_meshes(self.model)
        self._renderer = (
            FreeCameraRenderer(self.model, image_size, image_size, VIEWS[view], render_settings)
            if pixels
            else None
        )
        self._kitchen_obs: np.ndarray | None = None
        self._kitchen_steps = 0
        self.all_tasks = all_tasks

    def goal_distance(self, element: str | None = None) -> float:
        """Distance of an object's joint positions to their goal (default: this task's)."""
        element = element or self.element
        current = self.data.qpos[OBS_ELEMENT_INDICES[element]]
        return float(np.linalg.norm(current - OBS_ELEMENT_GOALS[element]))

    def task_success(self, element: str | None = None) -> bool:
        """Whether an object (default: this task's) is within its threshold of its goal."""
        element = element or self.element
        return self.goal_distance(element) < SUCCESS_THRESHOLDS[element]

    def _reset_world(self) -> None:
        obs, _ = self._kitchen.reset(seed=int(self.np_random.integers(2**31)))
        self._kitchen_obs = obs["observation"]
        self._kitchen_steps = 0

    def _step_world(self, action: np.ndarray) -> tuple[float, bool, bool, dict[str, Any]]:
        if self._kitchen_obs is None:
            raise RuntimeError("call reset() before step()")
        action = np.clip(action, -1.0, 1.0).astype(np.float64)
        for _ in range(self.action_repeat):
            obs, *_ = self._kitchen.step(action)
            self._kitchen_steps += 1
            if self._kitchen_steps >= EPISODE_KITCHEN_STEPS:
                break
        self._kitchen_obs = obs["observation"]
        success = self.task_success()
        truncated = self._kitchen_steps >= EPISODE_KITCHEN_STEPS
        info: dict[str, Any] = {"success": success}
        if self.all_tasks:
            outcomes = {f"kitchen-{t}": self.task_success(e) for t, e in TASK_ELEMENTS.items()}
            info["task_success"] = outcomes
            info["task_rewards"] = {t: float(v) for t, v in outcomes.items()}
        return float(success), False, truncated, info

    def _image(self) -> np.ndarray:
        if self._renderer is None:
            return self._blank_image()
        return self._renderer.render(self.data)

    def _state(self) -> np.ndarray:
        return np.asarray(self._kitchen_obs, np.float32)

    def close(self) -> None:
        """Free the renderer and the simulation."""
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
