"""Expert learners' update cost: ms per gradient update of SAC and CrossQ at several critic
widths, on a fixed batch of a task's state and action sizes (no env, no replay sampling).

    python benchmarks/expert_updates.py                       # stickman-run, 1 thread
    python benchmarks/expert_updates.py --task walker-run --widths 256 1024 --threads 2

The env-step rate of a run is about ``1000 / (update ms + physics ms)`` at one update per
step (``benchmarks/expert_training.py`` times whole runs). The table's header says which CPU
it ran on.
"""

from __future__ import annotations

import argparse
import time

import torch
from expert_training import cpu_name  # the benchmarks folder is on sys.path when run as a script
from rich.console import Console
from rich.table import Table

from founder_gym.experts.config import task_config
from founder_gym.experts.sac import Batch
from founder_gym.experts.train import LEARNERS, make_state_env


def time_updates(learner: torch.nn.Module, batch: Batch, updates: int) -> float:
    """Mean milliseconds of one ``learner.update(batch)`` after a short warm-up."""
    for _ in range(5):
        learner.update(batch)
    start = time.perf_counter()
    for _ in range(updates):
        learner.update(batch)
    return 1000 * (time.perf_counter() - start) / updates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="stickman-run")
    parser.add_argument("--widths", nargs="+", type=int, default=[256, 384, 512, 1024])
    parser.add_argument("--updates", type=int, default=40)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    env = make_state_env(args.task)
    state_dim, action_dim = env.observation_space["state"].shape[0], env.action_space.shape[0]
    env.close()
    rows = [("sac", None)] + [("crossq", (w, w)) for w in args.widths]
    table = Table(title=f"{args.task} (D={state_dim}, A={action_dim}), {args.threads} thread(s)")
    for column in ("algorithm", "critic hidden", "batch", "ms / update"):
        table.add_column(column)
    for algorithm, hidden in rows:
        config = task_config(args.task, algorithm=algorithm, critic_hidden=hidden)
        torch.manual_seed(0)
        learner = LEARNERS[algorithm](state_dim, action_dim, config)
        size = config.batch_size
        batch = Batch(
            torch.randn(size, state_dim),
            torch.rand(size, action_dim) * 2 - 1,
            torch.randn(size),
            torch.randn(size, state_dim),
            torch.ones(size),
        )
        ms = time_updates(learner, batch, args.updates)
        shown = "x".join(map(str, config.critic_hidden or config.hidden))
        table.add_row(algorithm, shown, str(size), f"{ms:.1f}")
    console = Console()
    console.print(f"CPU: {cpu_name()}")
    console.print(table)


if __name__ == "__main__":
    main()
