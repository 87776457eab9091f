"""Train the VLM-independent pretraining stages of FOUNDER runs ahead of the others.

A run's world models (FOUNDER's, and GenRL's observation-only one), the dataset's encodings
and the temporal-distance predictor depend on the dataset alone, not on the VLM, so they can
be trained while the VLM is still changing. ``Founder.pretrain`` (or ``founder-gym study
DOMAIN``) then finds them done and trains only what needs the VLM: clip embeddings, aligner,
mapping (and the agents). By default the folders and budgets are a domain study's own:
``runs/study/DOMAIN/run`` and the ``small`` study preset's steps; ``--run`` and
``--dataset`` name another run of one domain. Resumable: a stopped run continues from its
checkpoint.

Usage::

    OMP_NUM_THREADS=1 python experiments/pretrain_world_models.py quadruped kitchen \
        --kinds founder genrl
    OMP_NUM_THREADS=1 python experiments/pretrain_world_models.py cheetah \
        --run runs/founder/cheetah-small-v2 --dataset runs/datasets/cpu-small-cheetah-v0 \
        --distance
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from founder_gym.agents import Founder
from founder_gym.agents.stages import pretrain_world_model
from founder_gym.common.training_state import stage_done, stage_started
from founder_gym.data.dataset import OfflineDataset
from founder_gym.grounding.train import train_distance
from founder_gym.study.config import study_preset
from founder_gym.study.plan import StudyLayout
from founder_gym.worldmodel.encode import encode_dataset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("domains", nargs="+")
    parser.add_argument("--kinds", nargs="+", default=["founder"], help="founder, genrl")
    parser.add_argument("--steps", type=int, help="world-model steps (default: the study's)")
    parser.add_argument("--run", type=Path, help="the run folder (one domain only)")
    parser.add_argument("--dataset", type=Path, help="the dataset (default: the study's)")
    parser.add_argument(
        "--distance",
        action="store_true",
        help="also encode the dataset and train the distance predictor on each world model",
    )
    args = parser.parse_args()
    if (args.run or args.dataset) and len(args.domains) != 1:
        parser.error(f"--run and --dataset take one domain, got {args.domains}")
    for domain in args.domains:
        study = study_preset("small", domain)
        steps = dict(study.stage_steps)
        if args.steps is not None:
            steps["wm"] = args.steps
        data = OfflineDataset(args.dataset or study.dataset_dir)
        run = args.run or StudyLayout(Path("runs/study") / domain).run
        agent = Founder(domain, run_dir=run, preset=study.preset, stage_steps=steps)
        config = agent.config(data.image_size)
        for kind in args.kinds:
            start = time.perf_counter()
            pretrain_world_model(agent.layout, data, config, True, kind)
            done = f"{domain} {kind} world model: {steps['wm']} steps"
            if args.distance:
                wm = agent.layout.world_model(kind)
                encode_dataset(wm.root, data, progress=True)
                target = wm.distance()
                if not stage_done(target, config.distance.steps):
                    resume = stage_started(target)
                    train_distance(
                        wm.root, config.distance, resume=resume, progress=True, dataset=data
                    )
                done += f", encodings, distance: {config.distance.steps} steps"
            print(f"{done}, {time.perf_counter() - start:.0f} s this call", flush=True)


if __name__ == "__main__":
    main()
