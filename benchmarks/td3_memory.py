"""Peak memory (RSS) of offline TD3 on a pixel dataset: the dataset-backed buffer against
stable-baselines3's own replay buffer.

Usage: ``python benchmarks/td3_memory.py DATASET [--steps 20] [--native 5000]``

Each configuration runs in a fresh child process and its peak resident set size is read
from ``os.wait4``, so the rows do not share allocations:
- ``imports``: Python with torch, SB3 and founder_gym imported (the floor of every row);
- ``dataset buffer``: ``OfflineTD3.learn`` on the whole dataset for ``--steps`` gradient
  steps (the cached clip embeddings are reused; embedding first costs extra time, not
  memory that stays);
- ``SB3 buffer``: SB3's ``ReplayBuffer`` holding ``--native`` transitions of 3 stacked
  frames copied from the dataset, with and without ``optimize_memory_usage``; the last
  column scales the buffer's growth over ``imports`` linearly to the dataset's size.

The peak includes file-backed pages: frames read from the memory-mapped episodes stay
resident (shared, and dropped by the kernel under pressure), up to the dataset's frame bytes.
The last two columns split the child's RSS at its end (the agent or buffer still alive) into
anonymous and file-backed memory; the dataset row's peak above them is transient (a training
step's activations and the buffer's batch).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

MIB = 1024 * 1024


def resident() -> dict[str, float]:
    """This process's anonymous and file-backed RSS now, MiB (Linux ``/proc``)."""
    fields = {}
    with open("/proc/self/status") as f:
        for line in f:
            key, _, value = line.partition(":")
            if key in ("RssAnon", "RssFile"):
                fields[key] = int(value.split()[0]) * 1024 / MIB
    return fields


def child(mode: str, dataset: str, steps: int, native: int) -> None:
    """The measured work of one row (runs in its own process)."""
    kept = work(mode, dataset, steps, native)  # alive while the split is read
    print(json.dumps(resident()))
    del kept


def work(mode: str, dataset: str, steps: int, native: int) -> object:
    """Build and fill what the row measures; returns it so it stays allocated."""
    import gymnasium as gym
    import numpy as np
    from stable_baselines3.common.buffers import ReplayBuffer

    from founder_gym.baselines.td3 import OfflineTD3, TD3Config
    from founder_gym.data.dataset import OfflineDataset

    if mode == "imports":
        return None
    data = OfflineDataset(dataset)
    if mode == "dataset":
        agent = OfflineTD3(data.domain, config=TD3Config(steps=steps), progress=False)
        return agent.learn(data, "a moving body", total_steps=steps)
    frames = TD3Config().frames
    space = gym.spaces.Box(0, 255, (3 * frames, data.image_size, data.image_size), np.uint8)
    buffer = ReplayBuffer(
        native,
        space,
        data.action_space,
        device="cpu",
        optimize_memory_usage=mode == "sb3-optimized",
        handle_timeout_termination=False,
    )
    added, episode = 0, 0
    while added < native:
        images, actions = data.images(episode % len(data)), data.actions(episode % len(data))
        # Channel-first frames, the first repeated before the episode starts (as TD3 sees them).
        chw = [images[max(i, 0)].transpose(2, 0, 1) for i in range(1 - frames, len(images))]
        for t in range(min(len(actions), native - added)):
            obs, nxt = (
                np.concatenate(chw[t : t + frames]),
                np.concatenate(chw[t + 1 : t + 1 + frames]),
            )
            buffer.add(obs, nxt, actions[t], np.zeros(1), np.zeros(1), [{}])
            added += 1
        episode += 1
    return buffer


def peak_rss(mode: str, args: argparse.Namespace) -> tuple[float, dict[str, float]]:
    """Peak RSS of ``mode``'s child process and its final split, MiB."""
    cmd = [sys.executable, __file__, args.dataset, "--child", mode]
    cmd += ["--steps", str(args.steps), "--native", str(args.native)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    out = proc.stdout.read() if proc.stdout else ""
    _, status, usage = os.wait4(proc.pid, 0)
    if status != 0:
        raise SystemExit(f"{mode}: child exited with status {status}")
    return usage.ru_maxrss * 1024 / MIB, json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("dataset", help="an offline dataset folder")
    parser.add_argument("--steps", type=int, default=20, help="TD3 gradient steps")
    parser.add_argument("--native", type=int, default=5000, help="SB3 buffer transitions")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child, args.dataset, args.steps, args.native)
        return
    from founder_gym.data.dataset import OfflineDataset

    total = int(sum(OfflineDataset(args.dataset).lengths))
    base, split = peak_rss("imports", args)
    rows = [("imports", 0, base, base, split)]
    dataset, split = peak_rss("dataset", args)
    rows.append(("dataset buffer", total, dataset, dataset, split))
    for mode in ("sb3", "sb3-optimized"):
        rss, split = peak_rss(mode, args)
        scaled = base + (rss - base) * total / args.native
        rows.append((f"SB3 buffer ({mode})", args.native, rss, scaled, split))
    print(f"dataset {args.dataset}: {total} transitions, {args.steps} TD3 steps")
    print(
        f"{'configuration':<28}{'transitions':>12}{'peak RSS MiB':>14}{'at dataset size':>17}"
        f"{'anon MiB':>10}{'file MiB':>10}"
    )
    for name, n, rss, scaled, split in rows:
        print(
            f"{name:<28}{n:>12}{rss:>14.0f}{scaled:>17.0f}"
            f"{split['RssAnon']:>10.0f}{split['RssFile']:>10.0f}"
        )


if __name__ == "__main__":
    main()
