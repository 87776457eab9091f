"""Reward-consistency metrics against hand-computed values."""

import numpy as np
import pytest

from founder_gym.common.stats import rankdata, spearman
from founder_gym.eval.reward_metrics import (
    kmeans_boundary,
    rank_corr,
    regret_at_k,
    reward_consistency,
)


def test_rank_corr_and_spearman_by_hand():
    v = np.array([1.0, 2.0, 3.0, 4.0])
    p = np.array([2.0, 1.0, 4.0, 3.0])
    # Pearson of these: cov = 0.75, var = 1.25 each -> 0.6.
    assert rank_corr(v, p) == pytest.approx(0.6)
    assert spearman(v, p) == pytest.approx(0.6)
    assert spearman(v, v**3) == pytest.approx(1.0)
    np.testing.assert_allclose(rankdata(np.array([3.0, 1.0, 3.0])), [2.5, 1.0, 2.5])


def test_regret_at_k():
    v = np.array([10.0, 50.0, 30.0])
    p = np.array([0.9, 0.1, 0.5])  # ranks trajectory 0 first, then 2, then 1
    assert regret_at_k(v, p, 1) == 40.0
    assert regret_at_k(v, p, 2) == 20.0
    assert regret_at_k(v, p, 3) == 0.0
    with pytest.raises(ValueError, match="k must be"):
        regret_at_k(v, p, 4)


def test_kmeans_classifier_precision_recall_f1():
    assert kmeans_boundary(np.array([0.0, 1.0, 9.0, 10.0])) == pytest.approx(5.0)
    v = np.array([0.0, 1.0, 2.0, 9.0, 10.0, 11.0])  # good: the last three
    p = np.array([0.0, 0.1, 0.9, 0.8, 1.0, 0.05])  # predicted good: indices 2, 3, 4
    r = reward_consistency(v, p)
    assert r.precision == pytest.approx(2 / 3)  # 3 and 4 right, 2 wrong
    assert r.recall == pytest.approx(2 / 3)  # 5 missed
    assert r.f1 == pytest.approx(2 / 3)
    assert r.regret_at_1 == 1.0  # picks trajectory 4 (10) instead of 5 (11)
    with pytest.raises(ValueError, match="one length"):
        reward_consistency(v, p[:3])


def test_metrics_take_per_trajectory_means_on_both_sides():
    from founder_gym.eval.reward_metrics import step_consistency, trajectory_means

    # ground truth: A short and high, B long and middling, C low; by sums B would be best
    true = [np.full(2, 1.0), np.full(10, 0.5), np.full(4, 0.25)]
    pseudo = [np.full(2, 0.2), np.full(10, 0.3), np.full(4, 0.1)]  # ranks B first
    np.testing.assert_allclose(trajectory_means(true), [1.0, 0.5, 0.25])
    r = step_consistency(true, pseudo)
    assert r.trajectories == 3
    # V = (1, .5, .25), V_hat = (.2, .3, .1): centred (5, -1, -4)/12 and (0, .1, -.1)
    assert r.rank_corr == pytest.approx(0.025 / np.sqrt(42 / 144 * 0.02))
    assert r.regret_at_1 == pytest.approx(0.5)  # picks B (mean .5) over A (mean 1)
    # in mean reward per step: the same steps twice as long give the same metrics
    doubled = step_consistency([np.tile(t, 2) for t in true], [np.tile(p, 2) for p in pseudo])
    assert doubled.as_dict() == pytest.approx(r.as_dict())
    with pytest.raises(ValueError, match="trajectory 1"):
        step_consistency(true, [pseudo[0], pseudo[1][:3], pseudo[2]])
    with pytest.raises(ValueError, match="trajectory 0"):
        trajectory_means([np.array([])])


def test_a_sequence_reward_is_scored_over_the_whole_trajectory():
    """GenRL's reward aligns its 4-step target once per trajectory: a trajectory that
    follows the target (shifted) scores 1 at every step, one that stays in the target's
    first state matches it at 2 of 8 steps, one away from the target scores 0."""
    import torch

    from founder_gym.eval.reward_eval import MethodReward, consistency_table, score_trajectory
    from founder_gym.methods.genrl_connector import genrl_reward

    deter, length, steps = 2, 4, 8
    eye = torch.eye(5)  # stochastic parts: one-hots; the target uses the first 4

    def trajectory(stoch_rows):
        stoch = torch.stack([eye[i] for i in stoch_rows])
        feat = torch.cat([torch.randn(len(stoch), deter), stoch], -1)
        return torch.cat([torch.zeros(1, deter + 5), feat])  # z_0 is not scored

    target = eye[:length][None]  # (1, L, S)
    genrl = MethodReward("genrl", genrl_reward(target, deter), torch.zeros(1, 5))
    follows = score_trajectory(genrl, trajectory([(t + 1) % length for t in range(steps)]))
    stays = score_trajectory(genrl, trajectory([0] * steps))
    away = score_trajectory(genrl, trajectory([4] * steps))
    np.testing.assert_allclose(follows, np.ones(steps), atol=1e-6)
    assert stays.shape == (steps,) and stays.mean() == pytest.approx(2 / steps)
    np.testing.assert_allclose(away, np.zeros(steps), atol=1e-6)

    true = [np.full(steps, 0.9), np.full(steps, 0.5), np.full(steps, 0.1)]
    rows = consistency_table(true, {"genrl": [follows, stays, away]})
    assert rows["genrl"]["title"] == "GenRL"
    assert rows["genrl"]["spearman"] == pytest.approx(1.0)
    assert rows["genrl"]["regret_at_1"] == 0.0
    with pytest.raises(ValueError, match="T >= 1"):
        score_trajectory(genrl, torch.zeros(1, deter + 5))


def test_reward_eval_configs_and_table():
    from founder_gym.common.run_layout import RunLayout
    from founder_gym.eval.policy_rollouts import RolloutConfig
    from founder_gym.eval.reward_eval import RewardEvalConfig, to_markdown

    with pytest.raises(ValueError, match="episodes must be >= 1, got 0"):
        RolloutConfig(episodes=0)
    with pytest.raises(ValueError, match="'bogus'"):
        RewardEvalConfig(methods=("bogus",))
    layout = RunLayout("RUN")
    assert layout.reward_eval("cheetah-run").name == "cheetah-run.json"
    assert layout.reward_eval("cheetah-run", "dataset-episodes").name == (
        "cheetah-run-dataset-episodes.json"
    )
    with pytest.raises(ValueError, match="'sums'"):
        layout.reward_eval("cheetah-run", "sums")
    row = reward_consistency(np.array([0.0, 1.0, 2.0]), np.array([0.0, 2.0, 1.0])).as_dict()
    result = {
        "task": "cheetah-run",
        "prompt": "run",
        "protocol": "p",
        "methods": {"temporal_distance": {"title": "FOUNDER", **row}},
        "skipped": {"genrl": "no connector"},
        "policies": [{"folder": "RUN/behavior/x", "reward": "genrl", "mean_true_reward": 0.5}],
    }
    table = to_markdown(result)
    assert "| FOUNDER | 0.50 | 1.00 |" in table  # Corr, then Regret@1 = 2 - 1
    assert "| GenRL | not scored: no connector |" in table and "| x | genrl | 0.500 |" in table
    assert "undefined" not in table
    result["trajectories"] = [{"true_mean": 0.0}, {"true_mean": 0.0}]
    assert "ground-truth reward per step is 0.000: with no spread" in to_markdown(result)
    result["trajectories"].append({"true_mean": 0.25})
    assert "undefined" not in to_markdown(result)
