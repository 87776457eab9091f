"""Does the temporal distance see the task's event or the episode it happened in?

Goals are real posterior states at the steps where a task's ground-truth reward pays (a cow
eaten, a light switched on), from the dataset's best episodes for the task. For each goal
the script scores ``-D(z_t, goal)`` of four kinds of states and prints their means:

- ``near``: the same episode within ``--window`` steps of the goal;
- ``same episode``: the rest of that episode;
- ``rewarded elsewhere``: rewarded steps of the other chosen episodes (the same event in
  another episode; in Crafter another generated world);
- ``other episodes``: every step of those other episodes.

If ``rewarded elsewhere`` is as low as ``other episodes``, a goal state stands for its own
episode, not for the event, and no single goal state can pay the task across episodes.

Usage::

    OMP_NUM_THREADS=1 python experiments/goal_locality.py --run runs/study/crafter/run \
        --task crafter-hunt-cow --out results/crafter/diagnostics/goal_locality_hunt-cow.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from oracle_goal import grounded_reward, posterior_features

from founder_gym.eval.reward_eval import MethodReward, score_trajectory
from founder_gym.tasks import get_task

KINDS = ("near", "same episode", "rewarded elsewhere", "other episodes")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", required=True, help="a pretrained FOUNDER run")
    parser.add_argument("--task", required=True)
    parser.add_argument("--episodes", type=int, default=6, help="best episodes for the task")
    parser.add_argument("--goals", type=int, default=3, help="rewarded goal steps per episode")
    parser.add_argument("--window", type=int, default=8, help="steps around a goal: near")
    parser.add_argument("--out", required=True, help="JSON record")
    args = parser.parse_args()
    torch.set_grad_enabled(False)
    task = get_task(args.task)
    wm, dataset, _, grounded = grounded_reward(args.run, task.prompt)
    key = f"reward/{task.name}"
    rewards = [np.asarray(dataset.privileged(i)[key], np.float64) for i in range(len(dataset))]
    chosen = [int(i) for i in np.argsort([r.sum() for r in rewards])[::-1][: args.episodes]]
    if rewards[chosen[0]].sum() <= 0:
        raise SystemExit(f"no episode of {dataset.root} earns {key}")
    feats = {i: posterior_features(wm, dataset, i) for i in chosen}
    paid = {i: np.flatnonzero(rewards[i] > 0) for i in chosen}
    means: dict[str, list[float]] = {k: [] for k in KINDS}
    for i in chosen:
        picks = paid[i][np.linspace(0, len(paid[i]) - 1, args.goals).astype(int)]
        for step in np.unique(picks):
            method = MethodReward("temporal_distance", grounded.reward, feats[i][step : step + 1])
            own = score_trajectory(method, feats[i])  # rewards of z_1 .. z_T
            offsets = np.abs(np.arange(1, len(feats[i])) - step)
            means["near"].append(float(own[offsets <= args.window].mean()))
            means["same episode"].append(float(own[offsets > args.window].mean()))
            for j in chosen:
                if j == i:
                    continue
                other = score_trajectory(method, feats[j])
                means["other episodes"].append(float(other.mean()))
                hits = paid[j][paid[j] >= 1] - 1  # reward t arrives with z_t
                if len(hits):
                    means["rewarded elsewhere"].append(float(other[hits].mean()))
    record = {
        "run": args.run,
        "task": task.name,
        "episodes": {str(i): float(rewards[i].sum()) for i in chosen},
        "goals": len(means["near"]),
        "mean_minus_d": {k: round(float(np.mean(v)), 3) for k, v in means.items()},
        "std_minus_d": {k: round(float(np.std(v)), 3) for k, v in means.items()},
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record["mean_minus_d"]))


if __name__ == "__main__":
    main()
