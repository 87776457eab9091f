"""The demo for some of its tasks only, with a given pretraining bundle: FOUNDER per prompt
and a random policy, no TD3 and no universal policy (about 6 minutes a task on 2 cores once
the demo dataset is there; a dataset already under ``OUT/datasets`` is reused).

Usage::

    python experiments/demo_task_check.py --out runs/check --bundle founder_gym/pretrained/cheetah-small \
        --task cheetah-stand --seed 0
"""

from __future__ import annotations

import argparse
from pathlib import Path

from founder_gym.demo import DemoConfig, run_demo


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="the check's folder (like runs/demo)")
    parser.add_argument("--bundle", required=True, help="a pretraining bundle folder")
    parser.add_argument("--task", nargs="+", default=["cheetah-stand"])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    config = DemoConfig(
        out_dir=Path(args.out),
        tasks=tuple(args.task),
        td3_tasks=(),
        universal_prompts=(),
        pretrained=Path(args.bundle),
        seed=args.seed,
    )
    run_demo(config)


if __name__ == "__main__":
    main()
