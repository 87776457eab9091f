"""Train the world models of domain studies ahead of their other stages.

A study's world models (FOUNDER's, and GenRL's observation-only one) depend on the dataset
alone, not on the VLM, so they can be trained while the VLM is still changing; the study
(``founder-gym study DOMAIN``) then finds them done and trains only what follows them
(encodings, clip embeddings, aligner, mapping, distance, the agents). The folders and
budgets are the study's own: ``runs/study/DOMAIN/run`` and the ``small`` study preset's
``wm`` steps (or ``--steps``). Resumable: a stopped run continues from its checkpoint.

Usage::

    OMP_NUM_THREADS=1 python experiments/pretrain_world_models.py quadruped kitchen \
        --kinds founder genrl
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from founder_gym.agents import Founder
from founder_gym.agents.stages import pretrain_world_model
from founder_gym.data.dataset import OfflineDataset
from founder_gym.study.config import study_preset
from founder_gym.study.plan import StudyLayout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("domains", nargs="+")
    parser.add_argument("--kinds", nargs="+", default=["founder"], help="founder, genrl")
    parser.add_argument("--steps", type=int, help="world-model steps (default: the study's)")
    args = parser.parse_args()
    for domain in args.domains:
        study = study_preset("small", domain)
        steps = dict(study.stage_steps)
        if args.steps is not None:
            steps["wm"] = args.steps
        data = OfflineDataset(study.dataset_dir)
        layout = StudyLayout(Path("runs/study") / domain)
        agent = Founder(domain, run_dir=layout.run, preset=study.preset, stage_steps=steps)
        config = agent.config(data.image_size)
        for kind in args.kinds:
            start = time.perf_counter()
            pretrain_world_model(agent.layout, data, config, True, kind)
            print(
                f"{domain} {kind} world model: {steps['wm']} steps, "
                f"{time.perf_counter() - start:.0f} s this call",
                flush=True,
            )


if __name__ == "__main__":
    main()
