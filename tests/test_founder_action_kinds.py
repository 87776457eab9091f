"""FOUNDER end to end with integer actions: the reach toy made ``Discrete(5)`` (stay, up,
down, left, right) and ``MultiDiscrete([3, 3])`` (per axis -, 0, +), a random dataset, the
shipped mini VLM and every stage at the tiny preset. The policy must end nearer the
prompted corner than the uniform random policy by a margin, act in the env's own integers,
and survive a save and load; mismatched action spaces are refused with clear errors.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from founder_gym.agents.founder import Founder
from founder_gym.agents.stages import preset as stage_preset
from founder_gym.common.actions import ActionSpec
from founder_gym.data.collect import collect
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.recipes import Part
from founder_gym.data.storage import DatasetError
from founder_gym.eval.evaluate import evaluate
from founder_gym.tasks import get_task
from tests.reach_rollouts import final_distance

TARGET = "top-left"
SIZE = 32  # small images: the tiny world model trains in a few minutes on two CPU cores
DATA_STEPS = 4000
EPISODES, STEPS = 6, 50
MARGIN = 0.7  # the policy's mean final distance must be below MARGIN x the random one's


@pytest.fixture(scope="module", params=["discrete", "multi_discrete"])
def trained(request, tmp_path_factory):
    kind = request.param
    env = {"actions": kind, "image_size": SIZE, "point_radius": 0.35}
    root = tmp_path_factory.mktemp(kind)
    data = root / "reach-v0"
    part = Part("random", "reach-center", DATA_STEPS)
    collect("reach", [part], data, image_size=SIZE, progress=False, env_kwargs=env)
    config = stage_preset("tiny", SIZE)
    agent = Founder(
        "reach", vlm="mini", preset="tiny", run_dir=root / "run", progress=False, config=config
    )
    agent.learn(data, prompt=get_task(f"reach-{TARGET}").prompt)
    return kind, env, agent, data, root


def test_the_dataset_stores_the_envs_integers(trained):
    kind, env, _, data, _ = trained
    dataset = OfflineDataset(data)
    space = gym.make(get_task("reach-center").env_id, **env).action_space
    assert dataset.action_space == space
    actions = np.concatenate([dataset.actions(i) for i in range(len(dataset))])
    assert actions.dtype == np.int64
    assert actions.shape[1:] == (() if kind == "discrete" else (2,))
    assert all(space.contains(a) for a in actions[:200])
    assert dataset.steps(0)["action"].shape[-1] == ActionSpec.from_space(space).dim


def test_policy_reaches_the_prompted_corner_in_the_envs_actions(trained, tmp_path):
    kind, env, agent, _, _ = trained
    assert agent.action_spec.kind == kind
    random = final_distance(None, TARGET, EPISODES, STEPS, seed=1, env_kwargs=env)
    by_prompt = final_distance(agent, TARGET, EPISODES, STEPS, seed=1, env_kwargs=env)
    print(f"{kind}: final distance {by_prompt:.3f}, random {random:.3f}")
    assert by_prompt < MARGIN * random, (kind, by_prompt, random)

    obs = gym.make(get_task(f"reach-{TARGET}").env_id, **env).reset(seed=3)[0]
    one, _ = agent.predict(obs, deterministic=True)
    assert np.asarray(one).dtype == np.int64
    assert np.shape(one) == (() if kind == "discrete" else (2,))
    batch, _ = agent.predict({"image": np.stack([obs["image"]] * 3)}, deterministic=True)
    assert batch.shape == (3, *np.shape(one)) and batch.dtype == np.int64

    saved = agent.save(tmp_path / "agent")
    meta = json.loads((saved / "agent.json").read_text())
    assert meta["actions"] == agent.action_spec.to_dict()
    loaded = Founder.load(saved, progress=False)
    assert loaded.action_spec == agent.action_spec
    again, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(again, one)


def test_mismatched_action_spaces_are_refused(trained, tmp_path):
    kind, env, agent, _, _ = trained
    other = "multi_discrete" if kind == "discrete" else "discrete"
    wrong_env = {**env, "actions": other}
    with pytest.raises(ValueError, match=f"the policy has actions {kind}"):
        evaluate(agent, f"founder/reach-{TARGET}-v0", n_episodes=1, env_kwargs=wrong_env)
    with pytest.raises(ValueError, match="the policy has actions"):
        evaluate(agent, f"founder/reach-{TARGET}-v0", n_episodes=1, env_kwargs={"image_size": SIZE})
    # a dataset of the other kind is another dataset for the run
    wrong = tmp_path / "other-v0"
    part = Part("random", "reach-center", 200)
    collect("reach", [part], wrong, image_size=SIZE, progress=False, env_kwargs=wrong_env)
    from founder_gym.worldmodel.encode import encode_dataset

    with pytest.raises(DatasetError, match="action dimension"):  # 5 one-hots vs 3 + 3
        encode_dataset(agent.run / "wm", wrong, progress=False)
    with pytest.raises(DatasetError, match="another dataset"):
        Founder("reach", vlm=agent.vlm, preset="tiny", run_dir=agent.run, progress=False).pretrain(
            wrong
        )
