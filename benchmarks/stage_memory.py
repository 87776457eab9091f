"""Resident memory of the per-episode dataset stages (clip embedding, world-model encoding),
with and without giving the freed heap back after each episode.

Usage: ``python benchmarks/stage_memory.py DATASET [--episodes 20] [--run WM_RUN]``

Each row runs in a fresh child process (``OMP_NUM_THREADS=1``) that processes the dataset's
first ``--episodes`` episodes one by one, as ``embed_dataset`` and ``encode_dataset`` do, but
keeps nothing it computes (nothing is written). ``trim`` calls
:func:`founder_gym.common.memory.release_freed_memory` after each episode, ``no trim`` does
not. The columns are the child's anonymous RSS after its setup (the model loaded), after the
last episode, its growth per episode, and its peak RSS (``getrusage``). The stage's live data
does not grow from one episode to the next, so the growth per episode is heap left behind;
multiply it by the dataset's episode count for the stage's cost on the whole dataset.
Print ``lscpu``'s model name beside any figure you quote.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys

MIB = 1024 * 1024


def anon_mib() -> float:
    from founder_gym.common.memory import anonymous_rss_bytes

    value = anonymous_rss_bytes()
    return float("nan") if value is None else value / MIB


def child(stage: str, trim: bool, dataset: str, episodes: int, run: str | None) -> None:
    """The measured loop of one row (runs in its own process); prints a JSON line."""
    import torch

    from founder_gym.common.memory import release_freed_memory
    from founder_gym.data.dataset import OfflineDataset

    torch.set_num_threads(1)
    data = OfflineDataset(dataset)
    count = min(episodes, len(data))
    if stage == "embed":
        from founder_gym.vlm import load_vlm

        vlm = load_vlm("mini")

        def one(i: int) -> None:
            vlm.embed_steps(data.images(i))
    else:
        from founder_gym.worldmodel.checkpoint import load_world_model
        from founder_gym.worldmodel.encode import encode_episodes

        model = load_world_model(run)

        def one(i: int) -> None:
            encode_episodes(model, data, [i])

    start = anon_mib()
    with torch.no_grad():
        for i in range(count):
            one(i)
            if trim:
                release_freed_memory()
    end = anon_mib()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    print(json.dumps({"episodes": count, "start": start, "end": end, "peak": peak}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("dataset")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--run", help="a world-model run folder (adds the encoding rows)")
    parser.add_argument("--child", nargs=2, metavar=("STAGE", "TRIM"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    if args.child:
        child(args.child[0], args.child[1] == "trim", args.dataset, args.episodes, args.run)
        return
    stages = ["embed"] + (["encode"] if args.run else [])
    rows = []
    for stage in stages:
        for trim in ("no-trim", "trim"):
            cmd = [sys.executable, __file__, args.dataset, "--episodes", str(args.episodes)]
            cmd += ["--run", args.run] if args.run else []
            cmd += ["--child", stage, trim]
            env = {**os.environ, "OMP_NUM_THREADS": "1"}
            proc = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, env=env)
            if proc.returncode != 0:
                raise SystemExit(f"{stage} {trim} failed (exit {proc.returncode})")
            rows.append((stage, trim, json.loads(proc.stdout.strip().splitlines()[-1])))
    print(
        f"{'stage':<8} {'mode':<8} {'episodes':>8} {'anon start':>11} {'anon end':>9} "
        f"{'MiB/episode':>12} {'peak MiB':>9}"
    )
    for stage, trim, r in rows:
        growth = (r["end"] - r["start"]) / r["episodes"]
        print(
            f"{stage:<8} {trim:<8} {r['episodes']:>8} {r['start']:>11.0f} {r['end']:>9.0f} "
            f"{growth:>12.1f} {r['peak']:>9.0f}"
        )


if __name__ == "__main__":
    main()
