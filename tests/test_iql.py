"""Offline IQL on VLM clip embeddings with the prompt-probability reward (MineCLIP-IQL).

Real and tiny: a random reach dataset from ``collect`` (continuous actions) and one written
here with four discrete moves, the shipped mini VLM, the tiny preset. The policies must end
their episodes nearer a prompted corner (never drawn in the image) than a uniform random
policy does.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from founder_gym.baselines.iql import OfflineIQL, preset
from founder_gym.baselines.iql_data import Transitions
from founder_gym.baselines.iql_networks import ActionCodec
from founder_gym.baselines.prompt_reward import default_negatives, prompt_probability_reward
from founder_gym.data.collect import collect
from founder_gym.data.episode import Episode
from founder_gym.data.recipes import Part
from founder_gym.data.storage import DatasetError, DatasetWriter
from founder_gym.envs.reach import TARGETS
from founder_gym.tasks import get_task
from founder_gym.vlm import load_vlm
from tests.reach_rollouts import final_distance

STEPS = 4000  # transitions of each dataset
EPISODES, HORIZON = 8, 60  # evaluation rollouts
# Discrete actions: four moves and no "stay" (a clip-fed policy that stays sees a still clip,
# which in random data only follows an episode's start, and may stay for good).
MOVES = np.array([[-1, 0], [1, 0], [0, 1], [0, -1]], np.float32)


@pytest.fixture(scope="module")
def vlm():
    return load_vlm("mini")


@pytest.fixture(scope="module")
def box_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("iql") / "reach-box"
    collect("reach", [Part("random", "reach-center", STEPS)], root, progress=False)
    return root


def _discrete_episode(env: gym.Env, seed: int, rng: np.random.Generator) -> Episode:
    obs, _ = env.reset(seed=seed)
    images, states, actions = [obs["image"]], [obs["state"]], []
    move, done = int(rng.integers(len(MOVES))), False
    while not done:
        if rng.random() > 0.7:  # hold a move for a few steps, like the random collector
            move = int(rng.integers(len(MOVES)))
        obs, _, terminated, truncated, _ = env.step(MOVES[move])
        actions.append(move)
        images.append(obs["image"])
        states.append(obs["state"])
        done = terminated or truncated
    return Episode(
        images=np.stack(images),
        actions=np.asarray(actions, np.int64),
        terminated=False,
        states=np.stack(states).astype(np.float32),
        source={"policy": "random", "task": "reach-center"},
    )


@pytest.fixture(scope="module")
def discrete_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("iql") / "reach-discrete"
    env = gym.make(get_task("reach-center").env_id)
    writer = DatasetWriter.open(root, "reach", 64, gym.spaces.Discrete(len(MOVES)))
    rng = np.random.default_rng(0)
    written, seed = 0, 0
    while written < STEPS:
        episode = _discrete_episode(env, seed, rng)
        writer.write(episode)
        written, seed = written + episode.length, seed + 1
    env.close()
    return root


@pytest.fixture(scope="module")
def box_agent(box_data, vlm):
    agent = OfflineIQL("reach", vlm=vlm, preset="tiny", progress=False)
    return agent.learn(box_data, get_task("reach-top-left").prompt)


class DiscreteMoves:
    """A discrete-action agent driving the continuous reach env (``agent`` None: uniform moves)."""

    def __init__(self, agent: OfflineIQL | None, seed: int = 0) -> None:
        self.agent, self.rng = agent, np.random.default_rng(seed)

    def predict(self, obs, state, start, deterministic=True):
        if self.agent is None:
            return MOVES[self.rng.integers(len(MOVES), size=len(obs["image"]))], None
        moves, state = self.agent.predict(obs, state, start, deterministic)
        assert moves.shape == (len(obs["image"]),) and moves.dtype == np.int64
        return MOVES[moves], state


def test_the_reward_is_the_prompt_probability_above_chance():
    prompt = torch.tensor([1.0, 0.0, 0.0])
    negatives = torch.tensor([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    clips = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 1.0]])
    r = prompt_probability_reward(clips, prompt, negatives, logit_scale=10.0)
    p = torch.softmax(10.0 * torch.tensor([1.0, 0.0, 0.0]), 0)[0]
    torch.testing.assert_close(r[0], p - 1 / 3)
    assert r[1] == 0.0  # below chance: thresholded at zero
    torch.testing.assert_close(r[2], torch.tensor(0.0))  # equally similar to all: chance
    with pytest.raises(ValueError, match="at least one negative"):
        prompt_probability_reward(clips, prompt, negatives[:0], 10.0)
    negatives = default_negatives("reach", "Move to the  top left corner")
    assert len(negatives) == 4 and get_task("reach-top-left").prompt not in negatives


def test_action_codecs_round_trip_every_space():
    box = ActionCodec.of(
        gym.spaces.Box(np.array([0, -2], np.float32), np.array([1, 2], np.float32))
    )
    a = np.array([[0.0, -2.0], [1.0, 2.0], [0.5, 0.0]], np.float32)
    target = box.targets(a)
    np.testing.assert_allclose(target.numpy(), [[-1, -1], [1, 1], [0, 0]], atol=1e-6)
    np.testing.assert_allclose(box.to_env(target), a, atol=1e-6)
    discrete = ActionCodec.of(gym.spaces.Discrete(4, start=1))
    target = discrete.targets(np.array([1, 4, 2]))
    assert target.tolist() == [[0], [3], [1]]
    assert discrete.to_env(target).tolist() == [1, 4, 2]
    assert discrete.critic_input(target).sum(1).tolist() == [1, 1, 1]
    assert discrete.targets(np.eye(4)[[3, 0]]).tolist() == [[3], [0]]  # one-hot rows
    multi = ActionCodec.of(gym.spaces.MultiDiscrete([3, 2]))
    stored = np.array([[2.0, 1.0], [0.0, 0.0]])  # stored as floats
    assert multi.to_env(multi.targets(stored)).tolist() == [[2, 1], [0, 0]]
    assert multi.critic_input(multi.targets(stored)).shape == (2, 5)
    with pytest.raises(ValueError, match="outside the space"):
        multi.targets(np.array([[3, 0]]))
    with pytest.raises(TypeError, match="Box, Discrete and MultiDiscrete"):
        ActionCodec.of(gym.spaces.MultiBinary(3))


def test_config_values_are_checked():
    with pytest.raises(ValueError, match=r"IQLConfig.expectile must be in \(0, 1\), got 1.5"):
        preset("tiny", expectile=1.5)
    with pytest.raises(ValueError, match=r"IQLConfig.steps must be > 0, got 0"):
        preset("tiny", steps=0)
    with pytest.raises(ValueError, match="unknown IQL preset 'huge'"):
        preset("huge")


def test_multidiscrete_policy_learns_the_rewarded_choice(tmp_path):
    """One-step bandit: reward 1 only for the slot choices (2, 0); the policy must pick them
    in each of four observed states. (The states repeat: with a distinct random observation
    per transition, the advantage-weighted policy also fits the behaviour's random actions to
    the noise, and its picks depended on the global RNG that earlier tests left.)"""
    rng = np.random.default_rng(0)
    n, dim = 2000, 8
    actions = torch.from_numpy(rng.integers(0, [3, 2], (n, 2)))
    rewards = ((actions[:, 0] == 2) & (actions[:, 1] == 0)).float()
    states = torch.randn(4, dim, generator=torch.Generator().manual_seed(0))
    embeddings = states[torch.from_numpy(rng.integers(0, 4, 2 * n))]
    transitions = Transitions(
        embeddings, torch.arange(0, 2 * n, 2), actions, rewards, torch.ones(n)
    )
    agent = OfflineIQL("reach", vlm=None, preset="tiny", progress=False)
    codec = ActionCodec.of(gym.spaces.MultiDiscrete([3, 2]))
    agent._train(transitions, codec, 300, tmp_path / "train", resume=False)
    with torch.no_grad():
        obs = agent.nets.normalise(states)
        picks = codec.to_env(agent.nets.policy.act(obs, True, agent._generator))
    assert (picks == [2, 0]).all(), picks
    assert (tmp_path / "train" / "metrics.jsonl").is_file()
    assert any((tmp_path / "train" / "tb").iterdir())


def test_iql_reaches_a_hidden_corner_better_than_random(box_agent):
    assert box_agent.meta["negatives"] == default_negatives("reach", box_agent.meta["prompt"])
    assert 0 < box_agent.meta["mean_reward"] < 1 - 1 / 5
    by_prompt = final_distance(box_agent, "top-left", EPISODES, HORIZON, seed=3)
    random = final_distance(None, "top-left", EPISODES, HORIZON, seed=3)
    # A clip-fed policy learned from correlated random actions partly keeps the motion it
    # sees (and a still clip is rare in the data), so the margin is smaller than FOUNDER's.
    assert by_prompt < 0.9 * random, (by_prompt, random)


def test_discrete_iql_reaches_a_hidden_corner_better_than_random(discrete_data, vlm, tmp_path):
    from founder_gym.eval.evaluate import evaluate

    agent = OfflineIQL("reach", vlm=vlm, preset="tiny", progress=False)
    agent.learn(discrete_data, get_task("reach-bottom-right").prompt, log_dir=tmp_path / "run")
    env_id = get_task("reach-bottom-right").env_id
    target = np.asarray(TARGETS["bottom-right"])
    ends = {}
    for name, policy in (("iql", DiscreteMoves(agent)), ("random", DiscreteMoves(None))):
        result = evaluate(policy, env_id, n_episodes=EPISODES, seed=3, max_steps=HORIZON)
        ends[name] = np.linalg.norm(np.asarray(result["final_state"])[:, :2] - target, axis=1)
    assert ends["iql"].mean() < 0.8 * ends["random"].mean(), ends


def test_save_load_and_agent_folders(box_agent, box_data, tmp_path):
    import founder_gym
    from founder_gym.agents.kinds import agent_kind, load_agent, method_of

    path = box_agent.save(tmp_path / "iql")
    assert json.loads((path / "iql.json").read_text())["prompt"] == box_agent.meta["prompt"]
    assert agent_kind(path) == "iql" and method_of(path) == "IQL"
    env_id = get_task("reach-top-left").env_id
    loaded = load_agent(path, env_id)
    assert isinstance(loaded, OfflineIQL)
    env = gym.vector.SyncVectorEnv([lambda: gym.make(env_id)] * 3)
    obs, _ = env.reset(seed=5)
    state, start = None, np.ones(3, bool)
    for _ in range(10):  # the same clips and the same actions over a few steps
        a, s = box_agent.predict(obs, state, start)
        b, state = loaded.predict(obs, state, start)
        np.testing.assert_allclose(a, b, rtol=1e-6)
        assert s.shape == (3, 8, 64, 64, 3)
        obs, _, term, trunc, _ = env.step(a)
        start = term | trunc
    single, _ = loaded.predict(gym.make(env_id).reset(seed=0)[0])
    assert single.shape == (2,) and np.abs(single).max() <= 1
    result = founder_gym.evaluate(loaded, env_id, n_episodes=2, max_steps=5)
    assert len(result["returns"]) == 2
    # compare puts it in its own column, before the random policy's
    from founder_gym.agents.random_agent import RandomPolicy
    from founder_gym.eval.compare import comparison

    random = RandomPolicy.save_seed(tmp_path / "random", 0)
    for folder in (path, random):
        (folder / "eval").mkdir()
        record = {"env_id": env_id, "normalized": result["normalized"]}
        (folder / "eval" / "reach-top-left-seed0.json").write_text(json.dumps(record))
    assert comparison([random, path])["methods"] == ["IQL", "random"]
    with pytest.raises(FileNotFoundError, match="not a saved offline IQL"):
        OfflineIQL.load(tmp_path / "nothing")
    with pytest.raises(ValueError, match="domain 'reach', not 'cheetah'"):
        OfflineIQL.load(path, env="cheetah-run")
    with pytest.raises(ValueError, match="trained on 64x64"):
        loaded.predict(np.zeros((32, 32, 3), np.uint8))


def test_bad_inputs_are_named(box_data, vlm):
    agent = OfflineIQL("cheetah", vlm=vlm, preset="tiny", progress=False)
    with pytest.raises(DatasetError, match="dataset of domain 'reach'"):
        agent.learn(box_data, "run")
    agent = OfflineIQL("reach", vlm=vlm, preset="tiny", progress=False)
    with pytest.raises(TypeError, match="a prompt must be a str"):
        agent.learn(box_data, 3)
    with pytest.raises(RuntimeError, match="no policy yet"):
        agent.predict(np.zeros((64, 64, 3), np.uint8))
    with pytest.raises(ValueError, match="no negative prompts"):
        agent.learn(box_data, "go somewhere", negatives=[])


def test_cli_baseline_iql_with_a_video_prompt(box_data, tmp_path):
    from founder_gym.cli.main import main

    env = gym.make(get_task("reach-top-left").env_id).unwrapped
    env.reset(seed=0)
    frames = []
    for _ in range(8):
        env.step(env.expert_action())
        frames.append(env._image())
    video = tmp_path / "corner.npy"
    np.save(video, np.stack(frames))
    out = tmp_path / "iql-cli"
    args = ["baseline", "iql", "--dataset", str(box_data), "--prompt-video", str(video)]
    assert main([*args, "--preset", "tiny", "--steps", "20", "--out", str(out)]) == 0
    cli = OfflineIQL.load(out, env="reach")
    assert cli.meta["steps"] == 20 and cli.meta["prompt"] == "<video>"
    assert cli.meta["negatives"] == preset("tiny").video_negatives  # dataset clips
    assert (out / "train" / "metrics.jsonl").is_file()
    # resuming to more steps continues the checkpoint in OUT/train
    assert main([*args, "--preset", "tiny", "--steps", "30", "--out", str(out), "--resume"]) == 0
    last = (out / "train" / "metrics.jsonl").read_text().splitlines()[-1]
    assert json.loads(last)["step"] == 30
