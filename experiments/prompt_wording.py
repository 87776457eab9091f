"""Per-prompt FOUNDER on one task with prompts of other wordings, on a shared pretraining:
how much of a task's score is the wording of its prompt.

Usage::

    python experiments/prompt_wording.py --dataset runs/datasets/cpu-small-cheetah-v0 \\
        --run runs/study/cheetah/run-vlm2 --task cheetah-stand \\
        --prompt "a cheetah rearing up on its hind legs" --steps 600 --episodes 10 \\
        --out results/issue16/cheetah_stand_wording

Each prompt (and the task table's own) gets a per-prompt policy of ``--steps`` behaviour
steps on the run's pretrained stages (``--stage-steps`` as the run was made), scored with the
task's ground-truth reward. Writes ``OUT.json`` and ``OUT.md``; a prompt already in
``OUT.json`` is not run again.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from founder_gym.agents.founder import Founder
from founder_gym.cli.agents import parse_stage_steps
from founder_gym.eval.evaluate import evaluate
from founder_gym.tasks import get_task, resolve_domain


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--run", required=True, help="a pretrained FOUNDER run directory")
    parser.add_argument("--task", required=True)
    parser.add_argument("--prompt", action="append", required=True, help="another wording")
    parser.add_argument("--preset", default="small")
    parser.add_argument(
        "--stage-steps", nargs="*", default=["wm=1000", "mapping=1500", "distance=1000"]
    )
    parser.add_argument("--steps", type=int, default=600, help="behaviour steps per prompt")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    task = get_task(args.task)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    path = out.with_suffix(".json")
    rows: dict[str, dict] = json.loads(path.read_text())["rows"] if path.exists() else {}
    agent = Founder(
        resolve_domain(args.task),
        preset=args.preset,
        run_dir=args.run,
        seed=args.seed,
        stage_steps=parse_stage_steps(args.stage_steps),
        progress=False,
    )
    agent.pretrain(args.dataset)
    for prompt in [task.prompt, *args.prompt]:
        if prompt in rows:
            continue
        agent.learn_prompt(prompt, args.steps)
        result = evaluate(agent, task.env_id, n_episodes=args.episodes, seed=100)
        rows[prompt] = {
            "in_task_table": prompt == task.prompt,
            "normalized": result["mean_normalized"],
        }
        path.write_text(json.dumps({"args": vars(args), "rows": rows}, indent=2))
    lines = [
        f"Per-prompt FOUNDER on `{args.task}`, {args.steps} behaviour steps per prompt, run "
        f"`{args.run}`, seed {args.seed}; normalized score, {args.episodes} episodes (seed 100).",
        "",
        "| prompt | task table's | normalized |",
        "|---|---|---|",
        *(
            f"| {p} | {'yes' if r['in_task_table'] else 'no'} | {r['normalized']:.2f} |"
            for p, r in rows.items()
        ),
    ]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
