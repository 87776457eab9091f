"""Action statistics (saturation, variation over time) of a cheetah study run's seed-0 policies:
universal, per-prompt and fine-tuned from universal, one 300-step stochastic rollout each.

Usage::

    python experiments/action_stats.py runs/study/cheetah/run-vlm3 results/issue16/cheetah_action_stats_vlm3.json
"""

import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import founder_gym.registry  # noqa
from founder_gym.agents.founder import Founder
from founder_gym.cli.agents import parse_stage_steps
from founder_gym.tasks import get_task

run = sys.argv[1]
agent = Founder(
    "cheetah",
    preset="small",
    run_dir=run,
    seed=0,
    stage_steps=parse_stage_steps(["wm=1000", "mapping=1500", "distance=1000"]),
)
agent.progress = False
agent.pretrain("runs/datasets/cpu-small-cheetah-v0")
out = {}


def rollout(label, task):
    env = gym.make(get_task(task).env_id)
    obs, _ = env.reset(seed=100)
    state, start, acts, ret = None, np.array([True]), [], 0.0
    for _ in range(300):
        a, state = agent.predict(obs, state, start, deterministic=False)
        start = np.array([False])
        acts.append(np.asarray(a))
        obs, r, term, trunc, _ = env.step(a)
        ret += r
        if term or trunc:
            break
    acts = np.array(acts)
    out[label] = {
        "mean_abs": float(np.abs(acts).mean()),
        "saturated_0.99": float((np.abs(acts) > 0.99).mean()),
        "std_over_time": float(acts.std(0).mean()),
        "return_300": ret,
    }
    print(label, out[label], flush=True)


agent.learn_universal(1200)
for task in ["cheetah-stand", "cheetah-run"]:
    rollout(f"universal {task}", task)
for task in ["cheetah-stand", "cheetah-run"]:
    agent.learn_prompt(get_task(task).prompt, 600)
    rollout(f"per-prompt {task}", task)
agent.learn_prompt(get_task("cheetah-stand").prompt, 600, from_universal=True)
rollout("fine-tuned cheetah-stand", "cheetah-stand")
Path(sys.argv[2]).write_text(json.dumps(out, indent=1))
