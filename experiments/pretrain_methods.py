"""Train what each reward method adds to a FOUNDER run's shared pretraining (WM-CLIP's
reverse map, GenRL's connector, GenRL-TempD's stochastic distance, GenRL's own world
model), without learning a policy, so that ``founder-gym reward-eval`` can score every
method's reward on the run's test episodes (methods without these stages are skipped).

The stage budgets must be the run's own (the shared stages are then reused, not trained
further); prints each method's wall time.

Usage::

    python experiments/pretrain_methods.py runs/founder/cheetah-small \
        runs/datasets/cpu-small-cheetah-v0 --stage-steps wm=1000 mapping=1500 distance=1000 \
        --rewards wm_clip genrl_tempd
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from founder_gym.agents import Founder
from founder_gym.cli.agents import parse_stage_steps
from founder_gym.methods import METHODS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run", help="a FOUNDER run directory (its founder.json names the domain)")
    parser.add_argument("dataset")
    parser.add_argument("--stage-steps", nargs="+", default=[], metavar="STAGE=STEPS")
    parser.add_argument("--rewards", nargs="+", default=list(METHODS), choices=list(METHODS))
    args = parser.parse_args()
    meta = json.loads((Path(args.run) / "founder.json").read_text())
    steps = parse_stage_steps(args.stage_steps)
    for reward in args.rewards:
        start = time.perf_counter()
        agent = Founder(
            meta["domain"],
            preset=meta["preset"],
            reward=reward,
            run_dir=args.run,
            seed=meta.get("pretraining_seed") or 0,
            stage_steps=steps,
        )
        agent.pretrain(args.dataset)
        print(f"{reward}: pretraining done in {time.perf_counter() - start:.0f} s", flush=True)


if __name__ == "__main__":
    main()
