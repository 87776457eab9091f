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

from founder_gym.agents import Founder
from founder_gym.cli.agents import parse_stage_steps
from founder_gym.eval.evaluate import evaluate
from founder_gym.tasks import get_task


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--run", required=True, help="FOUNDER run directory")
    parser.add_argument("--pretrained", help="a pretraining bundle installed into --run first")
    parser.add_argument("--stage-steps", nargs="+", default=[], metavar="STAGE=STEPS")
    parser.add_argument("--task", default="cheetah-stand")
    parser.add_argument("--seed", type=int, default=0, help="behaviour seed")
    parser.add_argument("--steps", type=int, default=600, help="behaviour steps")
    parser.add_argument("--episodes", type=int, default=3, help="env seeds 0 .. episodes-1")
    args = parser.parse_args()
    start = time.perf_counter()
    task = get_task(args.task)
    steps = {**parse_stage_steps(args.stage_steps), "behavior": args.steps}
    agent = Founder(task.domain, run_dir=args.run, seed=args.seed, stage_steps=steps)
    agent.pretrain(args.dataset, args.pretrained)
    agent.learn_prompt(task.prompt)
    result = evaluate(agent, task.env_id, n_episodes=args.episodes, seed=0)
    record = {
        "task": args.task,
        "dataset": args.dataset,
        "pretrained": args.pretrained,
        "seed": args.seed,
        "normalized": result["normalized"],
        "mean_normalized": result["mean_normalized"],
        "seconds": round(time.perf_counter() - start),
    }
    print(json.dumps(record))


if __name__ == "__main__":
    main()
