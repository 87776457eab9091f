"""DeepMind Control locomotion tasks as prompt-goal gymnasium envs.

Observation: see :class:`founder_gym.envs.prompt_env.PromptEnv`; ``image`` comes from
camera 0 (quadruped: camera 2) and ``state`` is dm_control's observation dict, flattened.
Actions are in [-1, 1] and repeated ``action_repeat`` (2) times: 500 agent steps per
episode. Episodes end by truncation only.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from founder_gym.envs.dmc_tasks import CAMERAS, make_dmc
from founder_gym.envs.prompt_env import PromptEnv, check_positive_int
from founder_gym.envs.rendering import FastCamera, RenderSettings
from founder_gym.tasks import tasks_of_domain

DEFAULT_ACTION_REPEAT = 2


def flatten_observation(observation: dict[str, Any]) -> np.ndarray:
    """dm_control's observation dict as one float32 vector, keys in order."""
    return np.concatenate([np.asarray(v, np.float32).ravel() for v in observation.values()])


class DMCEnv(PromptEnv):
    """One DMC locomotion task (``founder/{domain}-{task}-v0``).

    Args:
        domain: ``"cheetah"``, ``"walker"``, ``"stickman"`` or ``"quadruped"``.
        task: ``"stand"``, ``"walk"``, ``"run"`` or ``"flip"`` (as the domain has them).
        image_size: side of the square ``image`` observation.
        camera: camera id or name; default camera 0, quadruped camera 2.
        action_repeat: simulator control steps per agent step.
        render_settings: render quality (default: fast, no shadows or reflections).
        prompt: default text prompt (default: the paper's prompt for this task).
        render_mode: ``"rgb_array"`` or None.
        pixels: render ``image``; with False it stays all zeros and no renderer is created
            (for state-only work such as training privileged experts).
        all_tasks: also report every task of the domain's ground-truth reward for the step
            in ``info["task_rewards"]`` (data collection; privileged).
    """

    def __init__(
        self,
        domain: str,
        task: str,
        image_size: int = 64,
        camera: int | str | None = None,
        action_repeat: int = DEFAULT_ACTION_REPEAT,
        render_settings: RenderSettings | None = None,
        prompt: str | None = None,
        render_mode: str | None = None,
        pixels: bool = True,
        all_tasks: bool = False,
    ) -> None:
        check_positive_int("action_repeat", action_repeat)
        self._dmc = make_dmc(domain, task)
        self.physics = self._dmc.physics
        action_spec = self._dmc.action_spec()
        state_dim = flatten_observation(self._dmc.task.get_observation(self.physics)).shape[0]
        super().__init__(
            f"{domain}-{task}",
            spaces.Box(-1.0, 1.0, action_spec.shape, np.float32),
            state_dim,
            image_size=image_size,
            prompt=prompt,
            render_mode=render_mode,
        )
        self.action_repeat = action_repeat
        self.camera_id = CAMERAS[domain] if camera is None else camera
        self._camera = (
            FastCamera(self.physics, image_size, image_size, self.camera_id, render_settings)
            if pixels
            else None
        )
        self._dmc_obs: dict[str, Any] | None = None
        # Task objects of the domain's other tasks: their get_reward reads any physics of
        # the domain's model, so they score this env's state.
        self._other_tasks = (
            {
                spec.name: make_dmc(domain, spec.task).task
                for spec in tasks_of_domain(domain)
                if spec.task != task
            }
            if all_tasks
            else {}
        )

    def _reset_world(self) -> None:
        # dm_control draws the initial state from the task's RandomState: derive it from
        # np_random so that a seeded reset is reproducible and unseeded ones continue.
        self._dmc.task._random = np.random.RandomState(self.np_random.integers(2**31))
        self._dmc_obs = self._dmc.reset().observation

    def _step_world(self, action: np.ndarray) -> tuple[float, bool, bool, dict[str, Any]]:
        if self._dmc_obs is None:
            raise RuntimeError("call reset() before step()")
        action = np.clip(action, -1.0, 1.0)
        reward = 0.0
        truncated = False
        others = dict.fromkeys(self._other_tasks, 0.0)
        for _ in range(self.action_repeat):
            time_step = self._dmc.step(action)
            reward += time_step.reward or 0.0
            for name, task in self._other_tasks.items():
                others[name] += float(task.get_reward(self.physics))
            if time_step.last():
                truncated = True
                break
        self._dmc_obs = time_step.observation
        info: dict[str, Any] = {}
        if self._other_tasks:
            info["task_rewards"] = {self.task_spec.name: reward, **others}
        return reward, False, truncated, info

    def set_low_foot(self, foot: str) -> None:
        """Score cheetah stand as a stand on ``foot`` only (``bfoot``: on the back foot, nose
        up; ``ffoot``: a handstand), the other foot high: a shaped training reward for the
        privileged experts (``ExpertConfig.train_low_foot``); the task's own reward (either
        foot) is unchanged elsewhere.

        Raises:
            ValueError: a task other than cheetah stand, or a foot not in ``bfoot``, ``ffoot``.
        """
        from founder_gym.envs.dmc_tasks import CHEETAH_FEET, CheetahStand

        task = self._dmc.task
        if not isinstance(task, CheetahStand):
            raise ValueError(f"{self.task_spec.name} has no low foot to choose (cheetah stand has)")
        if foot not in CHEETAH_FEET:
            raise ValueError(f"low foot must be one of {CHEETAH_FEET}, got {foot!r}")
        task.low_foot = foot

    def set_still_speed(self, speed: float) -> None:
        """Pay cheetah stand more the closer its forward speed stays within ``speed`` m/s of
        standing still (:class:`~founder_gym.envs.dmc_tasks.CheetahStand`): a shaped
        training reward for the privileged experts (``ExpertConfig.train_still_speed``),
        whose stand should stay in place as a standing human does; the task's own reward
        (any speed) is unchanged elsewhere.

        Raises:
            ValueError: a task other than cheetah stand, or a speed that is not a positive
                number.
        """
        from founder_gym.envs.dmc_tasks import CheetahStand

        task = self._dmc.task
        if not isinstance(task, CheetahStand):
            raise ValueError(f"{self.task_spec.name} has no still speed to set (cheetah stand has)")
        if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not speed > 0:
            raise ValueError(f"still speed must be a positive number of m/s, got {speed!r}")
        task.still_speed = float(speed)

    def set_target_speed(self, speed: float) -> None:
        """Change the target speed of this env's locomotion reward to ``speed`` m/s: ``v`` of
        ``tol(forward_velocity, [v, inf), margin v/2)`` for the walker's and the stickman's
        walk and run, of ``tol(torso_velocity, [v, inf), margin v)`` for the quadruped's
        (dm_control's ``desired_speed``). A shaped training reward for the privileged experts
        (``ExpertConfig.train_move_speed``); the task's own reward is unchanged elsewhere.

        Raises:
            ValueError: a task without a target speed (standing, flipping, cheetah), or a
                speed that is not a positive number.
        """
        task = self._dmc.task
        attribute = "_desired_speed" if hasattr(task, "_desired_speed") else "_move_speed"
        current = getattr(task, attribute, None)
        if not isinstance(current, (int, float)) or current <= 0:
            raise ValueError(
                f"{self.task_spec.name} has no target speed to change (only the walk and run "
                "tasks of walker, stickman and quadruped have one)"
            )
        if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not speed > 0:
            raise ValueError(f"target speed must be a positive number of m/s, got {speed!r}")
        setattr(task, attribute, float(speed))

    def set_stand_power(self, power: float) -> None:
        """Raise the stickman's stand term (torso height and uprightness) to ``power`` in this
        env's reward: a shaped training reward for the privileged experts
        (``ExpertConfig.train_stand_power``) under which a hunched gait earns less than an
        upright one at the same speed; the task's own reward (power 1) is unchanged elsewhere.

        Raises:
            ValueError: a domain other than the stickman, or a power that is not a number
                >= 1.
        """
        from founder_gym.envs.stickman import Stickman

        task = self._dmc.task
        if not isinstance(task, Stickman):
            raise ValueError(f"{self.task_spec.name} has no stand power to set (stickman has)")
        if isinstance(power, bool) or not isinstance(power, (int, float)) or not power >= 1:
            raise ValueError(f"stand power must be a number >= 1, got {power!r}")
        task.stand_power = float(power)

    def drop_at(self, orientation: np.ndarray) -> dict[str, Any]:
        """Re-place the quadruped's torso at ``orientation`` (a unit quaternion ``(w, x, y,
        z)``) just above the floor, as the task's own reset places it at a random one, and
        return the new observation. Call it right after ``reset``: an initial-state
        curriculum for the privileged experts (:mod:`founder_gym.experts.curriculum`).

        Raises:
            ValueError: not the quadruped, or not a unit quaternion of 4 numbers.
        """
        from dm_control.suite import quadruped

        if self.task_spec.domain != "quadruped":
            raise ValueError(f"drop_at places the quadruped, not {self.task_spec.domain!r}")
        quat = np.asarray(orientation, dtype=np.float64)
        if quat.shape != (4,) or not np.isclose(np.linalg.norm(quat), 1.0, atol=1e-6):
            raise ValueError(f"orientation must be a unit quaternion (w, x, y, z), got {quat}")
        if self._dmc_obs is None:
            raise RuntimeError("call reset() before drop_at()")
        quadruped._find_non_contacting_height(self.physics, quat)
        self._dmc_obs = self._dmc.task.get_observation(self.physics)
        return self._observation()

    def _image(self) -> np.ndarray:
        if self._camera is None:
            return self._blank_image()
        return self._camera.render()

    def _state(self) -> np.ndarray:
        return flatten_observation(self._dmc_obs)

    def close(self) -> None:
        """Free the renderer."""
        if getattr(self, "_camera", None) is not None:
            self._camera.close()
            self._camera = None
        super().close()
