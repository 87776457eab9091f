"""Sequence-sampling throughput and memory on large datasets (memory-mapped, past RAM).

Usage: ``python benchmarks/dataset_sampling.py [--dir /tmp/founder-bench] [--sizes 100000 1000000]``

Builds (once; reused when present) synthetic datasets of the given numbers of frames
(64x64x3 uint8 images, 500-step episodes, about 12 KB per frame: 1M frames is about 12 GB),
then prints, for batches of B=16 windows of T=64 steps: batches/s without and with a
prefetch thread, and the process's peak RSS. Targets: >= 20 batches/s and RSS < 4 GB on the
1M-frame dataset.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.episode import Episode
from founder_gym.data.sampler import SequenceSampler
from founder_gym.data.storage import DatasetWriter

EPISODE_STEPS = 500
IMAGE_SIZE = 64
ACTION_DIM = 6
POOL_FRAMES = 2048


def build(root: Path, frames: int, seed: int = 0) -> None:
    """Write a synthetic dataset of about ``frames`` frames (skipped if complete)."""
    if (root / "data" / "metadata.json").exists():
        data = OfflineDataset(root)
        if data.total_steps + len(data) >= frames:
            return
        shutil.rmtree(root)
    rng = np.random.default_rng(seed)
    pool = rng.integers(0, 256, (POOL_FRAMES, IMAGE_SIZE, IMAGE_SIZE, 3), dtype=np.uint8)
    space = gym.spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
    writer = DatasetWriter.open(root, "cheetah", IMAGE_SIZE, space)
    episodes = frames // (EPISODE_STEPS + 1)
    for e in tqdm(range(episodes), desc=f"build {frames} frames", unit="episode"):
        start = int(rng.integers(0, POOL_FRAMES - EPISODE_STEPS - 1))
        writer.write(
            Episode(
                images=pool[start : start + EPISODE_STEPS + 1],
                actions=rng.uniform(-1, 1, (EPISODE_STEPS, ACTION_DIM)).astype(np.float32),
                terminated=False,
                states=np.zeros((EPISODE_STEPS + 1, 1), np.float32),
                source={"policy": "synthetic", "task": "cheetah-run"},
                seed=e,
            )
        )


def rate(dataset: OfflineDataset, batches: int, prefetch: int) -> float:
    """Batches per second of B=16, T=64."""
    sampler = SequenceSampler(dataset, 16, 64, seed=1, prefetch=prefetch)
    sampler.sample()
    start = time.perf_counter()
    for _ in range(batches):
        sampler.sample()
    value = batches / (time.perf_counter() - start)
    sampler.close()
    return value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dir", default="/tmp/founder-bench", help="where the datasets are built")
    parser.add_argument("--sizes", type=int, nargs="*", default=[100_000, 1_000_000])
    parser.add_argument("--batches", type=int, default=200)
    args = parser.parse_args()
    rows = []
    for frames in args.sizes:
        root = Path(args.dir) / f"synthetic-{frames}-v0"
        build(root, frames)
        dataset = OfflineDataset(root)
        plain = rate(dataset, args.batches, 0)
        ahead = rate(dataset, args.batches, 4)
        rss_gb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
        disk_gb = dataset.disk_bytes() / 2**30
        rows.append((frames, dataset.total_steps, disk_gb, plain, ahead, rss_gb))
    print(
        f"{'frames':>9}{'steps':>9}{'disk GB':>9}{'batch/s':>9}{'prefetch':>10}{'peak RSS GB':>13}"
    )
    for frames, steps, disk, plain, ahead, rss in rows:
        print(f"{frames:>9}{steps:>9}{disk:>9.1f}{plain:>9.1f}{ahead:>10.1f}{rss:>13.2f}")


if __name__ == "__main__":
    main()
