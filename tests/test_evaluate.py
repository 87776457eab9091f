"""``evaluate``: any agent with no glue (SB3 models read their observation keys), and one
prompt per episode through each env's reset options."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from founder_gym.envs.wrappers import SB3ObservationWrapper
from founder_gym.eval.evaluate import evaluate

ENV = "founder/reach-center-v0"


@pytest.mark.parametrize(
    ("keys", "policy"), [(("state",), "MlpPolicy"), (("image", "state"), "MultiInputPolicy")]
)
def test_an_sb3_model_is_evaluated_without_an_observation_fn(keys, policy):
    from stable_baselines3 import SAC

    env = SB3ObservationWrapper(gym.make(ENV), keys)
    model = SAC(policy, env, buffer_size=10, learning_starts=0, seed=0)
    result = evaluate(model, ENV, n_episodes=2, max_steps=5)
    assert len(result["returns"]) == 2 and np.isfinite(result["mean_return"])


def test_a_policy_whose_space_fits_no_key_is_told_what_to_pass():
    class Odd:
        observation_space = spaces.Box(0, 1, (7,), np.float32)

        def predict(self, obs, state, start, deterministic):
            raise AssertionError("never called")

    with pytest.raises(ValueError, match="pass observation_fn"):
        evaluate(Odd(), ENV, n_episodes=1, max_steps=2)


def test_each_episode_is_told_its_own_prompt_and_ends_where_recorded():
    seen = []

    class Recorder:
        def predict(self, obs, state, start, deterministic):
            seen.append(list(obs["prompt"]))
            return np.ones((len(obs["image"]), 2), np.float32), None  # up and to the right

    prompts = ["go left", "go right", "stay"]
    result = evaluate(Recorder(), ENV, prompt=prompts, n_episodes=3, max_steps=4)
    assert seen[0] == prompts and seen[-1] == prompts
    assert result["prompt"] == prompts
    ends = np.asarray(result["final_state"])
    assert ends.shape[0] == 3 and (ends[:, :2] > -1).all()
    with pytest.raises(ValueError, match="2 prompts for n_episodes=3"):
        evaluate(Recorder(), ENV, prompt=["a", "b"], n_episodes=3)
