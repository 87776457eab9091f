"""Behaviour-learning speed: ms per actor-critic update in imagination.

Times :meth:`ImaginationLearner.train_step` (imagination rollout, the temporal-distance
reward over the horizon, lambda-returns, actor and critic updates) on random start states of
the `small` world model and distance predictor, for the small preset's 64 start states x 16
steps and for 512 x 15. ``--rewards genrl_tempd`` times GenRL-TempD's reward instead (minus
the distance of every imagined stochastic state to each step of an 8-step target sequence).
Each setting runs in its own subprocess with one torch thread per core given
(``--threads``). Run it against another checkout to compare before and after on the same
machine:

    python benchmarks/behavior_train.py
    python benchmarks/behavior_train.py --precisions fp32 bf16   # where the CPU has bf16
    python benchmarks/behavior_train.py --rewards temporal_distance genrl_tempd
    PYTHONPATH=/tmp/before python benchmarks/behavior_train.py --label before

The table says which CPU it ran on (``lscpu``'s model name and whether it has AMX /
AVX-512 BF16).
"""

from __future__ import annotations

import argparse
import inspect
import json
import subprocess
import sys
import time
from itertools import product
from pathlib import Path

SETTINGS = ((64, 16), (512, 15))
REWARDS = ("temporal_distance", "genrl_tempd")
GENRL_TARGET_LENGTH = 8  # GenRL's connector emits 8-step target sequences


def cpu_line() -> str:
    """``lscpu``'s model name and its bf16-relevant flags."""
    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown CPU"
    model = next(
        (ln.split(":", 1)[1].strip() for ln in text.splitlines() if "Model name" in ln), "?"
    )
    flags = next((ln for ln in text.splitlines() if ln.startswith("Flags")), "")
    has = [f for f in ("amx_bf16", "avx512_bf16", "avx512f", "avx2") if f" {f}" in flags]
    return f"{model} ({', '.join(has) or 'no avx2'})"


def measure(
    batch: int,
    horizon: int,
    steps: int,
    threads: int,
    precision: str | None,
    reward_kind: str = "temporal_distance",
) -> dict:
    """Median seconds per update of one setting, in this process (``precision``: the
    learner's, ``fp32``, ``bf16`` or ``auto``; None: its config's default, also for a
    checkout from before the setting existed; ``reward_kind``: one of ``REWARDS``)."""
    from dataclasses import replace

    import torch

    from founder_gym.behavior.config import preset as behavior_preset
    from founder_gym.behavior.learner import (
        ImaginationLearner,
        freeze,
        start_states,
        temporal_distance_reward,
    )
    from founder_gym.grounding.config import preset as grounding_preset
    from founder_gym.grounding.distance import TemporalDistance
    from founder_gym.worldmodel import WorldModel
    from founder_gym.worldmodel import preset as wm_preset

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    wm_config = wm_preset("small").model
    wm = freeze(WorldModel(wm_config, 6, "fp32"))
    feat = wm_config.feat_size
    distance = freeze(TemporalDistance(feat, grounding_preset("small").distance))
    config = replace(behavior_preset("small"), batch_size=batch, horizon=horizon)
    if precision is not None:
        config = replace(config, precision=precision)
    # the commit before the speed work took a ``discrete`` flag here (before action kinds)
    older = "discrete" in inspect.signature(ImaginationLearner.__init__).parameters
    learner = (
        ImaginationLearner(feat, 6, False, config) if older else ImaginationLearner(feat, 6, config)
    )
    deter = torch.randn(batch, wm_config.deter)
    probs = torch.softmax(torch.randn(batch, wm_config.stoch, wm_config.classes), -1)
    goal = torch.randn(batch, feat)
    if reward_kind == "genrl_tempd":
        from founder_gym.methods.genrl_connector import genrl_reward

        stoch_config = replace(grounding_preset("small").distance, stoch_only=True)
        stoch_size = feat - wm_config.deter
        stoch_distance = freeze(TemporalDistance(stoch_size, stoch_config))
        target = torch.softmax(
            torch.randn(1, GENRL_TARGET_LENGTH, wm_config.stoch, wm_config.classes), -1
        ).flatten(2)
        reward = genrl_reward(target, wm_config.deter, stoch_distance)
    else:
        reward = temporal_distance_reward(distance)
    times = []
    for _ in range(steps + 1):  # the first is a warm-up
        start = time.perf_counter()
        learner.train_step(wm, start_states(deter, probs), goal, reward)
        times.append(time.perf_counter() - start)
    times = sorted(times[1:])
    used = getattr(learner, "precision", None)
    chosen = getattr(used, "precision", "fp32")
    return {
        "batch": batch,
        "horizon": horizon,
        "precision": str(chosen),
        "reward": reward_kind,
        "seconds": times[len(times) // 2],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=10, help="timed updates per setting")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--label", default="this checkout")
    parser.add_argument("--json", help="also write the rows here")
    parser.add_argument(
        "--precisions",
        nargs="+",
        help="the learner's precisions to time (fp32, bf16, auto; default: its config's)",
    )
    parser.add_argument(
        "--rewards",
        nargs="+",
        choices=REWARDS,
        default=["temporal_distance"],
        help="rewards to time",
    )
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        batch, horizon, precision, reward_kind = args.child.split("x")
        chosen = None if precision == "default" else precision
        row = measure(int(batch), int(horizon), args.steps, args.threads, chosen, reward_kind)
        print(json.dumps(row))
        return
    import founder_gym

    rows = []
    settings = product(SETTINGS, args.precisions or ["default"], args.rewards)
    for (batch, horizon), precision, reward_kind in settings:
        out = subprocess.run(
            [
                sys.executable,
                __file__,
                "--child",
                f"{batch}x{horizon}x{precision}x{reward_kind}",
                "--steps",
                str(args.steps),
                "--threads",
                str(args.threads),
            ],
            capture_output=True,
            text=True,
            check=True,
        )
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    print(
        f"CPU: {cpu_line()}; torch threads {args.threads}; package {Path(founder_gym.__file__).parent}"
    )
    print("| code | reward | start states x horizon | precision | ms per update |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {args.label} | {r['reward']} | {r['batch']} x {r['horizon']} | {r['precision']} "
            f"| {1000 * r['seconds']:.0f} |"
        )
    if args.json:
        Path(args.json).write_text(json.dumps({"label": args.label, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
