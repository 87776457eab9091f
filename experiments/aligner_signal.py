"""How the aligner's noise level moves the prompt's goal: ``oracle_goal.py`` on copies of a
FOUNDER run whose aligner is retrained with other ``signal`` values.

The aligner learns to reconstruct a clip embedding ``e`` from ``norm(signal * e + (1 -
signal) * norm(eps))`` (:mod:`founder_gym.vlm.aligner`); applied to a text embedding it
should return a clip-like one. For each ``--signal``, the run is copied to
``OUT/run-signalS``, its aligner retrained on the run's dataset clip embeddings (the
training episodes of :func:`~founder_gym.vlm.aligner.aligner_split`, the preset's other
settings), and ``experiments/oracle_goal.py`` scores the prompt's goal ``Q(e_g)`` against
each task's ground-truth reward. Prints one line per signal and task and writes
``OUT/oracle-TASK-signalS.json``.

Usage::

    python experiments/aligner_signal.py --run runs/demo-check/founder \
        --task cheetah-stand cheetah-run --signal 0.5 0.3 0.1 --out runs/aligner-signal
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import torch

from founder_gym.agents import Founder
from founder_gym.common.run_layout import RunLayout
from founder_gym.vlm.aligner import aligner_split, save_aligner, train_aligner
from founder_gym.vlm.embed import load_embeddings
from founder_gym.worldmodel.checkpoint import read_run_config

ORACLE = Path(__file__).with_name("oracle_goal.py")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", type=Path, required=True, help="a pretrained FOUNDER run")
    parser.add_argument("--task", nargs="+", required=True)
    parser.add_argument("--signal", nargs="+", type=float, required=True)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    for signal in args.signal:
        if not 0 < signal < 1:
            parser.error(f"--signal values must be in (0, 1), got {signal}")
    layout = RunLayout(args.run)
    recorded = read_run_config(layout.wm.root)["dataset"]
    dataset_root = recorded["root"]
    agent = Founder(recorded["domain"], run_dir=args.run)
    identity = agent.vlm.identity
    embeddings = load_embeddings(dataset_root, identity)
    train_episodes, _ = aligner_split(len(embeddings))
    data = torch.cat([embeddings[i] for i in train_episodes])
    base = agent.config(recorded["image_size"]).aligner
    args.out.mkdir(parents=True, exist_ok=True)
    for signal in args.signal:
        run = args.out / f"run-signal{signal}"
        if run.exists():
            shutil.rmtree(run)
        shutil.copytree(args.run, run, symlinks=True)
        model = train_aligner(data, dataclasses.replace(base, signal=signal), progress=False)
        save_aligner(model, RunLayout(run).aligner(identity), identity)
        for task in args.task:
            out = args.out / f"oracle-{task}-signal{signal}.json"
            command = [sys.executable, str(ORACLE), "--run", str(run), "--task", task]
            subprocess.run([*command, "--out", str(out)], check=True, capture_output=True)
            record = json.loads(out.read_text())
            print(
                f"signal {signal} {task}: Q(e_g) corr {record['grounded_corr']:.3f}, "
                f"Q(clip) median {record['Q(clip)_corr_median']:.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
