"""Behaviour learning: return utilities, actor and critic, and a goal reached on the toy."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from founder_gym.behavior.config import BehaviorConfig
from founder_gym.behavior.config import preset as behavior_preset
from founder_gym.behavior.learner import (
    ImaginationLearner,
    cosine_reward,
    start_states,
    temporal_distance_reward,
)
from founder_gym.behavior.networks import Actor, Critic, Moments, lambda_returns
from founder_gym.behavior.policy import GoalPolicy
from founder_gym.behavior.train import fixed_goal, load_behavior, train_behavior
from founder_gym.common.actions import ActionSpec
from founder_gym.grounding.config import preset as grounding_preset
from founder_gym.grounding.train import load_distance, load_states, train_distance
from founder_gym.worldmodel import preset
from founder_gym.worldmodel.checkpoint import load_world_model
from founder_gym.worldmodel.encode import encode_dataset
from founder_gym.worldmodel.trainer import train_world_model
from tests.toy_data import SquareWorld, write_square_dataset

SIZE = 32
# one action space of each kind (3 model-form entries for the integer ones)
KINDS = {
    False: ActionSpec("box", (3,)),
    True: ActionSpec("discrete", (3,)),
    "multi": ActionSpec("multi_discrete", (2, 1)),
}


def test_lambda_returns_by_hand():
    rewards = torch.tensor([[1.0, 2.0]])
    values = torch.tensor([[0.0, 10.0, 20.0]])
    discounts = torch.full((1, 2), 0.5)
    ret = lambda_returns(rewards, values, discounts, lam=0.5)
    last = 2.0 + 0.5 * 20.0  # = 12
    first = 1.0 + 0.5 * (0.5 * 10.0 + 0.5 * last)  # = 6.5
    torch.testing.assert_close(ret, torch.tensor([[first, last]]))


def test_moments_and_critic_start_at_zero():
    m = Moments(0.99)
    m.update(torch.linspace(0, 100, 101))
    assert m.scale() == pytest.approx(90.0)
    m2 = Moments(0.99)
    m2.update(torch.zeros(10))
    assert m2.scale() == 1.0  # never scales returns up
    critic = Critic(6, BehaviorConfig(critic_bins=41))
    assert torch.allclose(critic(torch.randn(4, 6)), torch.zeros(4), atol=1e-5)


@pytest.mark.parametrize("discrete", list(KINDS))
def test_actor_samples(discrete):
    actor = Actor(10, KINDS[discrete], BehaviorConfig(units=16))
    action, logp, ent = actor(torch.randn(7, 10))
    assert action.shape == (7, 3) and logp.shape == ent.shape == (7,)
    if discrete:
        slots = len(KINDS[discrete].nvec)
        assert torch.allclose(action.detach().sum(-1), torch.full((7,), float(slots)))
    else:
        assert action.abs().max() <= 1
    det, _, _ = actor(torch.ones(2, 10), deterministic=True)
    torch.testing.assert_close(det, actor(torch.ones(2, 10), deterministic=True)[0])


@pytest.mark.parametrize("discrete", list(KINDS))
def test_actor_samples_from_a_generator_keep_their_gradients(discrete):
    actor = Actor(10, KINDS[discrete], BehaviorConfig(units=16))
    x = torch.randn(64, 10)
    torch.manual_seed(1)
    a1, logp, _ = actor(x, generator=torch.Generator().manual_seed(5))
    torch.rand(100)  # the global RNG moves on: the generator's samples do not follow
    a2, _, _ = actor(x, generator=torch.Generator().manual_seed(5))
    torch.testing.assert_close(a1, a2, rtol=0, atol=0)
    a3, _, _ = actor(x, generator=torch.Generator().manual_seed(6))
    assert not torch.equal(a1, a3)
    # reparameterised (continuous) or straight-through (discrete) gradients reach the actor
    (a1.pow(2).sum() + logp.sum()).backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in actor.parameters())


POLICY_EPISODES, POLICY_STEPS, POLICY_GOAL_EVERY = 4, 5, 2


def _untrained_policy_parts(discrete):
    """A tiny untrained world model and actor, and a goal function that samples goals."""
    from founder_gym.worldmodel import WorldModel

    torch.manual_seed(0)
    actions = KINDS[discrete] if discrete else ActionSpec("box", (2,))
    wm = WorldModel(preset("tiny", image_size=SIZE).model, actions.dim, actions=actions)
    feat = wm.config.feat_size
    actor = Actor(2 * feat, actions, behavior_preset("tiny"))

    def goal_fn(n, generator):
        return torch.randn(n, feat, generator=generator)

    return wm, actor, goal_fn


def _rollout(policy, frames, disturb, deterministic=False):
    """Actions and policy states of ``act`` on each ``(N, S, S, 3)`` frame; ``disturb()``
    runs before each step (it consumes torch's global RNG)."""
    state, start = None, np.ones(POLICY_EPISODES, bool)
    actions, states = [], []
    for frame in frames:
        disturb()
        action, state = policy.act(frame, state, start, deterministic=deterministic)
        start = np.zeros(POLICY_EPISODES, bool)
        actions.append(action)
        states.append(state)
    return actions, states


@pytest.mark.parametrize("discrete", list(KINDS))
def test_stochastic_policy_rollouts_follow_the_seed_not_the_global_rng(discrete):
    wm, actor, goal_fn = _untrained_policy_parts(discrete)
    rng = np.random.default_rng(0)
    shape = (POLICY_STEPS, POLICY_EPISODES, SIZE, SIZE, 3)
    frames = rng.integers(0, 256, shape, dtype=np.uint8)

    def policy(seed):
        return GoalPolicy(wm, actor, goal_fn, POLICY_GOAL_EVERY, seed=seed)

    def reseed():
        torch.manual_seed(123)

    def consume():
        torch.rand(1000)

    actions1, states1 = _rollout(policy(7), frames, reseed)
    actions2, states2 = _rollout(policy(7), frames, consume)
    for a1, a2 in zip(actions1, actions2, strict=True):
        np.testing.assert_array_equal(a1, a2)
    for s1, s2 in zip(states1, states2, strict=True):
        for x1, x2 in zip(s1, s2, strict=True):
            np.testing.assert_array_equal(x1, x2)

    actions3, states3 = _rollout(policy(8), frames, reseed)
    assert any(not np.array_equal(a1, a3) for a1, a3 in zip(actions1, actions3, strict=True))
    assert any(
        not np.array_equal(s1[1], s3[1]) for s1, s3 in zip(states1, states3, strict=True)
    )  # the posterior samples differ too


@pytest.mark.parametrize("discrete", list(KINDS))
def test_deterministic_policy_acts_on_modes_without_any_generator(discrete):
    from founder_gym.worldmodel.rssm import State

    wm, actor, goal_fn = _untrained_policy_parts(discrete)
    frames = np.random.default_rng(1).integers(
        0, 256, (POLICY_STEPS, POLICY_EPISODES, SIZE, SIZE, 3), dtype=np.uint8
    )
    policy = GoalPolicy(wm, actor, goal_fn, POLICY_GOAL_EVERY, seed=3)
    actions, states = _rollout(policy, frames, lambda: torch.rand(10), deterministic=True)
    # Each step again from the previous state, by hand, with no generator anywhere.
    c = wm.config
    prev = (
        np.zeros((POLICY_EPISODES, c.deter), np.float32),
        np.zeros((POLICY_EPISODES, c.stoch_size), np.float32),
        np.zeros((POLICY_EPISODES, wm.action_dim), np.float32),
    )
    with torch.no_grad():
        for t, (frame, action, state) in enumerate(zip(frames, actions, states, strict=True)):
            first = torch.full((POLICY_EPISODES,), t == 0)
            post, _ = wm.rssm.obs_step(
                State(
                    torch.from_numpy(prev[0]),
                    torch.from_numpy(prev[1]),
                    torch.zeros(POLICY_EPISODES, c.stoch, c.classes),
                ),
                torch.from_numpy(prev[2]),
                wm.embed(torch.from_numpy(frame)[:, None])[:, 0],
                first,
                sample=False,
            )
            goal = torch.from_numpy(state[4])
            expected, _, _ = actor(torch.cat([post.feat, goal], -1), deterministic=True)
            np.testing.assert_array_equal(state[0], post.deter.numpy())
            np.testing.assert_array_equal(state[1], post.stoch.numpy())
            if discrete:
                # the env's integers: (N,) for Discrete, (N, K) for MultiDiscrete
                assert action.dtype == np.int64
                assert action.shape == (POLICY_EPISODES, *actor.actions.raw_shape)
                np.testing.assert_array_equal(action, actor.actions.from_model(expected.numpy()))
                np.testing.assert_array_equal(state[2], actor.actions.to_model(action))
            else:
                np.testing.assert_array_equal(action, expected.numpy())
            prev = state[:3]


def test_config_errors():
    with pytest.raises(ValueError, match="'l2'"):
        BehaviorConfig(reward="l2")
    with pytest.raises(ValueError, match="gamma"):
        BehaviorConfig(gamma=1.5)
    with pytest.raises(ValueError, match="unknown behaviour preset"):
        behavior_preset("xl")
    with pytest.raises(ValueError, match="distance predictor"):
        temporal_distance_reward(None)


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("beh")
    data = write_square_dataset(root / "square-v0", size=SIZE)
    p = preset("tiny", image_size=SIZE)
    torch.manual_seed(0)
    train_world_model(data, root / "run", p.model, p.train, progress=False, evaluate_at_end=False)
    encode_dataset(root / "run", data, progress=False)
    # The square's episodes are shorter than the tiny preset's T (48, for reach episodes).
    distance = replace(grounding_preset("tiny").distance, seq_len=16)
    train_distance(root / "run", distance, progress=False)
    return root / "run"


def _corner_goal(run):
    """Features of the encoded states where the square sits in the top-left corner."""
    from founder_gym.data.dataset import OfflineDataset

    states, dataset, _ = load_states(run)
    pos = np.concatenate(
        [OfflineDataset(dataset.root).privileged(i)["state"] for i in range(len(dataset))]
    )
    near = torch.from_numpy(np.linalg.norm(pos, axis=1) < 2.0)
    rows = torch.nonzero(near)[:, 0]
    return states.features(rows, sample=False).mean(0, keepdim=True), states


def _final_distance(policy, episodes=6, steps=25, seed=0):
    world = SquareWorld(episodes, seed)
    state, start = None, np.ones(episodes, bool)
    for _ in range(steps):
        if policy is None:
            action = world.rng.uniform(-1, 1, (episodes, 2))
        else:
            action, state = policy.act(world.images(), state, start, deterministic=True)
            start = np.zeros(episodes, bool)
        world.step(action)
    return float(np.linalg.norm(world.pos, axis=1).mean())


def test_temporal_distance_policy_reaches_the_goal(toy_run, tmp_path):
    goal, states = _corner_goal(toy_run)
    wm = load_world_model(toy_run)
    distance = load_distance(toy_run)
    # The reward ranks states nearer the goal higher.
    from founder_gym.data.dataset import OfflineDataset

    data = OfflineDataset(load_states(toy_run)[1].root)
    pos = np.concatenate([data.privileged(i)["state"] for i in range(len(data))])
    near = torch.from_numpy(np.linalg.norm(pos, axis=1) < 3)
    far = torch.from_numpy(np.linalg.norm(pos, axis=1) > 20)
    feats = states.features(torch.arange(len(states)), sample=False)
    reward = -distance(feats, goal.expand_as(feats))
    assert reward[near].mean() > reward[far].mean() + 0.1

    config = behavior_preset("tiny")
    learner, metrics = train_behavior(
        tmp_path / "policy",
        wm,
        states,
        fixed_goal(goal),
        temporal_distance_reward(distance),
        config,
        {"reward": "temporal_distance"},
        {"goal": goal},
        progress=False,
    )
    assert np.isfinite(metrics["actor_loss"])
    # the untrained actor's step is logged: the baseline of the health check's trend
    logged = [json.loads(x)["step"] for x in (tmp_path / "policy" / "metrics.jsonl").open()]
    assert logged[:2] == [1, config.log_every] and logged[-1] == config.steps
    policy = GoalPolicy(wm, learner.actor, fixed_goal(goal), config.goal_every)
    reached = _final_distance(policy)
    random = _final_distance(None)
    assert reached < 0.5 * random, (reached, random)

    loaded, _, goals = load_behavior(tmp_path / "policy", states.feat_size, 2)
    again = GoalPolicy(wm, loaded.actor, fixed_goal(goals["goal"]), config.goal_every)
    images = SquareWorld(3, 1).images()
    a1, _ = policy.act(images, deterministic=True)
    a2, _ = again.act(images, deterministic=True)
    np.testing.assert_allclose(a1, a2)


def test_squashed_entropy_penalises_saturated_actions():
    config = BehaviorConfig(units=16, squash_entropy=True)
    actor = Actor(10, KINDS[False], config)
    x = torch.zeros(4096, 10)
    entropies = {}
    for shift in (0.0, 4.0):  # the pre-tanh mean, the std left as it is
        with torch.no_grad():
            actor.net[-1].bias[:3] = shift
        _, logp, ent = actor(x, generator=torch.Generator().manual_seed(0))
        torch.testing.assert_close(ent, -logp)
        entropies[shift] = float(ent.detach().mean())
    # a mean near the bound squeezes the actions against it: far less entropy
    assert entropies[4.0] < entropies[0.0] - 3.0, entropies
    closed = Actor(10, KINDS[False], replace(config, squash_entropy=False))
    closed.load_state_dict(actor.state_dict())
    _, _, gaussian = closed(x)
    with torch.no_grad():
        closed.net[-1].bias[:3] = 0.0
    torch.testing.assert_close(gaussian, closed(x)[2])  # blind to where the mean is


def test_reset_fraction_starts_imagination_near_episode_starts(toy_run, tmp_path):
    goal, states = _corner_goal(toy_run)
    wm = load_world_model(toy_run)
    seen: dict[float, list[torch.Tensor]] = {}

    def recorder(fraction):
        def row_goals(rows, generator):
            seen.setdefault(fraction, []).append(rows.clone())
            return goal.expand(len(rows), -1)

        return row_goals

    for fraction in (0.0, 0.5):
        config = replace(
            behavior_preset("tiny"), steps=3, batch_size=32, reset_fraction=fraction, reset_window=2
        )
        train_behavior(
            tmp_path / f"policy-{fraction}",
            wm,
            states,
            None,
            cosine_reward,
            config,
            {"reward": "cosine"},
            {"goal": goal},
            progress=False,
            row_goals=recorder(fraction),
        )
    early = {f: float((states.step[torch.cat(r[1:])] < 2).float().mean()) for f, r in seen.items()}
    assert early[0.5] >= 0.5 and early[0.0] < 0.25, early
    with pytest.raises(ValueError, match="reset_fraction"):
        BehaviorConfig(reset_fraction=1.5)


def test_cosine_reward_and_start_states():
    probs = torch.full((4, 2, 3), 1 / 3)
    s = start_states(torch.zeros(4, 5), probs, torch.Generator().manual_seed(0))
    assert s.stoch.shape == (4, 6) and torch.allclose(
        s.stoch.reshape(4, 2, 3).sum(-1), torch.ones(4, 2)
    )
    feat = torch.randn(2, 3, 8)
    r = cosine_reward(feat, feat[:, 0])
    torch.testing.assert_close(r[:, 0], torch.ones(2))
    learner = ImaginationLearner(8, 2, behavior_preset("tiny"))
    assert sum(p.requires_grad for p in learner.slow_critic.parameters()) == 0


def test_a_behaviour_step_trains_only_the_actor_and_critic():
    from founder_gym.grounding.config import DistanceConfig
    from founder_gym.grounding.distance import TemporalDistance
    from founder_gym.worldmodel import WorldModel

    wm = WorldModel(preset("tiny", image_size=SIZE).model, 2)
    feat = wm.config.feat_size
    distance = TemporalDistance(feat, DistanceConfig(units=16, layers=1, bins=11))
    frozen = {n: p.clone() for n, p in [*wm.named_parameters(), *distance.named_parameters()]}
    learner = ImaginationLearner(feat, 2, behavior_preset("tiny"))
    actor0 = [p.clone() for p in learner.actor.parameters()]
    critic0 = [p.clone() for p in learner.critic.parameters()]
    c = wm.config
    start = start_states(
        torch.zeros(8, c.deter), torch.full((8, c.stoch, c.classes), 1 / c.classes)
    )
    reward = temporal_distance_reward(distance)
    from founder_gym.behavior.learner import freeze

    freeze(wm)
    learner.train_step(wm, start, torch.randn(8, feat), reward)
    learner.train_step(wm, start, torch.randn(8, feat), reward)
    for name, p in [*wm.named_parameters(), *distance.named_parameters()]:
        assert torch.equal(p, frozen[name]), name
    assert any(
        not torch.equal(a, b) for a, b in zip(actor0, learner.actor.parameters(), strict=True)
    )
    assert any(
        not torch.equal(a, b) for a, b in zip(critic0, learner.critic.parameters(), strict=True)
    )


def _goal_states(lengths=(30, 20, 25), deter=4, stoch=2, classes=3):
    """Encoded states whose ``deter`` holds (episode, step): a goal's row is readable."""
    from founder_gym.grounding.states import EncodedStates

    episodes = []
    for e, n in enumerate(lengths):
        h = torch.zeros(n, deter)
        h[:, 0], h[:, 1] = float(e), torch.arange(n).float()
        probs = torch.softmax(torch.randn(n, stoch, classes), -1)
        episodes.append({"deter": h, "probs": probs})
    return EncodedStates.from_episodes(episodes)


def test_dataset_goals_come_from_the_future_other_episodes_and_the_mapping():
    from founder_gym.behavior.config import UniversalConfig
    from founder_gym.behavior.goals import DatasetGoals

    states = _goal_states()
    gen = torch.Generator().manual_seed(0)
    rows = torch.arange(len(states))
    future = DatasetGoals(states, UniversalConfig(1.0, 0.0, 0.0, max_future=5))(rows, gen)
    ep, step = states.episode[rows].float(), states.step[rows].float()
    assert torch.equal(future[:, 0], ep)  # same episode
    ahead = future[:, 1] - step
    last = torch.from_numpy(states.lengths)[states.episode[rows]] - 1
    assert ((ahead >= 1) & (ahead <= 5) | (step == last.float())).all()
    assert (future[:, 1] <= last.float()).all()  # never past the episode's end
    assert future.shape == (len(states), states.feat_size)
    other = DatasetGoals(states, UniversalConfig(0.0, 1.0, 0.0))(rows, gen)
    assert (other[:, 0] != ep).all()

    class Mapping:  # Q(e) as a fixed marker goal per embedding
        def goal(self, embed, sample=False, generator=None):
            return embed[:, :1].expand(-1, states.feat_size) * 0 - 7.0

    embed = torch.randn(len(states), 8)
    mixed = DatasetGoals(states, UniversalConfig(0.4, 0.3, 0.3), False, embed, Mapping(), 8)
    goals = mixed(rows, gen)
    share = (goals[:, 0] == -7.0).float().mean()
    assert 0.15 < share < 0.45, share
    with pytest.raises(ValueError, match="sum to 1"):
        UniversalConfig(0.5, 0.5, 0.5)
    with pytest.raises(ValueError, match="clip embeddings and the mapping"):
        DatasetGoals(states, UniversalConfig())
    with pytest.raises(ValueError, match="pair row for row"):
        DatasetGoals(states, UniversalConfig(), False, embed[:5], Mapping())


def test_a_universal_policy_takes_a_new_goal_when_an_envs_prompt_changes():
    from founder_gym.behavior.policy import GoalRequest

    wm, actor, _ = _untrained_policy_parts(False)
    feat = wm.config.feat_size
    fns = {k: (lambda n, g, k=k: torch.full((n, feat), float(k))) for k in (1, 2, 3)}
    policy = GoalPolicy(wm, actor, None, goal_every=100, seed=0)
    frames = np.zeros((POLICY_EPISODES, SIZE, SIZE, 3), np.uint8)
    keys = np.array([1, 1, 2, 2])
    _, state = policy.act(frames, goals=GoalRequest(keys, fns))
    assert (state[4][:, 0] == keys).all()
    keys = np.array([1, 3, 2, 2])  # env 1 is told another prompt mid-episode
    _, state = policy.act(frames, state, np.zeros(4, bool), goals=GoalRequest(keys, fns))
    assert (state[4][:, 0] == keys).all() and (state[5] == keys).all()
    with pytest.raises(ValueError, match="GoalRequest"):
        policy.act(frames)


def test_a_universal_policy_reselects_sampled_goals_every_goal_every_steps():
    from founder_gym.behavior.policy import GoalRequest

    wm, actor, _ = _untrained_policy_parts(False)
    feat = wm.config.feat_size

    def sample(n, generator):
        return torch.randn(n, feat, generator=generator)

    request = GoalRequest(np.array([4, 4]), {4: sample})
    policy = GoalPolicy(wm, actor, None, goal_every=8, seed=0)
    frames = np.zeros((2, SIZE, SIZE, 3), np.uint8)
    state, goals = None, []
    for t in range(17):
        _, state = policy.act(frames, state, np.array([t == 0] * 2), goals=request)
        goals.append(state[4].copy())
    changed = [t for t in range(1, 17) if not np.array_equal(goals[t], goals[t - 1])]
    assert changed == [8, 16]
