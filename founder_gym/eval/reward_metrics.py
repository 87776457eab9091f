"""Reward-consistency metrics (the paper's Table 3 and its appendix "Evaluation Metrics").

All work at the trajectory level: ``returns`` ``V`` are ground-truth returns of ``N`` test
trajectories, ``pseudo`` ``V_hat`` the returns (or mean step rewards) a method's reward
function assigns to the same trajectories.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from founder_gym.common.stats import spearman


def _check(returns: np.ndarray, pseudo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v, p = np.asarray(returns, np.float64), np.asarray(pseudo, np.float64)
    if v.shape != p.shape or v.ndim != 1 or len(v) < 2:
        raise ValueError(f"need two 1-d arrays of one length >= 2, got {v.shape} and {p.shape}")
    return v, p


def rank_corr(returns: np.ndarray, pseudo: np.ndarray) -> float:
    """The paper's RankCorr: ``Cov(V, V_hat) / (sigma(V) sigma(V_hat))``."""
    v, p = _check(returns, pseudo)
    denom = v.std() * p.std()
    return float(((v - v.mean()) * (p - p.mean())).mean() / denom) if denom > 0 else float("nan")


def regret_at_k(returns: np.ndarray, pseudo: np.ndarray, k: int = 1) -> float:
    """``max_i V_i - max_{j in top-k by V_hat} V_j``."""
    v, p = _check(returns, pseudo)
    if not 1 <= k <= len(v):
        raise ValueError(f"k must be in 1..{len(v)}, got {k}")
    top = np.argsort(-p, kind="stable")[:k]
    return float(v.max() - v[top].max())


def kmeans_boundary(values: np.ndarray, iterations: int = 100) -> float:
    """1-d K-means with K = 2 (initialised at the min and max); the decision boundary is
    the mean of the two centroids."""
    x = np.asarray(values, np.float64)
    low, high = x.min(), x.max()
    for _ in range(iterations):
        boundary = (low + high) / 2
        upper = x > boundary
        if upper.all() or not upper.any():
            break
        new_low, new_high = x[~upper].mean(), x[upper].mean()
        if new_low == low and new_high == high:
            break
        low, high = new_low, new_high
    return float((low + high) / 2)


@dataclass
class RewardConsistency:
    """Trajectory-level agreement of a reward function with the ground truth."""

    trajectories: int
    rank_corr: float
    spearman: float
    regret_at_1: float
    precision: float
    recall: float
    f1: float

    def as_dict(self) -> dict:
        return asdict(self)


def reward_consistency(returns: np.ndarray, pseudo: np.ndarray) -> RewardConsistency:
    """Every metric of the table: trajectories are labelled good by K-means on ``returns``
    and predicted good by K-means on ``pseudo``."""
    v, p = _check(returns, pseudo)
    truth = v > kmeans_boundary(v)
    predicted = p > kmeans_boundary(p)
    tp = int((truth & predicted).sum())
    precision = tp / max(int(predicted.sum()), 1)
    recall = tp / max(int(truth.sum()), 1)
    f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return RewardConsistency(
        trajectories=len(v),
        rank_corr=rank_corr(v, p),
        spearman=spearman(v, p),
        regret_at_1=regret_at_k(v, p, 1),
        precision=precision,
        recall=recall,
        f1=f1,
    )
