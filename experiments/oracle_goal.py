"""Is a FOUNDER miss the goal's or the distance's? The reward ``-D(z_t, z_g)`` scored on the
dataset's episodes with the prompt's goal ``z_g = Q(e_g)`` and with oracle goals.

The oracle goals are real posterior states of the dataset's best episodes for the task (by
its privileged ground-truth return); the ``Q(clip)`` goals are the mapping's goals for the
same steps' 8-frame clips, embedded by the VLM (the grounding without the text and its
aligner). For each goal the script gives the Pearson correlation,
over the chosen dataset episodes, between the per-episode mean of ``-D(z_t, goal)`` and the
per-episode mean ground-truth reward (the ``Corr`` of ``reward-eval --dataset-episodes``),
and, per source part of the dataset, the mean ``-D(z_t, Q(e_g))`` beside the mean
ground-truth reward (``by_source``), and the same mean over step bins of each episode
(``by_source_steps``: how far from the reset the reward starts to pay):

- high with an oracle goal but low with ``Q(e_g)``: the temporal distance could pay the
  task, and the prompt's grounding is what misses;
- low with every oracle goal too: no single goal state makes ``-D`` pay the task;
- high with ``Q(clip)`` but low with ``Q(e_g)``: the text side (prompt embedding and
  aligner) misses, not the mapping.

Usage::

    python experiments/oracle_goal.py --run runs/study/cheetah/run --task cheetah-run \
        --out results/issue19/session14/oracle_goal_cheetah-run.json
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
import torch

from founder_gym.agents import Founder
from founder_gym.common.run_layout import RunLayout
from founder_gym.data.dataset import OfflineDataset
from founder_gym.eval.reward_eval import MethodReward, method_rewards, score_trajectory
from founder_gym.eval.reward_metrics import step_consistency
from founder_gym.grounding.states import state_features
from founder_gym.grounding.train import load_mapping
from founder_gym.tasks import get_task, normalized_score
from founder_gym.vlm.embed import load_embeddings
from founder_gym.worldmodel.checkpoint import load_world_model, read_run_config
from founder_gym.worldmodel.encode import encode_episodes
from founder_gym.worldmodel.model import WorldModel

# step bins of the per-source reward profile along an episode (``by_source_steps``)
STEP_BINS = (0, 16, 32, 64, 96, 10_000)


def posterior_features(wm: WorldModel, dataset: OfflineDataset, episode: int) -> torch.Tensor:
    """``(T + 1, F)`` posterior state features of one dataset episode (modes, no samples)."""
    states = encode_episodes(wm, dataset, [episode])[0]
    return state_features(states["deter"], states["probs"].float(), sample=False)


def grounded_reward(
    run: str, prompt: str
) -> tuple[WorldModel, OfflineDataset, Founder, MethodReward]:
    """A pretrained FOUNDER run's world model, its dataset, the agent over the run, and the
    temporal-distance reward toward ``prompt``'s goal ``Q(e_g)``."""
    wm_root = RunLayout(run).wm.root
    wm = load_world_model(wm_root)
    dataset = OfflineDataset(read_run_config(wm_root)["dataset"]["root"])
    agent = Founder(dataset.domain, run_dir=run)
    (grounded,), skipped = method_rewards(
        run,
        {"founder": wm},
        agent.goal_embedding(prompt),
        agent.vlm.identity,
        agent.config(wm.config.image_size).behavior,
        ["temporal_distance"],
    )
    if skipped:
        raise SystemExit(f"{run}: FOUNDER's reward is not trained: {skipped}")
    return wm, dataset, agent, grounded


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", required=True, help="a pretrained FOUNDER run")
    parser.add_argument("--task", required=True)
    parser.add_argument("--prompt", help="default: the task's")
    parser.add_argument("--every", type=int, default=4, help="score every n-th episode")
    parser.add_argument("--best", type=int, default=3, help="oracle episodes (best returns)")
    parser.add_argument("--per-episode", type=int, default=4, help="oracle states per episode")
    parser.add_argument("--out", required=True, help="JSON record")
    args = parser.parse_args()
    torch.set_grad_enabled(False)
    layout = RunLayout(args.run)
    task = get_task(args.task).name
    prompt = args.prompt or get_task(task).prompt
    wm, dataset, agent, grounded = grounded_reward(args.run, prompt)
    episodes = list(range(args.every - 1, len(dataset), args.every))
    key = f"reward/{task}"
    returns = [float(np.sum(dataset.privileged(i)[key])) for i in range(len(dataset))]
    best = np.argsort(returns)[::-1][: args.best]
    mapping = load_mapping(layout.wm.root, agent.vlm.identity)
    clips = load_embeddings(dataset.root, agent.vlm.identity)
    goals: list[tuple[str, str, torch.Tensor]] = [("grounded", "Q(e_g)", grounded.goal)]
    for i in best:
        feats = posterior_features(wm, dataset, int(i))
        steps = np.linspace(len(feats) // 4, len(feats) - 1, args.per_episode).astype(int)
        source = dataset.source(int(i))
        for s in steps:
            name = f"episode {int(i)} ({source.get('policy')}/{source.get('task')}) step {s}"
            goals.append(("oracle state", name, feats[s : s + 1]))
            # the same step's 8-frame clip through the VLM and Q: the grounding without text
            goals.append(("Q(clip)", name, mapping.goal(clips[int(i)][s : s + 1].float())))
    true = [np.asarray(dataset.privileged(i)[key][1:], np.float64) for i in episodes]
    scored = [posterior_features(wm, dataset, i) for i in episodes]  # encoded once
    rows = []
    for kind, name, goal in goals:
        method = MethodReward("temporal_distance", grounded.reward, goal)
        pseudo = [score_trajectory(method, feat) for feat in scored]
        if kind == "grounded":
            grounded_pseudo = pseudo  # kept for the per-source means below
        corr = step_consistency(true, pseudo).rank_corr  # the tables' Corr
        rows.append({"kind": kind, "goal": name, "corr": round(corr, 3)})
        print(json.dumps(rows[-1]))
    by_kind = {k: [r["corr"] for r in rows if r["kind"] == k] for k in ("oracle state", "Q(clip)")}
    # where the prompt's goal puts each part of the dataset: its mean -D(z_t, Q(e_g)) per
    # source (policy/task) beside the mean ground-truth reward per step,
    # and when along an episode it starts to pay: the mean -D(z_t, Q(e_g)) over steps
    # [a, b) of each episode (a flat -1 near the reset gives the policy nothing to climb
    # from the env's start state)
    parts: dict[str, list[tuple[float, float]]] = {}
    bins: dict[str, dict[str, list[float]]] = {}
    for i, r, pseudo in zip(episodes, true, grounded_pseudo, strict=True):
        source = dataset.source(i)
        part = f"{source.get('policy')}/{source.get('task')}"
        parts.setdefault(part, []).append((float(np.mean(r)), float(np.mean(pseudo))))
        values = np.asarray(pseudo, np.float64)
        for a, b in itertools.pairwise(STEP_BINS):
            if a < len(values):
                bins.setdefault(part, {}).setdefault(f"{a}-{b}", []).append(
                    float(values[a:b].mean())
                )
    by_source = {
        part: {
            "episodes": len(v),
            "true_reward_per_step": round(float(np.mean([t for t, _ in v])), 3),
            "grounded_reward_per_step": round(float(np.mean([g for _, g in v])), 3),
        }
        for part, v in sorted(parts.items())
    }
    for part, row in by_source.items():
        print(json.dumps({"source": part, **row}))
    by_source_steps = {
        part: {k: round(float(np.mean(v)), 3) for k, v in row.items()}
        for part, row in sorted(bins.items())
    }
    for part, row in by_source_steps.items():
        print(json.dumps({"source": part, "negD_by_steps": row}))
    record = {
        "run": args.run,
        "task": task,
        "prompt": prompt,
        "episodes_scored": len(episodes),
        "oracle_episodes": {
            int(i): round(normalized_score(task, returns[int(i)]), 3) for i in best
        },
        "rows": rows,
        "grounded_corr": rows[0]["corr"],
        "by_source": by_source,
        "by_source_steps": by_source_steps,
        **{
            f"{k}_corr_{stat}": float(f(v))
            for k, v in by_kind.items()
            for stat, f in (("median", np.median), ("max", np.max))
        },
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps({k: v for k, v in record.items() if k.endswith(("_corr", "median", "max"))}))


if __name__ == "__main__":
    main()
