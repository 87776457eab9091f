"""On-disk datasets: Minari's Arrow layout, written crash-safe, read memory-mapped.

A dataset directory ``DIR`` holds ``DIR/data/``, a Minari dataset that ``minari`` opens
(``minari.MinariDataset("DIR/data")``, or ``minari.load_dataset(DIR.name)`` with
``MINARI_DATASETS_PATH=DIR.parent`` when ``DIR.name`` is an id such as
``cpu-small-cheetah-v0``):

- ``data/metadata.json``: Minari's dataset metadata (``data_format="arrow"``,
  ``jpeg_encoding=False``: lossless uint8 pixels) plus a ``founder`` entry (domain, image
  size, format version).
- ``data/{id}/part-0.arrow``: one episode as an uncompressed Arrow IPC file with ``N + 1``
  rows: ``observations.image`` (uint8 ``S*S*3`` per row), ``actions`` (exactly as the env
  took them: float32 ``A`` per row for a ``Box``, one int64 for a ``Discrete``, int64 ``K``
  per row for a ``MultiDiscrete`` of ``K`` slots; the last row is padding), ``rewards`` (all zero: the dataset is reward-free), ``terminations``,
  ``truncations`` and ``infos`` (``is_first``, ``is_last``, ``is_terminal`` and the
  privileged ``privileged/state``, ``privileged/reward/{task}``,
  ``privileged/success/{task}``).
- ``data/{id}/metadata.json``: the episode's length, seed and source (policy, task).

Crash safety: an episode is written into a hidden ``.{id}.partial`` directory and renamed
into place in one step, and every metadata file is replaced atomically, so a killed
collector leaves the finished episodes readable; :meth:`DatasetWriter.open` removes
unfinished leftovers and recounts the totals before appending.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pyarrow as pa
from minari.serialization import deserialize_space, serialize_space

from founder_gym.common.actions import ActionSpec
from founder_gym.data.episode import Episode

FORMAT_VERSION = 1
DATA_DIR = "data"
METADATA_FILE = "metadata.json"
EPISODE_FILE = "part-0.arrow"
PARTIAL_PREFIX = "."
PARTIAL_SUFFIX = ".partial"
MINARI_VERSION = "0.5.4"
PRIVILEGED = "privileged"


class DatasetError(ValueError):
    """A dataset on disk is missing, corrupt, or does not match what it is used for."""


def atomic_write_json(path: Path, payload: dict[str, Any]) -> None:
    """Write JSON to ``path`` through a temporary file and an atomic rename."""
    tmp = path.with_name(f"{PARTIAL_PREFIX}{path.name}.tmp")
    with open(tmp, "w") as f:
        json.dump(payload, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_json(path: Path) -> dict[str, Any]:
    """Read a JSON file, or raise :class:`DatasetError` naming it."""
    try:
        with open(path) as f:
            return json.load(f)
    except FileNotFoundError as error:
        raise DatasetError(f"{path}: missing") from error
    except json.JSONDecodeError as error:
        raise DatasetError(f"{path}: corrupt JSON ({error})") from error


def dataset_id_for(root: Path) -> str:
    """The Minari dataset id of ``root``: its name, with ``-v0`` added when unversioned."""
    name = root.name
    stem, _, version = name.rpartition("-v")
    return name if stem and version.isdigit() else f"{name}-v0"


def _fixed_list(values: np.ndarray) -> pa.FixedSizeListArray:
    flat = np.ascontiguousarray(values).reshape(len(values), -1)
    return pa.FixedSizeListArray.from_arrays(pa.array(flat.reshape(-1)), flat.shape[1])


def _shape_field(name: str, array: pa.Array, shape: tuple[int, ...]) -> pa.Field:
    return pa.field(name, array.type, metadata={"shape": ",".join(str(s) for s in shape)})


def encode_episode(episode: Episode, action_space: gym.Space) -> pa.Table:
    """The Arrow table of one episode (``N + 1`` rows, Minari's column layout)."""
    n = episode.length
    observations = pa.StructArray.from_arrays([_fixed_list(episode.images)], names=["image"])
    spec = ActionSpec.from_space(action_space)
    taken = spec.validate(episode.actions)
    pad = np.asarray(spec.start if spec.discrete else 0, spec.raw_dtype)  # a valid action
    padded = np.concatenate([taken, np.broadcast_to(pad, (1, *spec.raw_shape))])
    actions = pa.array(padded) if spec.kind == "discrete" else _fixed_list(padded)
    terminations = np.zeros(n + 1, bool)
    truncations = np.zeros(n + 1, bool)
    terminations[n - 1] = episode.terminated
    truncations[n - 1] = not episode.terminated
    rows = np.arange(n + 1)
    info_arrays = [
        pa.array(rows == 0),
        pa.array(rows == n),
        pa.array((rows == n) & episode.terminated),
    ]
    info_fields = [pa.field(k, pa.bool_()) for k in ("is_first", "is_last", "is_terminal")]
    if episode.states.shape[1] > 0:  # imported data may have no simulator state
        state = _fixed_list(episode.states)
        info_arrays.append(state)
        info_fields.append(_shape_field(f"{PRIVILEGED}/state", state, episode.states.shape[1:]))
    for task, values in sorted(episode.task_rewards.items()):
        info_arrays.append(pa.array(values.astype(np.float32)))
        info_fields.append(pa.field(f"{PRIVILEGED}/reward/{task}", pa.float32()))
    for task, values in sorted(episode.task_success.items()):
        info_arrays.append(pa.array(values.astype(bool)))
        info_fields.append(pa.field(f"{PRIVILEGED}/success/{task}", pa.bool_()))
    infos = pa.StructArray.from_arrays(info_arrays, fields=info_fields)
    return pa.table(
        {
            "observations": observations,
            "actions": actions,
            "rewards": pa.array(np.zeros(n + 1)),
            "terminations": pa.array(terminations),
            "truncations": pa.array(truncations),
            "infos": infos,
        }
    )


def dataset_spaces(image_size: int, action_space: gym.Space) -> tuple[gym.Space, gym.Space]:
    """The stored observation space (pixels only) and action space."""
    image = gym.spaces.Box(0, 255, (image_size, image_size, 3), np.uint8)
    return gym.spaces.Dict({"image": image}), action_space


class DatasetWriter:
    """Appends episodes to a dataset directory, crash-safe.

    Use :meth:`open`, which creates the dataset or checks that an existing one matches.
    """

    def __init__(self, root: Path, metadata: dict[str, Any], action_space: gym.Space) -> None:
        self.root = Path(root)
        self.data = self.root / DATA_DIR
        self.metadata = metadata
        self.action_space = action_space
        self.actions = ActionSpec.from_space(action_space)

    @classmethod
    def open(
        cls, root: str | Path, domain: str, image_size: int, action_space: gym.Space
    ) -> DatasetWriter:
        """Create ``root`` or reopen it for appending.

        Raises:
            DatasetError: an existing dataset of another domain, image size or action space
                (nothing on disk is changed then), or an action space of a kind the
                datasets do not store.
        """
        root = Path(root)
        try:
            ActionSpec.from_space(action_space)
        except TypeError as error:
            raise DatasetError(f"{root}: {error}") from error
        data = root / DATA_DIR
        obs_space, act_space = dataset_spaces(image_size, action_space)
        meta_path = data / METADATA_FILE
        if meta_path.exists():
            metadata = read_json(meta_path)
            found = metadata.get("founder", {})
            if found.get("domain") != domain:
                raise DatasetError(
                    f"{meta_path}: dataset of domain {found.get('domain')!r}, not {domain!r}"
                )
            if found.get("image_size") != image_size:
                raise DatasetError(
                    f"{meta_path}: image size {found.get('image_size')}, not {image_size}"
                )
            stored = deserialize_space(metadata["action_space"])
            if stored != act_space:
                raise DatasetError(f"{meta_path}: action space {stored}, not {act_space}")
            writer = cls(root, metadata, act_space)
            writer.recover()
            return writer
        data.mkdir(parents=True, exist_ok=True)
        metadata = {
            "dataset_id": dataset_id_for(root),
            "total_episodes": 0,
            "total_steps": 0,
            "data_format": "arrow",
            "jpeg_encoding": False,
            "observation_space": serialize_space(obs_space),
            "action_space": serialize_space(act_space),
            "minari_version": MINARI_VERSION,
            "algorithm_name": "founder-gym collect",
            "founder": {
                "format_version": FORMAT_VERSION,
                "domain": domain,
                "image_size": image_size,
            },
        }
        atomic_write_json(meta_path, metadata)
        return cls(root, metadata, act_space)

    def recover(self) -> None:
        """Drop unfinished episodes and recount totals from the finished ones."""
        for leftover in self.data.glob(f"{PARTIAL_PREFIX}*"):
            if leftover.is_dir():
                shutil.rmtree(leftover)
            else:
                leftover.unlink()
        count, steps = 0, 0
        while (self.data / str(count) / METADATA_FILE).exists():
            steps += int(read_json(self.data / str(count) / METADATA_FILE)["total_steps"])
            count += 1
        for stray in self.data.iterdir():  # a gap left by an unfinished rename
            if stray.is_dir() and stray.name.isdigit() and int(stray.name) >= count:
                shutil.rmtree(stray)
        if (count, steps) != (self.metadata["total_episodes"], self.metadata["total_steps"]):
            self.metadata.update(total_episodes=count, total_steps=steps)
            atomic_write_json(self.data / METADATA_FILE, self.metadata)

    def check(self, episode: Episode) -> None:
        """Check an episode against the dataset's spaces.

        Raises:
            DatasetError: wrong image shape, action shape or an action outside the space
                (the message names the value).
        """
        episode.validate()
        size = self.metadata["founder"]["image_size"]
        if episode.images.shape[1:] != (size, size, 3):
            raise DatasetError(
                f"{self.root}: images of shape {episode.images.shape[1:]}, dataset stores {(size, size, 3)}"
            )
        try:
            self.actions.validate(episode.actions, f"{self.root}: episode {episode.source}")
        except ValueError as error:
            raise DatasetError(str(error)) from error

    def write(self, episode: Episode) -> int:
        """Append one finished episode; return its id."""
        self.check(episode)
        episode_id = int(self.metadata["total_episodes"])
        partial = self.data / f"{PARTIAL_PREFIX}{episode_id}{PARTIAL_SUFFIX}"
        if partial.exists():
            shutil.rmtree(partial)
        partial.mkdir()
        table = encode_episode(episode, self.action_space)
        with (
            pa.OSFile(str(partial / EPISODE_FILE), "wb") as sink,
            pa.ipc.new_file(sink, table.schema) as out,
        ):
            out.write_table(table)
        episode_meta = {"id": episode_id, "total_steps": episode.length, "source": episode.source}
        if episode.seed is not None:
            episode_meta["seed"] = int(episode.seed)
        atomic_write_json(partial / METADATA_FILE, episode_meta)
        os.replace(partial, self.data / str(episode_id))
        self.metadata["total_episodes"] = episode_id + 1
        self.metadata["total_steps"] = int(self.metadata["total_steps"]) + episode.length
        atomic_write_json(self.data / METADATA_FILE, self.metadata)
        return episode_id


def iter_episode_metadata(root: str | Path) -> Iterator[dict[str, Any]]:
    """The per-episode metadata of a dataset, in id order."""
    data = Path(root) / DATA_DIR
    total = int(read_json(data / METADATA_FILE)["total_episodes"])
    for i in range(total):
        yield read_json(data / str(i) / METADATA_FILE)


def steps_by_source(root: str | Path) -> dict[tuple[str, str], int]:
    """Transitions per ``(policy, task)`` source already in a dataset (empty if none)."""
    if not (Path(root) / DATA_DIR / METADATA_FILE).exists():
        return {}
    counts: dict[tuple[str, str], int] = {}
    for meta in iter_episode_metadata(root):
        key = (meta["source"].get("policy", "?"), meta["source"].get("task", "?"))
        counts[key] = counts.get(key, 0) + int(meta["total_steps"])
    return counts
