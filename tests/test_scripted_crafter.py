"""Scripted Crafter experts: they reach the easy tasks' targets and act validly."""

import gymnasium as gym
import pytest

import founder_gym.registry  # noqa: F401  (registers the ids)
from founder_gym.experts.scripted_crafter import SCRIPTED_CRAFTER_TASKS, CrafterScriptedExpert

EPISODE_STEPS = 500


def _first_success(task: str, seed: int, noise: float = 0.0) -> int | None:
    """Steps to the first success of one episode (None: none), checking every action."""
    env = gym.make(f"founder/{task}-v0")
    expert = CrafterScriptedExpert(task, noise=noise)
    try:
        observation, _ = env.reset(seed=seed)
        expert.reset(env, seed)
        for step in range(1, EPISODE_STEPS + 1):
            action = expert.act(env, observation)
            assert type(action) is int and 0 <= action < env.action_space.n
            observation, _, terminated, truncated, info = env.step(action)
            if info["success"]:
                return step
            if terminated or truncated:
                return None
        return None
    finally:
        env.close()


@pytest.mark.parametrize("task", ["crafter-chop-trees", "crafter-drink-water"])
@pytest.mark.parametrize("seed", [0, 1])
def test_expert_succeeds_within_an_episode(task, seed):
    assert _first_success(task, seed) is not None


def test_noisy_expert_acts_validly():
    _first_success("crafter-hunt-cow", seed=2, noise=0.5)  # asserts each action's range


def test_tasks_and_attributes():
    assert len(SCRIPTED_CRAFTER_TASKS) == 6
    expert = CrafterScriptedExpert("crafter-place-table", noise=0.1)
    assert expert.task == "crafter-place-table" and expert.noise == 0.1
    assert CrafterScriptedExpert("defeat-zombie").task == "crafter-defeat-zombie"


def test_unknown_task_raises_naming_the_known_ones():
    with pytest.raises(ValueError, match="crafter-fly") as caught:
        CrafterScriptedExpert("crafter-fly")
    assert all(task in str(caught.value) for task in SCRIPTED_CRAFTER_TASKS)
