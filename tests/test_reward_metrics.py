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
