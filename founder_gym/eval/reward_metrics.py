"""Reward-consistency metrics (the paper's Table 3 and its appendix "Evaluation Metrics").

All work at the trajectory level, as the paper's section "Evaluation of the Learned Reward
Function" says: "the ground-truth and pseudo rewards for each timestep are averaged over each
trajectory". ``returns`` ``V`` are the ground-truth per-trajectory means of ``N`` test
trajectories, ``pseudo`` ``V_hat`` the per-trajectory means of the rewards a method's reward
function assigns to the same steps (:func:`trajectory_means` takes per-step rewards to them;
:func:`step_consistency` does both sides at once).

Regret@1 (``max_i V_i - V_{argmax_j V_hat_j}``) is therefore in units of the mean
ground-truth reward per agent step, not of episode returns: with DMC's rewards in [0, 1] per
control step and two control steps per agent step, it lies in [0, 2] (Table 3 has 1.56).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from founder_gym.common.stats import spearman


def _check(returns: np.ndarray, pseudo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v, p = np.asarray(returns, np.float64), np.asarray(pseudo, np.float64)
    if v.shape != p.shape or v.ndim != 1 or len(v) < 2:
        raise ValueError(f"need two 1-d arrays of one length >= 2, got {v.shape} and {p.shape}")
    return v, p


def trajectory_means(steps: Sequence[np.ndarray]) -> np.ndarray:
    """``(N,)`` the mean of each trajectory's per-step rewards (``steps[i]`` is ``(T_i,)``;
    lengths may differ).

    Raises:
        ValueError: an empty, non-1-d or non-finite trajectory (its index in the message).
    """
    means = []
    for i, rewards in enumerate(steps):
        r = np.asarray(rewards, np.float64)
        if r.ndim != 1 or len(r) == 0 or not np.isfinite(r).all():
            raise ValueError(
                f"trajectory {i}: need a non-empty finite 1-d array of step rewards, got "
                f"shape {r.shape}"
            )
        means.append(r.mean())
    return np.array(means)


def rank_corr(returns: np.ndarray, pseudo: np.ndarray) -> float:
    """The paper's RankCorr: ``Cov(V, V_hat) / (sigma(V) sigma(V_hat))``."""
    v, p = _check(returns, pseudo)
    denom = v.std() * p.std()
    return float(((v - v.mean()) * (p - p.mean())).mean() / denom) if denom > 0 else float("nan")


def regret_at_k(returns: np.ndarray, pseudo: np.ndarray, k: int = 1) -> float:
    """``max_i V_i - max_{j in top-k by V_hat} V_j`` (in the units of ``returns``: the
    per-trajectory mean step reward in the paper's protocol). Ties in ``pseudo`` keep the
    earlier trajectory."""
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


def step_consistency(
    true_steps: Sequence[np.ndarray], pseudo_steps: Sequence[np.ndarray]
) -> RewardConsistency:
    """The table's metrics from per-step rewards, the paper's way: the ground-truth
    ``true_steps[i]`` ``(T_i,)`` and a method's ``pseudo_steps[i]`` ``(T_i,)`` of the same
    trajectory are each averaged over the trajectory, then compared across trajectories.

    Raises:
        ValueError: different numbers of trajectories, or a trajectory whose two sides
            differ in length (its index in the message).
    """
    if len(true_steps) != len(pseudo_steps):
        raise ValueError(
            f"{len(true_steps)} ground-truth trajectories, {len(pseudo_steps)} pseudo ones"
        )
    for i, (t, p) in enumerate(zip(true_steps, pseudo_steps, strict=True)):
        if np.shape(t) != np.shape(p):
            raise ValueError(
                f"trajectory {i}: {np.shape(t)} ground-truth rewards, {np.shape(p)} pseudo ones"
            )
    return reward_consistency(trajectory_means(true_steps), trajectory_means(pseudo_steps))
