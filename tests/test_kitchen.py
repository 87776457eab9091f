"""Franka Kitchen tasks: success when the object is at its goal, views, fast rendering."""

import mujoco
import numpy as np
import pytest
from gymnasium_robotics.envs.franka_kitchen.kitchen_env import (
    OBS_ELEMENT_GOALS,
    OBS_ELEMENT_INDICES,
)

from founder_gym.envs.kitchen import SUCCESS_THRESHOLDS, TASK_ELEMENTS

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::DeprecationWarning")


@pytest.mark.parametrize("task", sorted(TASK_ELEMENTS))
def test_success_when_object_is_moved_to_its_goal(make_env, task):
    env = make_env(f"founder/kitchen-{task}-v0")
    env.reset(seed=0)
    assert not env.task_success()
    _, reward, *_, info = env.step(np.zeros(9, np.float32))
    assert reward == 0.0 and not info["success"]

    element = TASK_ELEMENTS[task]
    env.data.qpos[OBS_ELEMENT_INDICES[element]] = OBS_ELEMENT_GOALS[element]
    mujoco.mj_forward(env.model, env.data)
    assert env.goal_distance() == pytest.approx(0.0, abs=1e-9)
    assert env.task_success()
    _, reward, terminated, _, info = env.step(np.zeros(9, np.float32))
    assert reward == 1.0 and info["success"] and not terminated


def test_threshold_boundary(make_env):
    env = make_env("founder/kitchen-microwave-v0")
    env.reset(seed=0)
    index = OBS_ELEMENT_INDICES["microwave"]
    goal = OBS_ELEMENT_GOALS["microwave"]
    env.data.qpos[index] = goal + 0.9 * SUCCESS_THRESHOLDS["microwave"]
    assert env.task_success()
    env.data.qpos[index] = goal + 1.1 * SUCCESS_THRESHOLDS["microwave"]
    assert not env.task_success()


def test_episode_is_140_agent_steps(make_env):
    env = make_env("founder/kitchen-light-v0", pixels=False)
    env.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        *_, truncated, _ = env.step(np.zeros(9, np.float32))
        steps += 1
    assert steps == 140


def test_views_differ_and_proxy_mesh_keeps_physics(make_env):
    main = make_env("founder/kitchen-slide-v0")
    top = make_env("founder/kitchen-slide-v0", view="top")
    full = make_env("founder/kitchen-slide-v0", robot_mesh="full")
    images = [env.reset(seed=0)[0]["image"] for env in (main, top, full)]
    assert np.abs(images[0].astype(int) - images[1]).mean() > 20  # another viewpoint
    assert np.abs(images[0].astype(int) - images[2]).mean() < 10  # same view, proxy arm
    np.testing.assert_array_equal(main.model.geom_contype, full.model.geom_contype)
    np.testing.assert_array_equal(main.model.geom_conaffinity, full.model.geom_conaffinity)
    action = np.full(9, 0.3, np.float32)
    for _ in range(3):
        s_main = main.step(action)[0]["state"]
        s_full = full.step(action)[0]["state"]
    np.testing.assert_allclose(s_main, s_full)


def test_bad_kitchen_arguments():
    import gymnasium as gym

    with pytest.raises(ValueError, match="unknown kitchen view 'side'"):
        gym.make("founder/kitchen-light-v0", view="side")
    with pytest.raises(ValueError, match="robot_mesh"):
        gym.make("founder/kitchen-light-v0", robot_mesh="low")
