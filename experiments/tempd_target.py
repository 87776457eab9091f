"""Why does GenRL-TempD reach a goal that FOUNDER misses? Its reward with one target state
in place of the connector's 8-step sequence, on GenRL's own world model.

GenRL-TempD differs from FOUNDER in three ways at once: the world model (a posterior on the
observation alone), the distance (over stochastic parts only) and the target (the
connector's 8-step sequence with the best cyclic alignment, where FOUNDER has one goal state
``Q(e_g)``). The variants keep GenRL's world model and its stochastic distance and change
the target only:

- ``connector_last``: the connector's last target step alone (a one-step sequence);
- ``mapping_goal``: the stochastic part of ``Q(e_g)``, the mapping trained on GenRL's world
  model (FOUNDER's goal, on GenRL's world model and distance).

``profile`` scores the three targets (the sequence, its last step, ``Q(e_g)``) on the
dataset's episodes under GenRL's world model and stochastic distance: the correlation with
the task's ground-truth reward per episode, the mean reward per source part and over step
bins of the episodes, where its best-rewarded dataset states lie, and each target's sharpness (the mean entropy of its 32 categoricals,
beside the posterior's). Each variant trains in its own run folder, whose pretrained stages are
links to the study run's (so the study's ``behavior/`` and its reward table stay its own),
and is evaluated in the same process (the variants are registered here only).

Usage::

    python experiments/tempd_target.py train --run runs/study/kitchen/run \
        --task kitchen-light --variant mapping_goal --seed 0 --out runs/kitchen-exp/tempd-target
    python experiments/tempd_target.py profile --run runs/study/kitchen/run \
        --task kitchen-light --out results/kitchen/diagnostics/tempd_target_profile.json
    python experiments/tempd_target.py summary --run runs/study/kitchen/run \
        --task kitchen-light --out runs/kitchen-exp/tempd-target \
        --json results/kitchen/diagnostics/tempd_target_kitchen-light.json
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
import torch
from oracle_goal import STEP_BINS  # the step bins of oracle_goal.py's reward profile
from tqdm import tqdm

from founder_gym.agents import Founder
from founder_gym.behavior.learner import freeze
from founder_gym.behavior.train import fixed_goal
from founder_gym.common.run_layout import RunLayout
from founder_gym.data.dataset import OfflineDataset
from founder_gym.eval.evaluate import evaluate, write_evaluation
from founder_gym.eval.reward_metrics import step_consistency
from founder_gym.grounding.states import state_features
from founder_gym.grounding.train import load_distance, load_mapping
from founder_gym.methods import METHODS, MethodEntry
from founder_gym.methods.base import GoalContext, Objective
from founder_gym.methods.genrl import GenRLTempDMethod, load_connector
from founder_gym.methods.genrl_connector import genrl_reward
from founder_gym.tasks import get_task
from founder_gym.worldmodel.checkpoint import load_world_model, read_run_config
from founder_gym.worldmodel.encode import encode_episodes

# what the experiment's run folder links from the study run (its pretrained stages)
SHARED = ("wm", "wm-genrl", "founder.json")


class _OneTarget(GenRLTempDMethod):
    """GenRL-TempD's world model and stochastic distance toward a one-step target."""

    def target(self, ctx: GoalContext) -> torch.Tensor:
        """``(1, 1, S)`` the target's stochastic part."""
        raise NotImplementedError

    def objective(self, ctx: GoalContext) -> Objective:
        with torch.no_grad():
            target = self.target(ctx)
        distance = freeze(load_distance(ctx.wm.root, stoch_only=True))
        goal = target.mean(1)
        reward = genrl_reward(target, ctx.model.config.deter, distance)
        return Objective(reward, goal, fixed_goal(goal), {"distance": distance})


class ConnectorLastMethod(_OneTarget):
    name = "connector_last"
    title = "GenRL-TempD, last target step"

    def target(self, ctx: GoalContext) -> torch.Tensor:
        return load_connector(ctx.wm.root, ctx.vlm_identity).sequence(ctx.embedding)[:, -1:]


class MappingGoalMethod(_OneTarget):
    name = "mapping_goal"
    title = "GenRL-TempD, Q(e_g) target"

    def target(self, ctx: GoalContext) -> torch.Tensor:
        deter = ctx.model.config.deter
        return ctx.mapping.goal(ctx.embedding)[:, None, deter:]


VARIANTS = {cls.name: cls for cls in (ConnectorLastMethod, MappingGoalMethod)}
# registered methods that the script also trains, as references at more seeds
REFERENCES = ("genrl_tempd", "temporal_distance")


def link_run(study_run: Path, out: Path) -> None:
    """``out`` with links to ``study_run``'s pretrained stages and aligners."""
    out.mkdir(parents=True, exist_ok=True)
    names = [*SHARED, *(p.name for p in study_run.glob("aligner-*"))]
    for name in names:
        link = out / name
        if not link.exists():
            link.symlink_to((study_run / name).resolve())


def train(args: argparse.Namespace) -> None:
    """Train and evaluate one variant in its own run folder."""
    study_run, out = Path(args.run), Path(args.out)
    for cls in VARIANTS.values():
        METHODS[cls.name] = MethodEntry(cls.title, f"{__name__}:{cls.__name__}")
    run = out / "run"
    link_run(study_run, run)
    config = json.loads((study_run.parent / "study_config.json").read_text())
    task = get_task(args.task)
    agent = Founder(
        config["domain"],
        preset=config["preset"],
        reward=args.variant,
        run_dir=run,
        seed=args.seed,
        stage_steps=config["stage_steps"],
    )
    agent.pretrain(config["dataset"])
    agent.learn_prompt(task.prompt, args.steps)
    folder = agent.save(out / "agents" / f"{args.variant}-{task.name}-seed{args.seed}")
    result = evaluate(agent, task.name, n_episodes=args.episodes, seed=0)
    print(
        f"{args.variant} {task.name} seed {args.seed}: success {result['success_rate']}, "
        f"normalized {result['mean_normalized']:.3f}"
    )
    print(f"wrote {write_evaluation(folder, result, 0)}")


def mean_entropy(probs: torch.Tensor, classes: int) -> float:
    """Mean entropy (nats) of the categoricals of ``(N, stoch * classes)`` probabilities."""
    p = probs.reshape(len(probs), -1, classes).clamp_min(1e-8)
    return float(-(p * p.log()).sum(-1).mean())


def nearest_states(
    pseudo: list[np.ndarray], true: list[np.ndarray], sources: list[str], count: int
) -> dict:
    """Where the ``count`` dataset states of highest reward lie: their source parts, mean
    step along the episode and mean ground-truth reward (``pseudo``/``true``: per episode
    ``(T,)``)."""
    flat = [
        (float(v), part, step, float(truth[step]))
        for values, truth, part in zip(pseudo, true, sources, strict=True)
        for step, v in enumerate(values)
    ]
    top = sorted(flat, reverse=True)[:count]
    parts: dict[str, int] = {}
    for _, part, _, _ in top:
        parts[part] = parts.get(part, 0) + 1
    return {
        "states": count,
        "reward": round(float(np.mean([v for v, *_ in top])), 3),
        "by_source": parts,
        "mean_step": round(float(np.mean([s for _, _, s, _ in top])), 1),
        "true_reward": round(float(np.mean([t for *_, t in top])), 3),
    }


def profile(args: argparse.Namespace) -> None:
    """Score the sequence, its last step and ``Q(e_g)`` on the dataset's episodes."""
    torch.set_grad_enabled(False)
    layout = RunLayout(args.run)
    wm_run = layout.world_model("genrl")
    wm = load_world_model(wm_run.root)
    dataset = OfflineDataset(read_run_config(wm_run.root)["dataset"]["root"])
    task = get_task(args.task)
    agent = Founder(dataset.domain, run_dir=args.run)
    embedding = agent.goal_embedding(task.prompt)
    deter, classes = wm.config.deter, wm.config.classes
    sequence = load_connector(wm_run.root, agent.vlm.identity).sequence(embedding)
    mapping = load_mapping(wm_run.root, agent.vlm.identity)
    targets = {
        "sequence": sequence,
        "connector_last": sequence[:, -1:],
        "mapping_goal": mapping.goal(embedding)[:, None, deter:],
    }
    distance = load_distance(wm_run.root, stoch_only=True)
    rewards = {k: genrl_reward(t, deter, distance) for k, t in targets.items()}
    episodes = list(range(args.every - 1, len(dataset), args.every))
    key = f"reward/{task.name}"
    true = [np.asarray(dataset.privileged(i)[key][1:], np.float64) for i in episodes]
    pseudo: dict[str, list[np.ndarray]] = {k: [] for k in targets}
    posterior_entropy = []
    sources = []
    for i in tqdm(episodes, desc="episodes", unit="episode"):
        states = encode_episodes(wm, dataset, [i])[0]
        feat = state_features(states["deter"], states["probs"].float(), sample=False)[1:]
        posterior_entropy.append(mean_entropy(feat[:, deter:], classes))
        for k, reward in rewards.items():
            pseudo[k].append(reward(feat[None], feat[None, :1]).squeeze(0).double().numpy())
        source = dataset.source(i)
        sources.append(f"{source.get('policy')}/{source.get('task')}")
    record: dict = {
        "run": args.run,
        "task": task.name,
        "prompt": task.prompt,
        "episodes_scored": len(episodes),
        "posterior_entropy": round(float(np.mean(posterior_entropy)), 3),
        "targets": {},
    }
    for k, target in targets.items():
        by_source: dict[str, list[float]] = {}
        bins: dict[str, dict[str, list[float]]] = {}
        for part, values in zip(sources, pseudo[k], strict=True):
            by_source.setdefault(part, []).append(float(values.mean()))
            for a, b in itertools.pairwise(STEP_BINS):
                if a < len(values):
                    bins.setdefault(part, {}).setdefault(f"{a}-{b}", []).append(
                        float(values[a:b].mean())
                    )
        record["targets"][k] = {
            "steps": int(target.shape[1]),
            "entropy": round(mean_entropy(target[0], classes), 3),
            "corr": round(step_consistency(true, pseudo[k]).rank_corr, 3),
            "by_source": {p: round(float(np.mean(v)), 3) for p, v in sorted(by_source.items())},
            "by_source_steps": {
                p: {b: round(float(np.mean(v)), 3) for b, v in row.items()}
                for p, row in sorted(bins.items())
            },
            "nearest": nearest_states(pseudo[k], true, sources, args.nearest),
        }
        print(json.dumps({"target": k, **record["targets"][k]}))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.out}")


def summary(args: argparse.Namespace) -> None:
    """Success per seed and the last imagined reward of every trained variant and reference
    (the study's own GenRL-TempD and FOUNDER agents included, from ``--run``)."""
    rows = []
    for folder in sorted(
        [*Path(args.out).glob("agents/*"), *Path(args.run).parent.glob("agents/*")]
    ):
        meta = json.loads((folder / "agent.json").read_text())
        evaluation = folder / "eval" / f"{args.task}-v0-seed0.json"
        if meta.get("prompt") != get_task(args.task).prompt or not evaluation.exists():
            continue
        log = Path(meta["trained_in"]["behavior"]) / "metrics.jsonl"
        last = [json.loads(line) for line in log.read_text().splitlines()[-args.last :]]
        rows.append(
            {
                "method": meta["reward"],
                "seed": meta["seed"],
                "success": json.loads(evaluation.read_text())["success_rate"],
                "imagined_reward": round(float(np.mean([r["reward"] for r in last])), 3),
                "agent": str(folder),
            }
        )
        print(json.dumps(rows[-1]))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    print(f"wrote {args.json}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    one = sub.add_parser("train", help="train and evaluate one variant")
    one.add_argument("--run", required=True, help="the study's run folder")
    one.add_argument("--task", required=True)
    one.add_argument(
        "--variant", required=True, choices=[*sorted(VARIANTS), *REFERENCES], help="or a method"
    )
    one.add_argument("--seed", type=int, default=0)
    one.add_argument("--steps", type=int, default=600, help="behaviour steps")
    one.add_argument("--episodes", type=int, default=10)
    one.add_argument("--out", required=True, help="the experiment's folder")
    scores = sub.add_parser("profile", help="score the targets on the dataset's episodes")
    scores.add_argument("--run", required=True, help="the study's run folder")
    scores.add_argument("--task", required=True)
    scores.add_argument("--every", type=int, default=4, help="score every n-th episode")
    scores.add_argument("--nearest", type=int, default=200, help="top states by reward")
    scores.add_argument("--out", required=True, help="JSON record")
    table = sub.add_parser("summary", help="success and imagined reward of every agent")
    table.add_argument("--run", required=True, help="the study's run folder")
    table.add_argument("--task", required=True)
    table.add_argument("--out", required=True, help="the experiment's folder")
    table.add_argument("--last", type=int, default=4, help="last metrics rows averaged")
    table.add_argument("--json", required=True, help="JSON record")
    args = parser.parse_args()
    {"train": train, "profile": profile, "summary": summary}[args.command](args)


if __name__ == "__main__":
    main()
