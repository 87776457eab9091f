"""The universal policy zero-shot against per-prompt FOUNDER, and what fine-tuning from it
saves (issue 16's cheetah study).

Usage::

    python experiments/universal_vs_prompt.py --dataset runs/datasets/cpu-small-cheetah-v0 \\
        --tasks cheetah-stand cheetah-run --seeds 0 1 --steps 2000 --out results/issue16/cheetah

For each seed, on one shared pretraining (``--run``):

1. a per-prompt policy for each task's prompt, trained from scratch for ``--steps``
   behaviour steps, evaluated every ``--eval-every`` steps (``--curve-episodes``) and at the
   end (``--episodes``);
2. the universal policy, trained for ``--steps`` times the number of tasks (the same total
   behaviour budget), evaluated zero-shot on each task's prompt;
3. each task's policy fine-tuned from the universal one, evaluated like (1): the first step
   at which it comes within ``--tolerance`` of the from-scratch policy's final score is what
   fine-tuning needs (0: the universal policy's zero-shot score is already there), and
   ``--steps`` minus it is what starting from the universal policy saves.

Writes ``OUT.json`` (every evaluation; saved after each seed) and ``OUT.md`` (the tables),
and prints the tables. Every stage resumes: rerun the same command after an interruption
(a seed already in ``OUT.json`` is kept). ``--stage-steps wm=1000 mapping=1500`` replaces
the preset's pretraining budgets.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from founder_gym.agents.founder import Founder
from founder_gym.cli.agents import parse_stage_steps
from founder_gym.eval.evaluate import evaluate
from founder_gym.tasks import get_task, resolve_domain


def _score(agent: Founder, task: str, episodes: int, seed: int) -> float:
    return evaluate(agent, get_task(task).env_id, n_episodes=episodes, seed=seed)["mean_normalized"]


def _curve(
    agent: Founder, task: str, args: argparse.Namespace, from_universal: bool
) -> list[dict[str, Any]]:
    """Train the task's prompt policy in ``--eval-every`` pieces, scoring each piece."""
    points = []
    prompt = get_task(task).prompt
    for steps in range(args.eval_every, args.steps + 1, args.eval_every):
        agent.learn_prompt(prompt, steps, from_universal=from_universal)
        last = steps == args.steps
        episodes = args.episodes if last else args.curve_episodes
        points.append({"steps": steps, "normalized": _score(agent, task, episodes, 100)})
    return points


def _first_reaching(curve: list[dict[str, Any]], target: float) -> int | None:
    return next((p["steps"] for p in curve if p["normalized"] >= target), None)


def run(args: argparse.Namespace, out_json: Path) -> dict[str, Any]:
    """Every seed's record; each seed is saved to ``out_json`` when it ends, and a seed
    already there (from an interrupted run of the same arguments) is not run again."""
    domain = resolve_domain(args.tasks[0])
    stage_steps = parse_stage_steps(args.stage_steps)
    out: dict[str, Any] = {"args": vars(args), "seeds": {}}
    if out_json.exists():
        saved = json.loads(out_json.read_text())
        if saved["args"] != out["args"]:
            raise SystemExit(f"{out_json} holds a run with other arguments: {saved['args']}")
        out["seeds"] = saved["seeds"]
    for seed in args.seeds:
        if str(seed) in out["seeds"]:
            continue
        began = time.time()
        agent = Founder(
            domain, preset=args.preset, run_dir=args.run, seed=seed, stage_steps=stage_steps
        )
        agent.pretrain(args.dataset)
        record: dict[str, Any] = {"scratch": {}, "finetuned": {}, "universal": {}}
        for task in args.tasks:
            record["scratch"][task] = _curve(agent, task, args, from_universal=False)
        agent.learn_universal(args.steps * len(args.tasks))
        for task in args.tasks:
            record["universal"][task] = _score(agent, task, args.episodes, 100)
        for task in args.tasks:
            zero = {"steps": 0, "normalized": record["universal"][task]}
            record["finetuned"][task] = [zero, *_curve(agent, task, args, from_universal=True)]
        record["wall_seconds"] = time.time() - began
        out["seeds"][str(seed)] = record
        out_json.write_text(json.dumps(out, indent=2))
    return out


def tables(result: dict[str, Any]) -> str:
    """Markdown: zero-shot vs per-prompt, and the steps fine-tuning needs."""
    args = result["args"]
    lines = [
        f"Per-prompt budget {args['steps']} behaviour steps per task; universal "
        f"{args['steps'] * len(args['tasks'])} (the same total). Normalized score, "
        f"{args['episodes']} episodes. Fine-tuning reaches scratch's final score when within "
        f"{args['tolerance']} of it.",
        "",
        "| task | seed | per-prompt (scratch) | universal zero-shot | gap | fine-tuned "
        "steps to reach scratch's final | fine-tuned final |",
        "|---|---|---|---|---|---|---|",
    ]
    for seed, record in result["seeds"].items():
        for task in args["tasks"]:
            scratch = record["scratch"][task][-1]["normalized"]
            universal = record["universal"][task]
            tuned = record["finetuned"][task]
            reach = _first_reaching(tuned, scratch - args["tolerance"])
            lines.append(
                f"| {task} | {seed} | {scratch:.2f} | {universal:.2f} | "
                f"{universal - scratch:+.2f} | {'> ' + str(args['steps']) if reach is None else reach} | "
                f"{tuned[-1]['normalized']:.2f} |"
            )
    means = {
        task: (
            np.mean([r["scratch"][task][-1]["normalized"] for r in result["seeds"].values()]),
            np.mean([r["universal"][task] for r in result["seeds"].values()]),
        )
        for task in args["tasks"]
    }
    lines += ["", "| task | per-prompt mean | universal mean | gap |", "|---|---|---|---|"]
    for task, (scratch, universal) in means.items():
        lines.append(f"| {task} | {scratch:.2f} | {universal:.2f} | {universal - scratch:+.2f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--tasks", nargs="+", default=["cheetah-stand", "cheetah-run"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--preset", default="small")
    parser.add_argument("--run", help="the shared pretraining (default runs/founder/DOMAIN-PRESET)")
    parser.add_argument(
        "--stage-steps",
        nargs="*",
        default=[],
        metavar="STAGE=STEPS",
        help="pretraining budgets replacing the preset's (wm=1000 mapping=1500 ...)",
    )
    parser.add_argument("--steps", type=int, default=2000, help="per-prompt behaviour steps")
    parser.add_argument("--eval-every", type=int, default=500)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--curve-episodes", type=int, default=3)
    parser.add_argument("--tolerance", type=float, default=0.05, help="of reaching a score")
    parser.add_argument("--out", required=True, help="OUT.json and OUT.md are written")
    args = parser.parse_args()
    if args.steps % args.eval_every:
        raise SystemExit(f"--steps {args.steps} must be a multiple of --eval-every")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    result = run(args, out.with_suffix(".json"))
    text = tables(result)
    out.with_suffix(".md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
