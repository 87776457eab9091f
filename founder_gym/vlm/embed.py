"""Clip embeddings of every dataset step, computed once per VLM and stored beside the data.

For step ``t`` of an episode the clip is frames ``t-7 .. t`` (``F`` frames in general); the
first steps of an episode repeat its first frame. Embeddings are stored as
``DIR/embeddings/{vlm identity}/{episode}.safetensors`` (float16 ``(N + 1, dim)``) with a
``manifest.json`` of per-episode fingerprints: an episode whose file changed is embedded
again, new episodes are added, and another VLM (other weights) gets its own directory.
Processes embedding the same dataset with the same VLM take turns on a lock file (``.lock``
in the cache directory): the later one finds the episodes done and embeds nothing again.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import sys
from collections.abc import Iterator
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file
from tqdm import tqdm

from founder_gym.common.memory import release_freed_memory
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.storage import DATA_DIR, atomic_write_json
from founder_gym.vlm.base import VideoLanguageModel, clip_indices

__all__ = ["cache_dir", "clip_indices", "embed_dataset", "load_embeddings"]

EMBEDDINGS_DIR = "embeddings"
MANIFEST = "manifest.json"
LOCK = ".lock"


def _fingerprint(dataset: OfflineDataset, index: int) -> str:
    return dataset.episode_fingerprint(index)


def cache_dir(root: str | Path, identity: str) -> Path:
    """Where the embeddings of one VLM identity live."""
    return Path(root) / EMBEDDINGS_DIR / identity


def embed_dataset(
    root: str | Path, vlm: VideoLanguageModel, progress: bool = True
) -> tuple[Path, int]:
    """Embed every step of the dataset at ``root`` (only what is missing or outdated).

    Returns:
        The cache directory and the number of episodes embedded by this call.
    """
    dataset = OfflineDataset(root)
    out = cache_dir(root, vlm.identity)
    out.mkdir(parents=True, exist_ok=True)
    with _exclusive(out / LOCK):
        manifest_path = out / MANIFEST
        manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
        episodes = manifest.get("episodes", {})
        todo = [i for i in range(len(dataset)) if episodes.get(str(i)) != _fingerprint(dataset, i)]
        total = int(sum(dataset.lengths[i] + 1 for i in todo))
        bar = tqdm(
            total=total,
            desc=f"embed {Path(root).name} with {vlm.identity}",
            unit="clip",
            disable=not progress,
        )
        for i in todo:
            images = dataset.images(i)
            embedding = vlm.embed_steps(images)
            bar.update(len(images))
            save_file({"embedding": embedding.to(torch.float16)}, str(out / f"{i}.safetensors"))
            episodes[str(i)] = _fingerprint(dataset, i)
            manifest = {
                "vlm": vlm.identity,
                "dim": vlm.dim,
                "frames": vlm.frames_per_clip,
                "episodes": episodes,
            }
            atomic_write_json(manifest_path, manifest)
            release_freed_memory()  # else the heap grows 50 to 70 MiB an episode
        bar.close()
    return out, len(todo)


@contextlib.contextmanager
def _exclusive(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``path`` (released when the process dies, too)."""
    with open(path, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            print(f"waiting for another process embedding into {path.parent}", file=sys.stderr)
            fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def load_embeddings(root: str | Path, identity: str) -> list[torch.Tensor]:
    """The cached embeddings, one float32 ``(N + 1, dim)`` tensor per episode.

    Raises:
        FileNotFoundError: nothing cached for this VLM, or the cache is out of date.
    """
    dataset = OfflineDataset(root)
    out = cache_dir(root, identity)
    manifest_path = out / MANIFEST
    if not manifest_path.exists():
        raise FileNotFoundError(
            f"no embeddings of {Path(root) / DATA_DIR} for {identity}; run `founder-gym embed {root}`"
        )
    episodes = json.loads(manifest_path.read_text())["episodes"]
    stale = [i for i in range(len(dataset)) if episodes.get(str(i)) != _fingerprint(dataset, i)]
    if stale:
        raise FileNotFoundError(
            f"embeddings in {out} are out of date for {len(stale)} episodes (first: {stale[0]}); run `founder-gym embed {root}`"
        )
    return [
        load_file(str(out / f"{i}.safetensors"))["embedding"].float() for i in range(len(dataset))
    ]
