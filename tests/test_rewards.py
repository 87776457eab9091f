"""Each custom task reward, checked in poses and velocities with known values.

Poses are set directly in the simulator (``qpos``/``qvel`` then ``forward()``), so the
reward is read from a known state without simulating.
"""

import numpy as np
import pytest


def _task_and_physics(make_env, env_id):
    env = make_env(env_id)
    env.reset(seed=0)
    return env._dmc.task, env.physics


def _set(physics, qpos=None, qvel=None):
    with physics.reset_context():
        if qpos is not None:
            physics.data.qpos[:] = qpos
        if qvel is not None:
            physics.data.qvel[:] = qvel


def _spin(physics, target):
    """Zero pose; ``rooty`` spinning so that the torso subtree's L_y equals ``target``."""
    qpos, qvel = np.zeros(physics.model.nq), np.zeros(physics.model.nv)
    _set(physics, qpos, qvel)
    if target == 0:
        return
    qvel[physics.model.joint("rooty").dofadr[0]] = 1.0
    _set(physics, qpos, qvel)
    per_unit = physics.named.data.subtree_angmom["torso"][1]
    assert abs(per_unit) > 1e-3
    _set(physics, qpos, qvel * target / per_unit)


def _stand_cheetah(physics, lowest_foot_z):
    qpos = np.zeros(physics.model.nq)
    qpos[physics.model.joint("rooty").qposadr[0]] = -np.pi / 2  # nose up
    _set(physics, qpos)
    feet = physics.named.data.xpos[["bfoot", "ffoot"], "z"]
    qpos[physics.model.joint("rootz").qposadr[0]] += lowest_foot_z - feet.min()
    _set(physics, qpos)
    return physics.named.data.xpos[["bfoot", "ffoot"], "z"]


def test_cheetah_stand(make_env):
    task, physics = _task_and_physics(make_env, "founder/cheetah-stand-v0")
    feet = _stand_cheetah(physics, lowest_foot_z=0.05)
    assert feet.max() > 1.0
    assert task.get_reward(physics) == pytest.approx(1.0)
    # highest foot exactly one margin (0.5) below 1.0, lowest inside its bound: 0.1
    _stand_cheetah(physics, lowest_foot_z=0.05 - (feet.max() - 0.5))
    assert physics.named.data.xpos[["bfoot", "ffoot"], "z"].max() == pytest.approx(0.5)
    assert task.get_reward(physics) == pytest.approx(0.1)
    _set(physics, np.zeros(physics.model.nq))  # lying flat
    assert task.get_reward(physics) < 0.01


@pytest.mark.parametrize(("momentum", "expected"), [(0.0, 0.0), (2.5, 0.5), (6.0, 1.0)])
def test_cheetah_flip(make_env, momentum, expected):
    task, physics = _task_and_physics(make_env, "founder/cheetah-flip-v0")
    _spin(physics, momentum)
    assert physics.named.data.subtree_angmom["torso"][1] == pytest.approx(momentum, abs=1e-6)
    assert task.get_reward(physics) == pytest.approx(expected)


@pytest.mark.parametrize("env_id", ["founder/walker-flip-v0", "founder/stickman-flip-v0"])
@pytest.mark.parametrize(("momentum", "expected"), [(0.0, 1 / 6), (2.5, 3.5 / 6), (5.0, 1.0)])
def test_flip_while_standing(make_env, env_id, momentum, expected):
    task, physics = _task_and_physics(make_env, env_id)
    _spin(physics, momentum)  # standing straight, torso at z = 1.3
    assert physics.torso_height() == pytest.approx(1.3)
    assert task.get_reward(physics) == pytest.approx(expected)


def test_stickman_stand(make_env):
    task, physics = _task_and_physics(make_env, "founder/stickman-stand-v0")
    _set(physics, np.zeros(physics.model.nq))
    assert task.get_reward(physics) == pytest.approx(1.0)
    # lying on its side (rooty 90 degrees), torso one margin below 1.15: standing 0.1, upright 0.5
    qpos = np.zeros(physics.model.nq)
    qpos[physics.model.joint("rooty").qposadr[0]] = np.pi / 2
    qpos[physics.model.joint("rootz").qposadr[0]] = 0.575 - 1.3
    _set(physics, qpos)
    assert physics.torso_height() == pytest.approx(0.575)
    assert task.get_reward(physics) == pytest.approx((3 * 0.1 + 0.5) / 4)


@pytest.mark.parametrize(
    ("env_id", "speed", "expected"),
    [
        ("founder/stickman-walk-v0", 1.0, 1.0),
        ("founder/stickman-walk-v0", 0.5, (5 * 0.5 + 1) / 6),  # one margin short: 0.5
        ("founder/stickman-walk-v0", 0.0, 1 / 6),
        ("founder/stickman-run-v0", 8.0, 1.0),
        ("founder/stickman-run-v0", 1.0, (5 * 0.125 + 1) / 6),  # 7/4 margins short, linear
    ],
)
def test_stickman_move(make_env, env_id, speed, expected):
    task, physics = _task_and_physics(make_env, env_id)
    qvel = np.zeros(physics.model.nv)
    qvel[physics.model.joint("rootx").dofadr[0]] = speed
    _set(physics, np.zeros(physics.model.nq), qvel)
    assert physics.horizontal_velocity() == pytest.approx(speed)
    assert task.get_reward(physics) == pytest.approx(expected)


@pytest.mark.parametrize(
    ("quaternion", "expected"),
    [
        ((1, 0, 0, 0), 1.0),  # upright
        ((0, 1, 0, 0), 0.0),  # upside down
        ((np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0), 0.5),  # on its side
    ],
)
def test_quadruped_stand(make_env, quaternion, expected):
    task, physics = _task_and_physics(make_env, "founder/quadruped-stand-v0")
    qpos = physics.data.qpos.copy()
    qpos[3:7] = quaternion  # the root free joint's orientation
    _set(physics, qpos)
    assert task.get_reward(physics) == pytest.approx(expected, abs=1e-6)


def test_stickman_body(make_env):
    env = make_env("founder/stickman-stand-v0")
    model = env.physics.model
    assert model.nu == 10
    for body in (
        "torso",
        "right_thigh",
        "left_leg",
        "right_foot",
        "left_upper_arm",
        "right_forearm",
        "left_hand",
    ):
        model.body(body)  # raises KeyError when missing
    assert model.geom("head") is not None
    assert env._dmc.control_timestep() == pytest.approx(0.025)
