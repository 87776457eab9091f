"""Expert training: what each privileged expert cost and scores, and the per-step costs
that chose the algorithm.

Usage::

    python benchmarks/expert_training.py [--runs runs/experts] [--throughput]

Prints one row per training run under ``--runs`` (a ``founder-gym expert train`` run dir):
algorithm, env steps reached, wall time, the latest snapshot's evaluation (deterministic
policy, ground-truth return, normalised with the task table). ``--throughput`` also times
one gradient update and one physics-only env step per algorithm (this package's SAC and
stable-baselines3's SAC at the same sizes) on this machine's CPU, single-threaded.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import time
from pathlib import Path

import numpy as np


def cpu_name() -> str:
    """``lscpu``'s model name and whether it lists AMX / AVX-512 BF16."""
    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return platform.processor() or "unknown CPU"
    model = next(
        (ln.split(":", 1)[1].strip() for ln in text.splitlines() if "Model name" in ln), "?"
    )
    flags = [f for f in ("amx_bf16", "avx512_bf16") if f in text]
    return f"{model} ({', '.join(flags) or 'no bf16 units'})"


def _wall_seconds(run: Path) -> float | None:
    for name in ("summary.json", "checkpoint/state.json"):
        path = run / name
        if path.exists():
            value = json.loads(path.read_text()).get("wall_seconds")
            if value is not None:
                return float(value)
    events = sorted((run / "tb").glob("events.*"))  # runs started before wall_seconds existed
    if not events:
        return None
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    times = []
    for path in events:
        acc = EventAccumulator(str(path))
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            times += [e.wall_time for e in acc.Scalars(tag)]
    return max(times) - min(times) if times else None


def run_rows(root: Path) -> list[dict]:
    """One row per run directory under ``root``."""
    rows = []
    for run in sorted(p for p in root.iterdir() if (p / "config.json").exists()):
        config = json.loads((run / "config.json").read_text())
        state_path = run / "checkpoint" / "state.json"
        steps = json.loads(state_path.read_text())["step"] if state_path.exists() else 0
        snaps = sorted((run / "snapshots").glob("*.json"))
        last = json.loads(snaps[-1].read_text()) if snaps else {}
        rows.append(
            {
                "task": config["task"],
                "algorithm": config["config"]["algorithm"],
                "steps": steps,
                "budget": config["config"]["steps"],
                "wall_s": _wall_seconds(run),
                "eval_at": last.get("env_steps"),
                "return": last.get("eval_return"),
                "normalized": last.get("eval_normalized"),
            }
        )
    return rows


def throughput(task: str = "walker-walk", updates: int = 200) -> list[tuple[str, float, float]]:
    """``(algorithm, ms per update, ms per env step)`` at (256, 256) networks, batch 256."""
    import torch
    from stable_baselines3 import SAC as SB3SAC

    from founder_gym.envs.wrappers import SB3ObservationWrapper
    from founder_gym.experts.config import ExpertConfig
    from founder_gym.experts.replay import ReplayBuffer
    from founder_gym.experts.sac import SAC
    from founder_gym.experts.train import make_state_env

    torch.set_num_threads(1)
    env = make_state_env(task, seed=0)
    start = time.perf_counter()
    for _ in range(500):
        env.step(env.action_space.sample())
    env_ms = (time.perf_counter() - start) / 500 * 1e3
    d, a = env.observation_space["state"].shape[0], env.action_space.shape[0]
    buffer = ReplayBuffer(10_000, d, a)
    rng = np.random.default_rng(0)
    for _ in range(10_000):
        buffer.add(rng.normal(size=d), rng.uniform(-1, 1, a), 0.0, rng.normal(size=d), False)
    sac = SAC(d, a, ExpertConfig())
    for _ in range(10):
        sac.update(buffer.sample(256, rng))
    start = time.perf_counter()
    for _ in range(updates):
        sac.update(buffer.sample(256, rng))
    own = (time.perf_counter() - start) / updates * 1e3
    sb3_env = SB3ObservationWrapper(make_state_env(task, seed=0), ("state",))
    model = SB3SAC("MlpPolicy", sb3_env, learning_starts=0, batch_size=256, verbose=0)
    model.learn(300)  # fill its buffer
    start = time.perf_counter()
    model.train(gradient_steps=updates, batch_size=256)
    sb3 = (time.perf_counter() - start) / updates * 1e3
    return [("founder_gym SAC", own, env_ms), ("stable-baselines3 SAC", sb3, env_ms)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", default="runs/experts", help="folder of expert training runs")
    parser.add_argument("--throughput", action="store_true", help="also time updates and steps")
    args = parser.parse_args()
    print(f"CPU: {cpu_name()}")
    print(
        f"{'task':<18} {'algorithm':<9} {'env steps':>10} {'budget':>8} {'wall':>8} "
        f"{'eval at':>8} {'return':>7} {'normalized':>10}"
    )
    for r in run_rows(Path(args.runs)):
        wall = f"{r['wall_s'] / 60:.0f} min" if r["wall_s"] else "?"
        ret = f"{r['return']:.0f}" if r["return"] is not None else "-"
        norm = f"{r['normalized']:.2f}" if r["normalized"] is not None else "-"
        print(
            f"{r['task']:<18} {r['algorithm']:<9} {r['steps']:>10} {r['budget']:>8} {wall:>8} "
            f"{r['eval_at'] or '-':>8} {ret:>7} {norm:>10}"
        )
    if args.throughput:
        print(f"\n{'algorithm':<24} {'ms/update':>10} {'ms/env step':>12}")
        for name, update_ms, env_ms in throughput():
            print(f"{name:<24} {update_ms:>10.2f} {env_ms:>12.2f}")


if __name__ == "__main__":
    main()
