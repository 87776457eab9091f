"""Every registered id passes gymnasium's checker; the SB3 wrapper passes SB3's; seeds repeat."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import founder_gym
from founder_gym.envs.wrappers import SB3ObservationWrapper

ALL_IDS = founder_gym.registered_ids(runnable=True)


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("env_id", ALL_IDS)
def test_gymnasium_check_env(env_id, make_env):
    env = make_env(env_id)
    check_env(env)
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (64, 64, 3) and obs["image"].dtype == np.uint8
    assert obs["prompt"] == founder_gym.get_task(env_id).prompt
    assert env.observation_space.contains(obs)


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize(
    "env_id",
    [
        "founder/cheetah-run-v0",
        "founder/reach-top-left-v0",
        "founder/kitchen-light-v0",
        "founder/crafter-hunt-cow-v0",
    ],
)
@pytest.mark.parametrize("keys", [("image",), ("image", "state")])
def test_sb3_wrapper_passes_sb3_checker(env_id, keys):
    env = SB3ObservationWrapper(gym.make(env_id), keys)
    sb3_check_env(env)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()


def test_sb3_wrapper_rejects_text_keys():
    with pytest.raises(ValueError, match="prompt"):
        SB3ObservationWrapper(gym.make("founder/reach-center-v0"), ("image", "prompt"))


def test_dmc_episode_shape(make_env):
    env = make_env("founder/walker-walk-v0")
    env.reset(seed=1)
    steps, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated
        steps += 1
    assert steps == 500  # 1000 control steps, action repeat 2
    assert env.action_space.low.min() == -1 and env.action_space.high.max() == 1


@pytest.mark.parametrize("env_id", ["founder/cheetah-flip-v0", "founder/stickman-run-v0"])
def test_same_seed_same_frames_and_rewards(env_id, make_env):
    def run(seed):
        env = make_env(env_id)
        obs, _ = env.reset(seed=seed)
        actions = np.random.default_rng(7).uniform(-1, 1, (30, *env.action_space.shape))
        frames, rewards = [obs["image"]], []
        for a in actions:
            obs, r, *_ = env.step(a.astype(np.float32))
            frames.append(obs["image"])
            rewards.append(r)
        return np.stack(frames), np.array(rewards)

    f1, r1 = run(3)
    f2, r2 = run(3)
    f3, _ = run(4)
    np.testing.assert_array_equal(f1, f2)
    np.testing.assert_array_equal(r1, r2)
    assert not np.array_equal(f1[0], f3[0])


def test_quadruped_uses_camera_two(make_env):
    assert make_env("founder/quadruped-run-v0").camera_id == 2
    assert make_env("founder/walker-run-v0").camera_id == 0


def test_render_rgb_array_and_no_pixels(make_env):
    env = make_env("founder/cheetah-run-v0", render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(env.render(), obs["image"])
    blind = make_env("founder/cheetah-run-v0", pixels=False)
    obs, _ = blind.reset(seed=0)
    assert not obs["image"].any() and obs["state"].shape == (17,)


def test_vector_env_batches_prompts():
    envs = gym.make_vec("founder/reach-center-v0", num_envs=2, vectorization_mode="sync")
    obs, _ = envs.reset(seed=0, options={"prompt": "go to the middle"})
    assert obs["image"].shape == (2, 64, 64, 3)
    assert tuple(obs["prompt"]) == ("go to the middle", "go to the middle")
    envs.close()


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="action_repeat"):
        gym.make("founder/cheetah-run-v0", action_repeat=0)
    with pytest.raises(ValueError, match="render_mode"):
        gym.make("founder/reach-center-v0", render_mode="depth_array")
    with pytest.raises(ValueError, match="image_size"):
        gym.make("founder/reach-center-v0", image_size=2)
