"""Thread contention: ms per small-network update at 1 and 2 torch threads, beside busy
neighbour processes.

Why: a study's solo job trains with every core's thread (``--cores``). When another
process holds a core (a second study runner, a pretraining script), OpenMP's threads spin
at each parallel region's barrier for a partner that the scheduler has switched out, so a
two-thread job can run slower than a one-thread job would. Small networks (many small
operations, each a parallel region) lose the most.

Each setting runs in its own subprocess: ``threads`` torch threads, ``neighbours`` busy
processes (pure Python loops, one core each) started before it and stopped after it, and
``OMP_WAIT_POLICY`` either unset (the default: spin, then sleep) or ``PASSIVE`` (sleep at
once). The network is an MLP of ``--width`` with layer norms, updated by Adam on a batch of
``--batch``; the HILP baseline's small preset is 256 wide at batch 256.

    python benchmarks/thread_contention.py
    python benchmarks/thread_contention.py --width 128 --batch 64 --neighbours 0 1

The table says which CPU it ran on. A figure measured beside other work on the machine
says nothing: run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from itertools import product

from behavior_train import cpu_line

INPUT_DIM = 64
OUTPUT_DIM = 32
WARMUP_STEPS = 20
SPIN = "while True: pass"


def measure(width: int, batch: int, steps: int, threads: int) -> float:
    """Mean milliseconds per update, in this process."""
    import torch

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    net = torch.nn.Sequential(
        torch.nn.Linear(INPUT_DIM, width),
        torch.nn.GELU(),
        torch.nn.LayerNorm(width),
        torch.nn.Linear(width, width),
        torch.nn.GELU(),
        torch.nn.LayerNorm(width),
        torch.nn.Linear(width, OUTPUT_DIM),
    )
    opt = torch.optim.Adam(net.parameters(), lr=3e-4)
    x = torch.randn(batch, INPUT_DIM)

    def step() -> None:
        loss = net(x).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    for _ in range(WARMUP_STEPS):
        step()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return 1000 * (time.perf_counter() - start) / steps


def run_setting(
    width: int, batch: int, steps: int, threads: int, neighbours: int, passive: bool
) -> float:
    """One setting's ms per update, measured in a fresh subprocess beside ``neighbours``
    busy processes."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    env.pop("OMP_WAIT_POLICY", None)
    if passive:
        env["OMP_WAIT_POLICY"] = "PASSIVE"
    spinners = [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(neighbours)]
    try:
        out = subprocess.run(
            [sys.executable, __file__, "--child", str(width), str(batch), str(steps), str(threads)],
            capture_output=True,
            text=True,
            check=True,
            env=env,
        ).stdout
    finally:
        for proc in spinners:
            proc.kill()
            proc.wait()
    return json.loads(out.strip().splitlines()[-1])["ms"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--width", type=int, default=256, help="hidden width of the MLP")
    parser.add_argument("--batch", type=int, default=256, help="rows per update")
    parser.add_argument("--steps", type=int, default=200, help="timed updates per setting")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--neighbours", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--child", nargs=4, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        width, batch, steps, threads = args.child
        print(json.dumps({"ms": measure(width, batch, steps, threads)}))
        return
    for name in ("width", "batch", "steps"):
        if getattr(args, name) < 1:
            raise SystemExit(f"--{name} must be >= 1, got {getattr(args, name)}")
    if min(args.threads) < 1 or min(args.neighbours) < 0:
        raise SystemExit(
            f"--threads must be >= 1 and --neighbours >= 0, got {args.threads}, {args.neighbours}"
        )
    print(f"CPU: {cpu_line()}; {os.cpu_count()} cores; MLP width {args.width}, batch {args.batch}")
    print("| neighbours | threads | OMP_WAIT_POLICY | ms / update |")
    print("|---:|---:|---|---:|")
    for neighbours, threads, passive in product(args.neighbours, args.threads, (False, True)):
        if threads == 1 and passive:
            continue  # one thread never waits at a barrier
        ms = run_setting(args.width, args.batch, args.steps, threads, neighbours, passive)
        policy = "PASSIVE" if passive else "default"
        print(f"| {neighbours} | {threads} | {policy} | {ms:.2f} |", flush=True)


if __name__ == "__main__":
    main()
