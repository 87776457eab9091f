"""Actions of every kind: Box, Discrete and MultiDiscrete, from the env through the dataset
to the models and back to the env, stored exactly (integers as integers)."""

from __future__ import annotations

import json

import gymnasium as gym
import minari
import numpy as np
import pytest
import torch

from founder_gym.behavior.config import BehaviorConfig, for_domain
from founder_gym.behavior.learner import ImaginationLearner
from founder_gym.behavior.networks import Actor
from founder_gym.common.actions import ActionSpec
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.episode import Episode
from founder_gym.data.policies import CorrelatedRandomPolicy
from founder_gym.data.storage import DatasetError, DatasetWriter

SPACES = {
    "box": gym.spaces.Box(-1.0, 1.0, (2,), np.float32),
    "discrete": gym.spaces.Discrete(5),
    "multi_discrete": gym.spaces.MultiDiscrete([3, 4]),
    "shifted": gym.spaces.MultiDiscrete([4, 3], start=[1, -1]),
}


def raw_actions(space: gym.Space, n: int, seed: int = 0) -> np.ndarray:
    space.seed(seed)
    return np.stack([np.asarray(space.sample()) for _ in range(n)])


def episode(actions: np.ndarray, size: int = 8) -> Episode:
    n = len(actions)
    rng = np.random.default_rng(n)
    return Episode(
        images=rng.integers(0, 256, (n + 1, size, size, 3), dtype=np.uint8),
        actions=actions,
        terminated=False,
        states=np.zeros((n + 1, 2), np.float32),
        source={"policy": "random", "task": "reach-center"},
    )


@pytest.mark.parametrize("kind", sorted(SPACES))
def test_dataset_round_trips_actions_exactly(tmp_path, kind, monkeypatch):
    space = SPACES[kind]
    written = [raw_actions(space, n, seed=n) for n in (6, 9)]
    root = tmp_path / f"{kind}-v0"
    writer = DatasetWriter.open(root, "reach", 8, space)
    for actions in written:
        writer.write(episode(actions))
    data = OfflineDataset(root)
    assert data.action_space == space
    spec = ActionSpec.from_space(space)
    assert data.action_spec == spec and data.action_dim == spec.dim
    stored = json.loads(json.loads((root / "data" / "metadata.json").read_text())["action_space"])
    assert stored["type"] == type(space).__name__
    if spec.discrete:
        assert stored["dtype"] == "int64" and stored["start"] == space.start.tolist()
    for i, actions in enumerate(written):
        raw = data.actions(i)
        if spec.discrete:
            assert raw.dtype == np.int64
            np.testing.assert_array_equal(raw, actions)
        else:
            np.testing.assert_allclose(raw, actions)
        assert raw.shape == (len(actions), *spec.raw_shape)
        steps = data.steps(i)["action"]
        assert steps.shape == (len(actions) + 1, spec.dim) and steps.dtype == np.float32
        assert not steps[0].any()  # no action led to the first step
        back = spec.from_model(steps[1:])
        np.testing.assert_allclose(back, actions)  # model form -> the env's own actions
        if spec.discrete:  # one hot per slot
            assert (steps[1:].sum(-1) == len(spec.nvec)).all()
    # Minari reads the same integers
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    loaded = next(iter(minari.load_dataset(root.name).iterate_episodes()))
    np.testing.assert_allclose(np.asarray(loaded.actions)[: len(written[0])], written[0])


def test_one_hot_layout_of_multi_discrete():
    spec = ActionSpec.from_space(gym.spaces.MultiDiscrete([3, 2], start=[-1, 5]))
    model = spec.to_model(np.array([[-1, 6], [1, 5]]))
    np.testing.assert_array_equal(model, [[1, 0, 0, 0, 1], [0, 0, 1, 1, 0]])
    np.testing.assert_array_equal(spec.from_model(model), [[-1, 6], [1, 5]])
    assert ActionSpec.from_dict(spec.to_dict()) == spec
    assert spec.space() == gym.spaces.MultiDiscrete([3, 2], start=[-1, 5])


@pytest.mark.parametrize(
    ("space", "bad", "message"),
    [
        (gym.spaces.Discrete(5), np.array([0, 5, 1]), "value 5 at row 1"),
        (gym.spaces.Discrete(5), np.array([0.0, 2.5]), "must be integers"),
        (gym.spaces.MultiDiscrete([3, 3]), np.array([[0, 1], [2, 3]]), "value 3 at row 1, slot 1"),
        (gym.spaces.MultiDiscrete([3, 3]), np.array([[0, -1]]), r"value -1 .* \[0, 3\)"),
        (gym.spaces.MultiDiscrete([3, 3]), np.array([0, 1]), "shape"),
    ],
)
def test_bad_actions_are_refused_naming_the_value(tmp_path, space, bad, message):
    writer = DatasetWriter.open(tmp_path / "d", "reach", 8, space)
    with pytest.raises(DatasetError, match=message):
        writer.write(episode(bad))
    assert writer.metadata["total_episodes"] == 0


def test_unsupported_spaces_and_mismatches_are_refused(tmp_path):
    with pytest.raises(DatasetError, match="MultiBinary"):
        DatasetWriter.open(tmp_path / "mb", "reach", 8, gym.spaces.MultiBinary(3))
    DatasetWriter.open(tmp_path / "md", "reach", 8, SPACES["multi_discrete"])
    with pytest.raises(DatasetError, match="action space"):
        DatasetWriter.open(tmp_path / "md", "reach", 8, gym.spaces.MultiDiscrete([3, 3]))
    data = OfflineDataset(tmp_path / "md")
    with pytest.raises(DatasetError, match=r"multi_discrete\[3, 4\].*discrete\[7\]"):
        data.check_compatible("reach", 8, 7, ActionSpec("discrete", (7,)))
    with pytest.raises(DatasetError, match=r"start \[0, 0\].*start \[1, 0\]"):
        data.check_compatible("reach", 8, 7, ActionSpec("multi_discrete", (3, 4), (1, 0)))


@pytest.mark.parametrize("deterministic", [False, True])
def test_factorised_actor_samples_one_hot_per_slot(deterministic):
    spec = ActionSpec("multi_discrete", (3, 4))
    actor = Actor(6, spec, BehaviorConfig(units=16))
    x = torch.randn(200, 6)
    action, logp, entropy = actor(x, deterministic, torch.Generator().manual_seed(0))
    assert action.shape == (200, 7) and logp.shape == entropy.shape == (200,)
    np.testing.assert_allclose(action[:, :3].sum(-1).detach(), 1.0, atol=1e-6)
    np.testing.assert_allclose(action[:, 3:].sum(-1).detach(), 1.0, atol=1e-6)
    # entropy and log-probability are the sums of the slots' own
    raw = actor.net(x)
    one = Actor(6, ActionSpec("discrete", (3,)), actor.config)
    two = Actor(6, ActionSpec("discrete", (4,)), actor.config)
    _, lp1, e1 = one._act(raw[:, :3], True, None)
    _, lp2, e2 = two._act(raw[:, 3:], True, None)
    torch.testing.assert_close(entropy, e1 + e2)
    if deterministic:
        torch.testing.assert_close(logp, lp1 + lp2)
    # straight-through: the probabilities get the gradient
    (action * torch.arange(7.0)).sum().backward()
    assert actor.net[-1].weight.grad.abs().sum() > 0
    raw_ints = spec.from_model(action.detach().numpy())
    assert raw_ints.dtype == np.int64 and raw_ints.shape == (200, 2)
    if not deterministic:  # every choice of every slot is drawn
        assert set(raw_ints[:, 0]) == {0, 1, 2} and set(raw_ints[:, 1]) == {0, 1, 2, 3}


def test_multi_discrete_learner_trains_by_reinforce():
    """A 2-slot actor in a frozen world model learns to pick the slot values the reward
    pays for (1 for slot 0 = 2 and slot 1 = 0 at a step, else 0)."""
    from founder_gym.worldmodel.config import WorldModelConfig
    from founder_gym.worldmodel.model import WorldModel
    from founder_gym.worldmodel.rssm import State

    torch.manual_seed(0)
    spec = ActionSpec("multi_discrete", (3, 3))
    sizes = {"cnn_depth": 4, "deter": 16, "hidden": 16, "stoch": 4, "classes": 4, "units": 16}
    wm = WorldModel(WorldModelConfig(**sizes, mlp_layers=1, image_size=16), spec.dim, "fp32", spec)
    config = BehaviorConfig(
        units=32, horizon=3, batch_size=32, actor_lr=3e-3, critic_lr=3e-3, critic_bins=21
    )
    learner = ImaginationLearner(wm.config.feat_size, spec, config)
    for p in wm.parameters():
        p.requires_grad_(False)
    start = State(torch.zeros(32, 16), torch.zeros(32, 16), torch.zeros(32, 4, 4))
    goal = torch.zeros(32, wm.config.feat_size)
    taken: list[torch.Tensor] = []
    act_split = learner.actor.act_split

    def recording(*args, **kwargs):
        out = act_split(*args, **kwargs)
        taken.append(out[0].detach())
        return out

    def paid(actions: torch.Tensor) -> torch.Tensor:
        raw = torch.from_numpy(spec.from_model(actions.numpy()))
        return ((raw[..., 0] == 2) & (raw[..., 1] == 0)).float()

    def reward_fn(feat, goal):  # (N, H): what each imagined step's action earned
        pay = torch.stack([paid(a) for a in taken], 1)
        taken.clear()
        return pay

    learner.actor.act_split = recording
    hits = [float(learner.train_step(wm, start, goal, reward_fn)["reward"]) for _ in range(120)]
    assert np.mean(hits[:5]) < 0.3 and np.mean(hits[-5:]) > 0.8, (hits[:5], hits[-5:])


def test_random_policy_of_multi_discrete_repeats_slots():
    space = gym.spaces.MultiDiscrete([3, 5], start=[0, 2])
    policy = CorrelatedRandomPolicy(space, 0.8, 0.6, seed=0)
    actions = np.stack([policy() for _ in range(400)])
    assert actions.dtype == np.int64 and all(space.contains(a) for a in actions)
    repeats = (actions[1:] == actions[:-1]).mean(0)
    assert (repeats > 0.75).all(), repeats  # 0.8 + 0.2 / n of a uniform draw


def test_goal_sampling_is_on_for_minecraft_like_domains_unless_set():
    default = BehaviorConfig()
    assert for_domain(default, "crafter").goal_sample is True
    assert for_domain(default, "minedojo").goal_sample is True
    assert for_domain(default, "cheetah").goal_sample is False
    assert for_domain(BehaviorConfig(goal_sample=False), "minedojo").goal_sample is False
    assert for_domain(BehaviorConfig(goal_sample=True), "reach").goal_sample is True
    with pytest.raises(ValueError, match="goal_sample"):
        BehaviorConfig(goal_sample="yes")


def test_integer_actions_get_ppo_experts_and_boxes_sac(tmp_path):
    from founder_gym.data.collect import collect
    from founder_gym.data.experts import sb3_algorithm
    from founder_gym.data.recipes import Part

    assert sb3_algorithm(SPACES["discrete"])[0] == "ppo"
    assert sb3_algorithm(SPACES["multi_discrete"])[0] == "ppo"
    assert sb3_algorithm(SPACES["box"])[0] == "sac"
    with pytest.raises(TypeError, match="MultiBinary"):
        sb3_algorithm(gym.spaces.MultiBinary(2))
    # an explore part on multi-discrete reach trains PPO and records its integers
    out = tmp_path / "explore-v0"
    env = {"actions": "multi_discrete", "image_size": 16}
    collect(
        "reach",
        [Part("explore", "reach-center", 300)],
        out,
        image_size=16,
        progress=False,
        env_kwargs=env,
    )
    record = json.loads((out / "experts" / "reach-center-explore.json").read_text())
    assert record["algorithm"] == "ppo"
    data = OfflineDataset(out)
    actions = data.actions(0)
    assert actions.dtype == np.int64 and actions.shape[1:] == (2,)
    assert set(np.unique(actions)) <= {0, 1, 2}


def test_crafter_and_minedojo_agents_sample_goals_by_default():
    from dataclasses import replace

    from founder_gym.agents.founder import Founder
    from founder_gym.agents.stages import preset

    for domain, sampled in (("crafter", True), ("minedojo", True), ("reach", False)):
        agent = Founder(domain, preset="tiny", progress=False, run_dir="unused")
        assert agent.config(64).behavior.goal_sample is sampled, domain
    config = preset("tiny", 64)
    explicit = replace(config, behavior=replace(config.behavior, goal_sample=False))
    agent = Founder("crafter", preset="tiny", progress=False, run_dir="unused", config=explicit)
    assert agent.config(64).behavior.goal_sample is False


def test_a_world_model_refuses_a_dataset_of_other_actions_of_the_same_size():
    from types import SimpleNamespace

    from founder_gym.worldmodel.checkpoint import with_dataset_actions
    from founder_gym.worldmodel.config import WorldModelConfig
    from founder_gym.worldmodel.model import WorldModel

    multi = ActionSpec("multi_discrete", (3, 3))
    wm = WorldModel(WorldModelConfig(cnn_depth=4, image_size=16), 6, "fp32", multi)
    six = SimpleNamespace(root="D", action_spec=ActionSpec("discrete", (6,)))
    with pytest.raises(DatasetError, match=r"discrete\[6\].*multi_discrete\[3, 3\]"):
        with_dataset_actions(wm, six)
    legacy = WorldModel(WorldModelConfig(cnn_depth=4, image_size=16), 6, "fp32")  # no record
    assert with_dataset_actions(legacy, six).actions == six.action_spec
    with pytest.raises(ValueError, match="not the size"):
        WorldModel(WorldModelConfig(cnn_depth=4, image_size=16), 5, "fp32", multi)
