"""One FOUNDER policy for a task's prompt on a given pretraining, dataset and behaviour seed,
evaluated with the task's ground-truth reward: the rows of results/issue19/README.md
(how much a prompt's outcome depends on the seed and the start states).

Usage::

    # the shipped bundle installed into a fresh run for a dataset
    python experiments/prompt_seed.py --dataset runs/datasets/cpu-small-cheetah-v0 \
        --run /tmp/run-a --pretrained founder_gym/pretrained/cheetah-small --seed 0
    # an existing run's own pretraining (its stage budgets)
    python experiments/prompt_seed.py --dataset runs/datasets/cpu-small-cheetah-v0 \
        --run runs/founder/cheetah-small --stage-steps wm=1000 mapping=1500 distance=1000 \
        --seed 7
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import fields, replace

from founder_gym.agents import Founder
from founder_gym.agents.stages import preset as stage_preset
from founder_gym.behavior.config import BehaviorConfig
from founder_gym.cli.agents import parse_stage_steps
from founder_gym.eval.evaluate import evaluate
from founder_gym.tasks import get_task


def behavior_fields(items: list[str]) -> dict[str, float | bool]:
    """``FIELD=VALUE`` pairs as BehaviorConfig values (floats; ``0``/``1`` for flags)."""
    flags = {f.name for f in fields(BehaviorConfig) if "bool" in str(f.type)}
    out: dict[str, float | bool] = {}
    for item in items:
        name, _, value = item.partition("=")
        out[name] = bool(int(value)) if name in flags else float(value)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--run", required=True, help="FOUNDER run directory")
    parser.add_argument("--pretrained", help="a pretraining bundle installed into --run first")
    parser.add_argument("--stage-steps", nargs="+", default=[], metavar="STAGE=STEPS")
    parser.add_argument("--task", default="cheetah-stand")
    parser.add_argument("--prompt", help="the text prompt (default: the task's paper prompt)")
    parser.add_argument("--seed", type=int, default=0, help="behaviour seed")
    parser.add_argument("--steps", type=int, default=600, help="behaviour steps")
    parser.add_argument("--episodes", type=int, default=3, help="env seeds 0 .. episodes-1")
    parser.add_argument(
        "--behavior",
        nargs="+",
        default=[],
        metavar="FIELD=VALUE",
        help="BehaviorConfig fields in place of the preset's (entropy=0.01 squash_entropy=0)",
    )
    args = parser.parse_args()
    start = time.perf_counter()
    task = get_task(args.task)
    prompt = task.prompt if args.prompt is None else args.prompt
    if not prompt.strip():
        parser.error(f"--prompt must be non-empty text, got {args.prompt!r}")
    steps = {**parse_stage_steps(args.stage_steps), "behavior": args.steps}
    config = None
    if args.behavior:
        base = stage_preset("small", 64, args.seed, task.domain)
        config = replace(base, behavior=replace(base.behavior, **behavior_fields(args.behavior)))
    agent = Founder(task.domain, run_dir=args.run, seed=args.seed, stage_steps=steps, config=config)
    agent.pretrain(args.dataset, args.pretrained)
    agent.learn_prompt(prompt)
    result = evaluate(agent, task.env_id, n_episodes=args.episodes, seed=0)
    record = {
        "task": args.task,
        "prompt": prompt,
        "behavior": behavior_fields(args.behavior),
        "dataset": args.dataset,
        "pretrained": args.pretrained,
        "seed": args.seed,
        "steps": args.steps,
        "normalized": result["normalized"],
        "mean_normalized": result["mean_normalized"],
        "seconds": round(time.perf_counter() - start),
    }
    print(json.dumps(record))


if __name__ == "__main__":
    main()
