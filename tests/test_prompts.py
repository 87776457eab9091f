"""Prompt goals: custom text, video prompts, and clear errors on bad ones."""

import numpy as np
import pytest

REACH = "founder/reach-top-left-v0"


def test_default_prompt_and_empty_video(make_env):
    env = make_env(REACH)
    obs, info = env.reset(seed=0)
    assert obs["prompt"] == "move to the top left corner" == info["prompt"]
    assert obs["prompt_video"].shape == (8, 64, 64, 3) and not obs["prompt_video"].any()


def test_custom_prompt_lasts_one_episode(make_env):
    env = make_env("founder/cheetah-run-v0")
    obs, _ = env.reset(seed=0, options={"prompt": "doing backflips"})
    assert obs["prompt"] == "doing backflips"
    obs, *_ = env.step(env.action_space.sample())
    assert obs["prompt"] == "doing backflips"
    obs, _ = env.reset()
    assert obs["prompt"] == "running like a quadruped"


def test_any_reasonable_prompt_is_in_the_space(make_env):
    env = make_env(REACH)
    prompt = "Walk 2 steps, then run! (fast; 100% effort) -- ok?"
    obs, _ = env.reset(options={"prompt": prompt})
    assert obs["prompt"] == prompt
    assert env.observation_space.contains(obs)


def test_prompt_changes_what_the_agent_is_told_not_the_reward(make_env):
    def rewards(options):
        env = make_env(REACH)
        env.reset(seed=5, options=options)
        return [env.step(np.array([0.3, -0.8], np.float32))[1] for _ in range(10)]

    assert rewards(None) == rewards({"prompt": "move to the bottom right corner"})


def test_video_prompt_is_resized_and_observed(make_env):
    env = make_env(REACH)
    frames = np.random.default_rng(0).integers(0, 256, (8, 32, 48, 3), dtype=np.uint8)
    obs, info = env.reset(seed=0, options={"prompt_video": frames})
    assert obs["prompt"] == "" and info["video_prompt"]
    assert obs["prompt_video"].shape == (8, 64, 64, 3) and obs["prompt_video"].any()
    assert env.observation_space.contains(obs)
    same = np.random.default_rng(0).integers(0, 256, (8, 64, 64, 3), dtype=np.uint8)
    obs, _ = env.reset(options={"prompt_video": same})
    np.testing.assert_array_equal(obs["prompt_video"], same)
    obs, _ = env.reset()
    assert not obs["prompt_video"].any()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"prompt": 3}, "prompt must be a str, got int"),
        ({"prompt": "   "}, "must contain text"),
        ({"prompt": "x" * 600}, "600 characters"),
        ({"prompt": "caf\u00e9"}, "outside the prompt charset"),
        ({"prompt_video": [[0]]}, r"numpy array of shape \(8, H, W, 3\), got list"),
        ({"prompt_video": np.zeros((8, 64, 64, 3), np.float32)}, "got dtype float32"),
        ({"prompt_video": np.zeros((7, 64, 64, 3), np.uint8)}, r"got shape \(7, 64, 64, 3\)"),
        ({"prompt_video": np.zeros((8, 64, 64), np.uint8)}, r"got shape \(8, 64, 64\)"),
        ({"goal": "x"}, "unknown reset options"),
        ({"prompt": "a", "prompt_video": np.zeros((8, 4, 4, 3), np.uint8)}, "not both"),
        ("stand", "options must be a dict"),
    ],
)
def test_bad_prompts_raise_value_errors(make_env, options, message):
    env = make_env(REACH)
    with pytest.raises(ValueError, match=message):
        env.reset(options=options)


def test_bad_prompt_keeps_the_running_episode(make_env):
    env = make_env(REACH)
    env.reset(seed=0, options={"prompt": "go left"})
    before = env.position.copy()
    with pytest.raises(ValueError):
        env.reset(options={"prompt": 7})
    np.testing.assert_array_equal(env.position, before)
    assert env.goal.text == "go left"


def test_bad_default_prompt_in_constructor():
    import gymnasium as gym

    with pytest.raises(ValueError, match="prompt must be a str"):
        gym.make(REACH, prompt=42)
