"""Scripted Franka Kitchen experts: they solve a task within one episode, with valid actions."""

import numpy as np
import pytest

from founder_gym.envs.kitchen import TASK_ELEMENTS
from founder_gym.experts.scripted_kitchen import SCRIPTED_KITCHEN_TASKS, KitchenScriptedExpert

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::DeprecationWarning")

EPISODE_STEPS = 140  # agent steps in a kitchen episode


def run_until_success(env, expert: KitchenScriptedExpert, seed: int) -> int | None:
    """Agent steps until the first success, or None if the episode ends without one."""
    observation, _ = env.reset(seed=seed)
    expert.reset(env, seed)
    for step in range(1, EPISODE_STEPS + 1):
        observation, reward, terminated, truncated, info = env.step(expert.act(env, observation))
        if reward > 0:
            assert info["success"]
            return step
        if terminated or truncated:
            break
    return None


def test_supported_tasks_are_the_kitchen_tasks():
    assert sorted(SCRIPTED_KITCHEN_TASKS) == sorted(f"kitchen-{t}" for t in TASK_ELEMENTS)


@pytest.mark.parametrize("seed", [0, 1])
def test_light_expert_succeeds_within_one_episode(make_env, seed):
    env = make_env("founder/kitchen-light-v0", pixels=False)
    steps = run_until_success(env, KitchenScriptedExpert("kitchen-light"), seed)
    assert steps is not None and steps < EPISODE_STEPS


def test_microwave_expert_succeeds_with_noise(make_env):
    env = make_env("founder/kitchen-microwave-v0", pixels=False)
    expert = KitchenScriptedExpert("kitchen-microwave", noise=0.1)
    assert expert.task == "kitchen-microwave" and expert.noise == 0.1
    assert run_until_success(env, expert, seed=3) is not None


def test_unknown_task_raises():
    with pytest.raises(ValueError, match="kitchen-oven") as error:
        KitchenScriptedExpert("kitchen-oven")
    assert "kitchen-microwave" in str(error.value)
    with pytest.raises(ValueError, match="noise"):
        KitchenScriptedExpert("kitchen-light", noise=-0.1)


def test_act_before_reset_raises(make_env):
    env = make_env("founder/kitchen-light-v0", pixels=False)
    observation, _ = env.reset(seed=0)
    with pytest.raises(RuntimeError, match="reset"):
        KitchenScriptedExpert("kitchen-light").act(env, observation)


@pytest.mark.parametrize("task", ["kitchen-kettle", "kitchen-burner"])
def test_actions_are_in_range(make_env, task):
    env = make_env(f"founder/{task}-v0", pixels=False)
    expert = KitchenScriptedExpert(task, noise=0.5)
    observation, _ = env.reset(seed=0)
    expert.reset(env, seed=0)
    for _ in range(15):
        action = expert.act(env, observation)
        assert action.shape == (9,) and action.dtype == np.float32
        assert np.all(action >= -1.0) and np.all(action <= 1.0)
        observation, *_ = env.step(action)


def test_noise_is_seeded(make_env):
    env = make_env("founder/kitchen-slide-v0", pixels=False)
    expert = KitchenScriptedExpert("kitchen-slide", noise=0.1)
    runs = []
    for seed in (5, 5, 6):
        observation, _ = env.reset(seed=seed)
        expert.reset(env, seed)
        runs.append(expert.act(env, observation))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])
