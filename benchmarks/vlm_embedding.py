"""Clip-embedding throughput of the VLM backends on this machine.

Usage: ``python benchmarks/vlm_embedding.py [--clips 512] [--mini-weights PATH]``

Prints clips/s (8 frames of 64x64 each) for ``mini`` (the shipped weights, or a randomly
initialised model of the default size: throughput does not depend on the values) and for a
tiny randomly initialised ``xclip`` saved to a temporary directory (the loading and
preprocessing path of the real backend, 224x224 resizing included).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from founder_gym.vlm import load_vlm
from founder_gym.vlm.mini import SHIPPED_WEIGHTS, MiniConfig, MiniVLMModel, save_mini
from founder_gym.vlm.tiny_models import save_tiny_xclip


def clips_per_second(vlm, clips: np.ndarray) -> float:
    """Embedding throughput, after one warm-up batch."""
    vlm.embed_video(clips[: vlm.batch_size], progress=False)
    start = time.perf_counter()
    vlm.embed_video(clips, progress=False)
    return len(clips) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--clips", type=int, default=512)
    parser.add_argument("--mini-weights", help="mini weights (default: shipped, else random)")
    args = parser.parse_args()
    clips = np.random.default_rng(0).integers(0, 256, (args.clips, 8, 64, 64, 3), dtype=np.uint8)
    with tempfile.TemporaryDirectory() as tmp:
        weights = args.mini_weights or (SHIPPED_WEIGHTS if SHIPPED_WEIGHTS.exists() else None)
        label = "mini" if weights else "mini (random weights)"
        if weights is None:
            weights = save_mini(MiniVLMModel(MiniConfig()), Path(tmp) / "mini.safetensors")
        rows = [(label, clips_per_second(load_vlm("mini", weights=weights), clips))]
        xclip = load_vlm(
            "xclip",
            model_id_or_path=str(save_tiny_xclip(Path(tmp) / "xclip")),
            local_files_only=True,
        )
        rows.append(("xclip (tiny, 224px input)", clips_per_second(xclip, clips)))
    print(f"{'backend':<28}{'clips/s':>10}")
    for name, rate in rows:
        print(f"{name:<28}{rate:>10.1f}")


if __name__ == "__main__":
    main()
