"""The toy ``reach`` family: its pictures, its reward and its normalisation scores."""

import numpy as np
import pytest

from founder_gym import get_task, normalized_score
from founder_gym.envs.reach import POINT_COLOR, TARGETS, ReachEnv


def _mean_return(env, policy, episodes, seed=0):
    env.action_space.seed(seed)
    total = 0.0
    for ep in range(episodes):
        env.reset(seed=seed + ep)
        done = False
        while not done:
            a = env.expert_action() if policy == "expert" else env.action_space.sample()
            _, r, term, trunc, _ = env.step(a)
            total += r
            done = term or trunc
    return total / episodes


@pytest.mark.parametrize("target", ["top-left", "center"])
def test_table_scores_match_measured_policies(target):
    env = ReachEnv(target)
    spec = get_task(f"reach-{target}")
    expert = _mean_return(env, "expert", 100, seed=10_000)
    random = _mean_return(env, "random", 100, seed=10_000)
    assert expert == pytest.approx(spec.expert_score, rel=0.1)
    assert random == pytest.approx(spec.random_score, rel=0.1)
    assert normalized_score(spec.env_id, expert) > 0.9


def test_reward_is_minus_distance_to_the_ids_target():
    env = ReachEnv("bottom-right")
    env.reset(seed=0)
    env.position = np.array([0.7, -0.7 + 0.3])
    _, reward, *_ = env.step(np.zeros(2, np.float32))
    assert reward == pytest.approx(-0.3)
    assert tuple(env.target) == TARGETS["bottom-right"]


def test_image_shows_the_point_where_it_is():
    env = ReachEnv("center")
    env.reset(seed=0)
    env.position = np.array([-0.9, 0.9])  # top left
    image = env._image()
    point = np.all(image == POINT_COLOR, axis=-1)
    rows, cols = np.nonzero(point)
    assert rows.mean() < 8 and cols.mean() < 8
    env.position = np.array([0.9, -0.9])
    rows, cols = np.nonzero(np.all(env._image() == POINT_COLOR, axis=-1))
    assert rows.mean() > 56 and cols.mean() > 56


def test_point_stays_in_the_arena_and_episode_lasts_100_steps():
    env = ReachEnv("top-right")
    env.reset(seed=1)
    for t in range(100):
        _, _, term, trunc, _ = env.step(np.ones(2, np.float32))
        assert not term
        assert trunc == (t == 99)
    assert np.all(env.position <= 1.0)


def test_reach_is_fast():
    env = ReachEnv("top-left")
    env.reset(seed=0)
    import time

    start = time.perf_counter()
    for _ in range(2000):
        env.step(np.zeros(2, np.float32))
    assert 2000 / (time.perf_counter() - start) > 1000  # "thousands of steps/s"; loose bound
