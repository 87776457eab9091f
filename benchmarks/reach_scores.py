"""Measure the random and expert scores of the ``reach`` tasks (the task table's values).

Usage: ``python benchmarks/reach_scores.py [--episodes 1000]``. Prints a table of mean
episode returns of a uniform random policy and of the scripted straight-line expert.
"""

from __future__ import annotations

import argparse

import numpy as np

from founder_gym.envs.reach import TARGETS, ReachEnv


def mean_return(env: ReachEnv, policy: str, episodes: int, seed: int) -> float:
    """Average undiscounted return of ``policy`` (``"random"`` or ``"expert"``)."""
    returns = []
    env.action_space.seed(seed)
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        total, done = 0.0, False
        while not done:
            action = env.expert_action() if policy == "expert" else env.action_space.sample()
            _, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=1000, help="episodes per policy and task")
    args = parser.parse_args()
    print(f"{'task':<20} {'random':>8} {'expert':>8}")
    for target in TARGETS:
        env = ReachEnv(target)
        rnd = mean_return(env, "random", args.episodes, seed=0)
        exp = mean_return(env, "expert", args.episodes, seed=0)
        print(f"reach-{target:<14} {rnd:>8.1f} {exp:>8.1f}")


if __name__ == "__main__":
    main()
