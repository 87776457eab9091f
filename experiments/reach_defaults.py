"""Issue 14's acceptance: FOUNDER with the defaults a user gets, on all five reach tasks.

    founder-gym collect reach --policy random --steps 20000 --out DS
    python experiments/reach_defaults.py DS RUNS results/issue14/reach_defaults

Per task: a fresh run dir; ``Founder(task, vlm="mini", preset="tiny").learn(DS, prompt)``
with the first paraphrase (every stage trained: its wall time), then ``learn_prompt`` with
the second (behaviour only). Each policy and a uniform random policy are evaluated with
``founder_gym.evaluate(..., n_episodes=5, seed=11)`` (the same episodes). Writes
``OUT.json`` and the Markdown table ``OUT.md``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import gymnasium as gym

import founder_gym
from founder_gym.agents import Founder
from founder_gym.agents.random_agent import RandomPolicy

# No wording is a task-table prompt ("move to the ... corner").
PROMPTS = {
    "top-left": ["head for the upper left corner", "navigate to the top left"],
    "top-right": ["go up and to the right", "put the dot in the upper right corner"],
    "bottom-left": ["move the dot down to the lower left", "drive to the lower left corner"],
    "bottom-right": ["bring the point to the bottom-right", "the dot should end up bottom right"],
    "center": ["stay in the middle of the square", "return to the centre of the arena"],
}
EPISODES, SEED = 5, 11


def main(dataset: str, runs: str, out: str) -> None:
    rows = []
    for target, prompts in PROMPTS.items():
        task = f"founder/reach-{target}-v0"
        agent = Founder(task, vlm="mini", preset="tiny", run_dir=f"{runs}/{target}")
        space = gym.make(task).action_space
        random = founder_gym.evaluate(RandomPolicy(space, 0), task, n_episodes=EPISODES, seed=SEED)
        for i, prompt in enumerate(prompts):
            start = time.time()
            if i == 0:
                agent.learn(dataset=dataset, prompt=prompt)
            else:
                agent.learn_prompt(prompt)
            wall = time.time() - start
            result = founder_gym.evaluate(agent, task, n_episodes=EPISODES, seed=SEED)
            row = {
                "task": task,
                "prompt": prompt,
                "stages": "all" if i == 0 else "behaviour only",
                "founder_return": result["mean_return"],
                "founder_normalized": result["mean_normalized"],
                "random_return": random["mean_return"],
                "wall_s": wall,
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(f"{out}.json").write_text(json.dumps(rows, indent=2))
    lines = [
        "| task | prompt | stages trained | FOUNDER return | random return "
        "| FOUNDER normalized | wall time |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f'| {r["task"]} | "{r["prompt"]}" | {r["stages"]} | {r["founder_return"]:.1f} '
            f"| {r['random_return']:.1f} | {r['founder_normalized']:.2f} | {r['wall_s']:.0f} s |"
        )
    Path(f"{out}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(*sys.argv[1:4])
