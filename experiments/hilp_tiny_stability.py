"""How steady the tiny HILP preset is on the toy reach task: `tests/test_hilp.py`'s check
(the prompted latent's policy ends nearer a hidden corner than random) by training seed
and by pretraining steps.

Each seed pretrains once in its own folder and resumes to each later step count; after each,
the hidden prompt's latent is inferred and its policy rolled out as the test does (6 episodes
of 60 steps, env seed 3). One JSON line per (seed, steps): final distance, random's, their
ratio (the test asks < 0.7) and the latent fit's R^2.

Usage::

    PYTHONPATH=. OMP_NUM_THREADS=1 FOUNDER_GYM_PRECISION=fp32 \
        python experiments/hilp_tiny_stability.py \
        --seeds 0 1 2 --steps 800 1600 2400 --set lr=3e-4 --root /tmp/hilp-stability
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import torch

from founder_gym.baselines.hilp import HILP
from founder_gym.baselines.hilp_nets import PRESETS
from founder_gym.data.collect import collect
from founder_gym.data.recipes import Part
from founder_gym.vlm import load_vlm
from tests.reach_rollouts import final_distance
from tests.test_hilp import EPISODES, HIDDEN, STEPS

DATASET_STEPS = 5000  # the test's random reach dataset
ROLLOUT_SEED = 3  # the test's env seed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, nargs="+", default=[800, 1600, 2400])
    parser.add_argument("--set", nargs="*", default=[], help="tiny-preset fields, FIELD=VALUE")
    parser.add_argument("--root", type=Path, default=Path("/tmp/hilp-stability"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    changes = {k: json.loads(v) for k, v in (s.split("=", 1) for s in args.set)}
    data = args.root / "reach-v0"
    if not data.exists():
        collect("reach", [Part("random", "reach-center", DATASET_STEPS)], data, progress=False)
    vlm = load_vlm("mini")
    random = final_distance(None, HIDDEN[0], EPISODES, STEPS, seed=ROLLOUT_SEED)
    tag = "-".join(f"{k}{v}" for k, v in changes.items()) or "tiny"
    for seed in args.seeds:
        for steps in sorted(args.steps):
            config = replace(PRESETS["tiny"], seed=seed, steps=steps, **changes)
            folder = args.root / f"pre-{tag}-seed{seed}"
            agent = HILP("reach", vlm=vlm, config=config, pretrain_dir=folder, progress=False)
            agent.learn(data, HIDDEN[1])
            final = final_distance(agent, HIDDEN[0], EPISODES, STEPS, seed=ROLLOUT_SEED)
            row = {"seed": seed, "steps": steps, "dist": round(final, 3)}
            row |= {"random": round(random, 3), "ratio": round(final / random, 3)}
            print(json.dumps({**row, "r2": round(agent.meta["fit_r2"], 3), **changes}), flush=True)


if __name__ == "__main__":
    main()
