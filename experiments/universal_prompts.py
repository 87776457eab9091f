"""A universal agent on prompts of your own wording: scores and goal pictures.

Usage::

    python experiments/universal_prompts.py AGENT --pair "go to the upper right=reach-top-right" \\
        --pair "park the dot bottom left=reach-bottom-left" --episodes 10 --out results/issue16/reach

Each ``--pair PROMPT=TASK`` is evaluated zero-shot (the agent is told PROMPT; TASK's
ground-truth reward scores it), next to the task's own prompt from the task table, and the
prompt's goal picture (``founder-gym ground``) is drawn from the agent's run. Writes
``OUT.md`` (the table), ``OUT.json`` and ``OUT-goal-*.png``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from founder_gym.agents.founder import Founder
from founder_gym.agents.prompt_goals import prompt_key
from founder_gym.eval.evaluate import evaluate
from founder_gym.eval.ground import ground_picture
from founder_gym.tasks import TASKS, get_task


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("agent", help="a saved universal agent")
    parser.add_argument("--pair", action="append", required=True, help="PROMPT=TASK")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    agent = Founder.load(args.agent, progress=False)
    if not agent.universal:
        raise SystemExit(f"{args.agent} is a {agent.kind} agent, not a universal one")
    table = {t.prompt.lower() for t in TASKS.values()}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    for pair in args.pair:
        prompt, sep, task = pair.rpartition("=")
        if not sep or not prompt.strip():
            raise SystemExit(f"--pair takes PROMPT=TASK, got {pair!r}")
        own = get_task(task).prompt
        scores = {}
        for told in (prompt, own):
            result = evaluate(agent, task, prompt=told, n_episodes=args.episodes, seed=args.seed)
            scores[told] = result["mean_normalized"]
        picture = out.parent / f"{out.name}-goal-{prompt_key(prompt)}.png"
        ground_picture(agent.run, prompt, picture, vlm=agent.vlm)
        rows.append(
            {
                "prompt": prompt,
                "in_task_table": prompt.lower() in table,
                "task": task,
                "normalized": scores[prompt],
                "table_prompt": own,
                "table_prompt_normalized": scores[own],
                "picture": picture.name,
            }
        )
    lines = [
        f"Universal agent `{args.agent}`, {args.episodes} episodes per prompt (seed "
        f"{args.seed}), normalized score of the task's ground-truth reward.",
        "",
        "| prompt (own wording) | scored as | normalized | task-table prompt | normalized | goal |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['prompt']} | {r['task']} | {r['normalized']:.2f} | {r['table_prompt']} | "
            f"{r['table_prompt_normalized']:.2f} | ![goal]({r['picture']}) |"
        )
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps(rows, indent=2))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
