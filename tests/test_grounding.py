"""Grounding: two-hot heads, the mapping function, the temporal-distance predictor."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from founder_gym.common.distributions import TwoHot
from founder_gym.grounding.config import DistanceConfig, MappingConfig
from founder_gym.grounding.config import preset as grounding_preset
from founder_gym.grounding.distance import PairSampler, TemporalDistance
from founder_gym.grounding.mapping import MappingFunction, kl_categorical
from founder_gym.grounding.states import EncodedStates
from founder_gym.grounding.train import distance_diagnostic, fit, mapping_diagnostic
from founder_gym.worldmodel.config import WorldModelConfig

WM = WorldModelConfig(image_size=32, deter=16, stoch=4, classes=4)


def synthetic_states(episodes=8, length=40, seed=0):
    """Encoded states whose deterministic part drifts smoothly within an episode."""
    rng = np.random.default_rng(seed)
    eps = []
    for _ in range(episodes):
        walk = np.cumsum(rng.normal(0, 0.3, (length, WM.deter)), 0) + rng.normal(0, 3, WM.deter)
        logits = torch.from_numpy(rng.normal(0, 1, (length, WM.stoch, WM.classes))).float()
        eps.append({"deter": torch.from_numpy(walk).float(), "probs": logits.softmax(-1)})
    return EncodedStates.from_episodes(eps)


def test_two_hot_round_trip_and_loss_minimum():
    head = TwoHot(21, 0.0, 1.0)
    x = torch.tensor([0.0, 0.33, 0.5, 0.99, 1.0])
    enc = head.encode(x)
    assert enc.shape == (5, 21)
    torch.testing.assert_close(enc.sum(-1), torch.ones(5))
    torch.testing.assert_close(head.mean(enc.clamp_min(1e-9).log()), x, atol=1e-5, rtol=0)
    logits = torch.zeros(5, 21, requires_grad=True)
    head.loss(logits, x).sum().backward()
    assert logits.grad.abs().sum() > 0
    sym = TwoHot(255, -20, 20, symlog_space=True)
    big = torch.tensor([-500.0, 3.0, 1e4])
    torch.testing.assert_close(
        sym.mean(sym.encode(big).clamp_min(1e-12).log()), big, rtol=1e-3, atol=1e-3
    )
    with pytest.raises(ValueError, match="bins"):
        TwoHot(1, 0, 1)


def test_kl_of_identical_distributions_is_zero():
    logp = torch.randn(6, 4, 4).log_softmax(-1)
    assert torch.allclose(kl_categorical(logp, logp), torch.zeros(6))
    other = torch.randn(6, 4, 4).log_softmax(-1)
    assert (kl_categorical(logp, other) > 0).all()


def test_mapping_shapes_and_gradients_reach_only_its_modules():
    config = MappingConfig(units=32, layers=1, ensemble=3)
    q = MappingFunction(12, WM, config)
    e = torch.nn.functional.normalize(torch.randn(5, 12), dim=-1)
    mean, std, logp = q(e)
    assert mean.shape == (5, WM.deter) and (std >= config.min_std).all()
    assert logp.shape == (5, 3, WM.stoch, WM.classes)
    torch.testing.assert_close(logp.exp().sum(-1), torch.ones(5, 3, WM.stoch))
    assert q.goal(e).shape == (5, WM.feat_size) and q.goal(e, sample=True).shape == (
        5,
        WM.feat_size,
    )
    deter = torch.randn(5, WM.deter, requires_grad=True)
    probs = torch.randn(5, WM.stoch, WM.classes).softmax(-1).requires_grad_()
    loss, metrics = q.loss(e, deter, probs)
    loss.backward()
    assert {"deter_nll", "stoch_kl", "recon"} <= set(metrics)
    assert all(p.grad is not None for p in q.parameters())
    # The world-model states are targets: no gradient flows back into them.
    assert deter.grad is None and probs.grad is None
    with pytest.raises(ValueError, match=r"\(N, 12\)"):
        q(torch.randn(5, 7))


def test_mapping_learns_to_ground_embeddings(tmp_path):
    states = synthetic_states()
    proj = torch.randn(WM.feat_size, 24)
    embed = torch.nn.functional.normalize(
        states.features(torch.arange(len(states)), sample=False) @ proj, dim=-1
    )
    config = MappingConfig(units=128, layers=2, ensemble=2, lr=1e-3, batch_size=128)
    torch.manual_seed(0)
    q = MappingFunction(24, WM, config)
    rows = torch.arange(len(states))

    def batch_loss(k):
        pick = rows[torch.from_numpy(np.random.default_rng((0, k)).integers(0, len(rows), 128))]
        return q.loss(embed[pick], states.deter[pick], states.probs[pick].float())

    before = mapping_diagnostic(q, embed, states, rows)
    run = replace(config, steps=300, checkpoint_every=300, log_every=50)
    fit(q, batch_loss, tmp_path / "m", {"kind": "test"}, run, False, "mapping", False)
    after = mapping_diagnostic(q, embed, states, rows)
    assert after["distance_to_true_state"] < 0.5 * before["distance_to_true_state"]
    assert after["closer_to_true_than_random"] > 0.9, after


def test_pair_sampler_targets_and_distance_learning(tmp_path):
    states = synthetic_states()
    config = DistanceConfig(units=128, layers=2, bins=21, seq_len=16, batch_size=128, lr=1e-3)
    sampler = PairSampler(states, np.arange(8), config)
    state, goal, target, positive = sampler.sample(0)
    assert state.shape == goal.shape == (128, states.feat_size)
    assert target[~positive].eq(1).all() and (target[positive] < 1).all()
    assert positive.sum() == 96
    s2, _, t2, _ = sampler.sample(0)
    assert torch.equal(s2, state) and torch.equal(t2, target)  # batch k is fixed by (seed, k)
    torch.manual_seed(0)
    d = TemporalDistance(states.feat_size, config)
    run = replace(config, steps=300, checkpoint_every=300, log_every=50)
    fit(
        d,
        lambda k: d.loss(*sampler.sample(k)[:3]),
        tmp_path / "d",
        {"kind": "t"},
        run,
        False,
        "d",
        False,
    )
    result = distance_diagnostic(d, sampler)
    assert result["spearman_positive_gap"] > 0.6, result
    assert result["mean_pred_negative"] > result["mean_pred_positive"]
    with pytest.raises(ValueError, match="seq_len"):
        PairSampler(states, np.arange(8), DistanceConfig(seq_len=100))


def test_config_validation_and_presets():
    with pytest.raises(ValueError, match="negative_fraction"):
        DistanceConfig(negative_fraction=1.5)
    with pytest.raises(ValueError, match="ensemble"):
        MappingConfig(ensemble=0)
    grounding = grounding_preset("tiny", steps=7)
    m, d = grounding.mapping, grounding.distance
    assert m.steps == d.steps == 7
    assert grounding_preset("small").mapping.ensemble == 5
    with pytest.raises(ValueError, match="unknown grounding preset"):
        grounding_preset("large")


def test_aligned_reward_picks_the_best_cyclic_shift():
    from founder_gym.methods.genrl_connector import aligned_reward

    scores = torch.zeros(1, 3, 4)
    # Imagined step t matches target step (t + 2) mod 4.
    for t in range(3):
        scores[0, t, (t + 2) % 4] = 1.0
    torch.testing.assert_close(aligned_reward(scores), torch.ones(1, 3))
    scores[0, 0, 0] = 0.5  # a lone better match elsewhere does not change the alignment
    torch.testing.assert_close(aligned_reward(scores), torch.ones(1, 3))


def test_genrl_tempd_reward_scores_every_state_against_every_target_step():
    from founder_gym.methods.genrl_connector import aligned_reward, genrl_reward

    torch.manual_seed(0)
    deter, stoch, length = 3, 5, 4
    distance = TemporalDistance(stoch, DistanceConfig(units=16, layers=2, stoch_only=True))
    target = torch.randn(1, length, stoch)
    feat = torch.randn(2, 6, deter + stoch)
    scores = torch.empty(2, 6, length)  # one pair at a time, as the definition reads
    for n in range(2):
        for t in range(6):
            for k in range(length):
                scores[n, t, k] = -distance(feat[n, t, deter:], target[0, k])
    reward = genrl_reward(target, deter, distance)(feat, torch.zeros(2, 1))
    torch.testing.assert_close(reward, aligned_reward(scores))


def test_connector_learns_a_sequence():
    from founder_gym.methods.genrl_connector import Connector

    config = MappingConfig(units=64, layers=1)
    conn = Connector(6, WM, config, length=4)
    target = torch.full((2, 4, WM.stoch, WM.classes), 0.02)
    target[..., 0] = 0.94
    embed = torch.randn(2, 6)
    opt = torch.optim.Adam(conn.parameters(), 3e-3)
    first = float(conn.loss(embed, target)[0].detach())
    for _ in range(150):
        loss, _ = conn.loss(embed, target)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(loss.detach()) < 0.2 * first
    seq = conn.sequence(embed)
    assert seq.shape == (2, 4, WM.stoch * WM.classes)
    assert (seq.reshape(2, 4, WM.stoch, WM.classes)[..., 0] > 0.8).all()


def test_distance_split_first_layer_equals_the_concatenated_input():
    torch.manual_seed(0)
    d = TemporalDistance(12, DistanceConfig(units=16, layers=2))
    state, goal = torch.randn(3, 5, 12), torch.randn(3, 1, 12)
    full = d.net(torch.cat([state, goal.expand_as(state)], -1))
    torch.testing.assert_close(d.logits(state, goal), full)
    with pytest.raises(ValueError, match="12 features, got 12 and 7"):
        d.logits(state, torch.randn(3, 1, 7))
