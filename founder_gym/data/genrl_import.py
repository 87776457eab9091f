"""Import GenRL's public dataset layout into a founder-gym dataset.

GenRL (and DreamerV3-style replay buffers) store one episode per file,
``{idx}-{timestamp}-{uuid}-{length}.npz``, with ``observation`` uint8 ``(T, 3, H, W)``,
``action`` ``(T, A)`` (the action that led to each step: row 0 is padding),
``is_first``, ``is_last`` and ``is_terminal`` ``(T,)``. Files may hold several episodes
back to back (``is_first`` marks each start); each becomes one episode here, with source
``{"policy": "genrl-import", "task": <--task>}``.
"""

from __future__ import annotations

import re
import zipfile
from collections.abc import Iterator
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from founder_gym.data.episode import Episode
from founder_gym.data.storage import DatasetError, DatasetWriter
from founder_gym.tasks import get_task

FILE_PATTERN = re.compile(r"^(\d+)-(\d+T\d+|\d+)-([0-9a-f]+)-(\d+)\.npz$")
REQUIRED_KEYS = ("observation", "action", "is_first", "is_last", "is_terminal")


def genrl_files(source: Path) -> list[Path]:
    """The episode files of a GenRL directory, sorted by index.

    Raises:
        DatasetError: no file of GenRL's naming pattern.
    """
    files = sorted(
        (p for p in Path(source).rglob("*.npz") if FILE_PATTERN.match(p.name)),
        key=lambda p: int(FILE_PATTERN.match(p.name).group(1)),
    )
    if not files:
        raise DatasetError(
            f"{source}: no GenRL episode files ({{idx}}-{{ts}}-{{uuid}}-{{len}}.npz)"
        )
    return files


def _load(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise DatasetError(f"{path}: unreadable npz file ({error})") from error
    missing = [k for k in REQUIRED_KEYS if k not in arrays]
    if missing:
        raise DatasetError(f"{path}: missing arrays {missing}")
    obs = arrays["observation"]
    if obs.dtype != np.uint8 or obs.ndim != 4 or obs.shape[1] != 3:
        raise DatasetError(
            f"{path}: observation must be uint8 (T, 3, H, W), got {obs.dtype} {obs.shape}"
        )
    return arrays


def split_episodes(path: Path, task: str) -> Iterator[Episode]:
    """The episodes of one GenRL file."""
    arrays = _load(path)
    images = np.ascontiguousarray(arrays["observation"].transpose(0, 2, 3, 1))
    actions = np.asarray(arrays["action"], np.float32)
    first = np.asarray(arrays["is_first"], bool)
    terminal = np.asarray(arrays["is_terminal"], bool)
    starts = np.flatnonzero(first)
    if len(starts) == 0 or starts[0] != 0:
        starts = np.concatenate([[0], starts[starts != 0]])
    bounds = [*starts[1:], len(images)]
    for begin, end in zip(starts, bounds, strict=True):
        if end - begin < 2:
            continue
        n = end - begin - 1
        yield Episode(
            images=images[begin:end],
            actions=actions[begin + 1 : end],  # GenRL's row t holds a_{t-1}
            terminated=bool(terminal[end - 1]),
            states=np.zeros((n + 1, 0), np.float32),
            source={"policy": "genrl-import", "task": task, "file": path.name},
        )


def import_genrl(source: str | Path, out: str | Path, task: str, progress: bool = True) -> int:
    """Convert every GenRL episode under ``source`` into the dataset at ``out``.

    Args:
        source: a directory of GenRL episode files.
        out: the founder-gym dataset directory (created or appended to).
        task: the task the data belongs to (sets the domain), e.g. ``"walker-run"``.

    Returns:
        The number of transitions imported.

    Raises:
        DatasetError: unreadable files, wrong shapes, or a mismatch with an existing dataset;
            files are checked before anything is written.
    """
    spec = get_task(task)
    files = genrl_files(Path(source))
    first = _load(files[0])
    size = first["observation"].shape[-1]
    action_dim = first["action"].shape[-1]
    for path in files[1:]:  # check everything before writing anything
        arrays = _load(path)
        if (
            arrays["observation"].shape[-2:] != (size, size)
            or arrays["action"].shape[-1] != action_dim
        ):
            raise DatasetError(
                f"{path}: observation {arrays['observation'].shape[1:]} / action dim {arrays['action'].shape[-1]} differ from {files[0].name}"
            )
    writer = DatasetWriter.open(
        out, spec.domain, size, gym.spaces.Box(-1.0, 1.0, (action_dim,), np.float32)
    )
    total = 0
    for path in tqdm(files, desc="import GenRL", unit="file", disable=not progress):
        for episode in split_episodes(path, spec.name):
            writer.write(episode)
            total += episode.length
    return total
