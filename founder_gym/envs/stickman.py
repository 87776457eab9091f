"""Stickman: a planar humanoid (torso, head, two legs, two arms; 10 motors).

dm_control has no stickman, so this module defines its MJCF (``assets/stickman.xml``), a
physics class and a task class in the style of dm_control's walker. Control step 0.025 s,
1000 control steps per episode (500 agent steps with action repeat 2).

Rewards (``rewards.tolerance`` of dm_control):
    standing = (3 * tol(torso_height, [1.15, inf), margin 0.575) + (1 + upright) / 2) / 4
    stand:     standing
    walk/run:  standing * (5 * tol(forward_velocity, [v, inf), margin v/2, 0.5, linear) + 1) / 6,
               v = 1 (walk) or 8 (run)
    flip:      standing * (5 * tol(angular_momentum_y, [5, inf), margin 5, 0, linear) + 1) / 6

``Stickman.stand_power`` (1 for the tasks; :meth:`DMCEnv.set_stand_power`) raises ``standing``
to that power: a shaped training reward for the privileged experts that pays a hunched gait
less than an upright one.
"""

from __future__ import annotations

import collections
from pathlib import Path

import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base, common
from dm_control.suite.utils import randomizers
from dm_control.utils import rewards

XML_PATH = Path(__file__).with_name("assets") / "stickman.xml"
CONTROL_TIMESTEP = 0.025
TIME_LIMIT = 25.0  # seconds: 1000 control steps
STAND_HEIGHT = 1.15
WALK_SPEED = 1.0
RUN_SPEED = 8.0
SPIN_SPEED = 5.0


def get_model_and_assets() -> tuple[str, dict[str, bytes]]:
    """The stickman MJCF and the dm_control common assets it includes."""
    return XML_PATH.read_text(), common.ASSETS


class Physics(mujoco.Physics):
    """Stickman physics with the quantities its rewards read."""

    def torso_upright(self) -> float:
        """Cosine of the torso's tilt from vertical (1 upright, -1 upside down)."""
        return float(self.named.data.xmat["torso", "zz"])

    def torso_height(self) -> float:
        """Height of the torso centre above the floor (1.3 when standing straight)."""
        return float(self.named.data.xpos["torso", "z"])

    def horizontal_velocity(self) -> float:
        """Forward (x) velocity of the whole body's centre of mass."""
        return float(self.named.data.sensordata["torso_subtreelinvel"][0])

    def angular_momentum_y(self) -> float:
        """Angular momentum of the whole body about the y axis (the flip axis)."""
        return float(self.named.data.subtree_angmom["torso"][1])

    def orientations(self) -> np.ndarray:
        """Planar orientation (xx, xz of the rotation matrix) of every body, ``(2 * nbody,)``."""
        return self.named.data.xmat[1:, ["xx", "xz"]].ravel()


class Stickman(base.Task):
    """Stand, walk, run or flip with the stickman.

    Args:
        move_speed: target forward speed (0 for standing and flipping).
        flip: reward spinning about the y axis instead of moving forward.
        random: seed or ``RandomState`` for initial states.

    Attributes:
        stand_power: the stand term enters the reward raised to this power (1: the task's
            own reward; see the module docstring).
    """

    def __init__(self, move_speed: float = 0.0, flip: bool = False, random=None) -> None:
        self._move_speed = move_speed
        self._flip = flip
        self.stand_power = 1.0
        super().__init__(random=random)

    def initialize_episode(self, physics: Physics) -> None:
        """Random joint angles and orientation, then let the body fall (as walker does)."""
        randomizers.randomize_limited_and_rotational_joints(physics, self.random)
        super().initialize_episode(physics)

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        """Body orientations, torso height and joint velocities."""
        obs = collections.OrderedDict()
        obs["orientations"] = physics.orientations()
        obs["height"] = physics.torso_height()
        obs["velocity"] = physics.velocity()
        return obs

    def get_reward(self, physics: Physics) -> float:
        """The task reward (see the module docstring)."""
        standing = rewards.tolerance(
            physics.torso_height(), bounds=(STAND_HEIGHT, float("inf")), margin=STAND_HEIGHT / 2
        )
        upright = (1 + physics.torso_upright()) / 2
        stand_reward = ((3 * standing + upright) / 4) ** self.stand_power
        if self._flip:
            spin = rewards.tolerance(
                physics.angular_momentum_y(),
                bounds=(SPIN_SPEED, float("inf")),
                margin=SPIN_SPEED,
                value_at_margin=0,
                sigmoid="linear",
            )
            return float(stand_reward * (5 * spin + 1) / 6)
        if self._move_speed == 0:
            return float(stand_reward)
        move = rewards.tolerance(
            physics.horizontal_velocity(),
            bounds=(self._move_speed, float("inf")),
            margin=self._move_speed / 2,
            value_at_margin=0.5,
            sigmoid="linear",
        )
        return float(stand_reward * (5 * move + 1) / 6)


def make(task: str, random=None) -> control.Environment:
    """Build a stickman task: ``"stand"``, ``"walk"``, ``"run"`` or ``"flip"``."""
    settings = {
        "stand": dict(move_speed=0.0),
        "walk": dict(move_speed=WALK_SPEED),
        "run": dict(move_speed=RUN_SPEED),
        "flip": dict(flip=True),
    }
    if task not in settings:
        raise ValueError(f"unknown stickman task {task!r}; known: {sorted(settings)}")
    physics = Physics.from_xml_string(*get_model_and_assets())
    return control.Environment(
        physics,
        Stickman(random=random, **settings[task]),
        time_limit=TIME_LIMIT,
        control_timestep=CONTROL_TIMESTEP,
    )
