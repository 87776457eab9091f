"""Time from a new prompt to the first action of a universal FOUNDER agent, on this CPU.

Usage::

    python benchmarks/prompt_latency.py AGENT_DIR [--prompts 20] [--envs 1] [--threads 1]

``AGENT_DIR`` is a saved universal agent (``founder-gym learn DOMAIN --dataset D
--universal --out AGENT_DIR``). Each trial tells the agent a prompt it has never seen (a
different wording every time, so nothing is cached) in a fresh env observation and times
``predict``: the VLM's text embedding, the aligner, ``Q``, the posterior step and the actor.
A second ``predict`` with the same prompt shows the cost of a step once the goal is cached.
Prints the median and the worst of both, and the CPU (``lscpu``) they came from.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
import torch
from expert_training import cpu_name  # the benchmarks folder is on sys.path when run as a script

WORDINGS = (
    "go to the {}",
    "please move over to the {}",
    "the goal is the {}",
    "head for the {} now",
)
PLACES = ("top left corner", "lower right", "middle", "upper edge", "bottom left", "far right")


def _prompts(count: int) -> list[str]:
    """``count`` distinct prompts (the trial number makes each one new)."""
    return [
        f"{WORDINGS[i % len(WORDINGS)].format(PLACES[i % len(PLACES)])} (take {i})"
        for i in range(count)
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("agent", help="a saved universal agent directory")
    parser.add_argument("--prompts", type=int, default=20, help="new prompts to time")
    parser.add_argument("--envs", type=int, default=1, help="observations per predict")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    args = parser.parse_args()
    from founder_gym.agents.founder import Founder
    from founder_gym.tasks import TASKS

    torch.set_num_threads(args.threads)
    agent = Founder.load(args.agent, progress=False)
    if not agent.universal:
        raise SystemExit(f"{args.agent} is a {agent.kind} agent; this times a universal one")
    env_id = next(t.env_id for t in TASKS.values() if t.domain == agent.domain)
    obs, _ = gym.make(env_id).reset(seed=0)
    agent.predict({**obs, "prompt": "warm up"}, deterministic=True)  # loads the VLM once
    first, cached = [], []
    for prompt in _prompts(args.prompts):
        batch = {
            "image": np.stack([obs["image"]] * args.envs),
            "prompt": [prompt] * args.envs,
            "prompt_video": np.stack([obs["prompt_video"]] * args.envs),
        }
        began = time.perf_counter()
        _, state = agent.predict(batch, deterministic=True)
        first.append(time.perf_counter() - began)
        began = time.perf_counter()
        agent.predict(batch, state, np.zeros(args.envs, bool), deterministic=True)
        cached.append(time.perf_counter() - began)
    print(f"CPU: {cpu_name()}, torch threads {args.threads}, {args.envs} env(s) per predict")
    print(f"agent: {agent!r}")
    print(f"{'step':<28}{'median ms':>12}{'worst ms':>12}")
    for name, times in (("new prompt -> first action", first), ("next step (goal cached)", cached)):
        print(f"{name:<28}{1000 * statistics.median(times):>12.1f}{1000 * max(times):>12.1f}")


if __name__ == "__main__":
    main()
