"""Reading datasets without loading them: memory-mapped Arrow episodes behind an LRU cache.

Step convention for training (DreamerV3's): step ``t`` of an episode holds the image
``o_t``, the action that led to it (``a_{t-1}``, zeros at ``t = 0``), ``is_first``,
``is_last`` and ``is_terminal``. An episode of ``N`` transitions has ``N + 1`` steps.

Actions: :meth:`OfflineDataset.actions` gives them raw, as stored (float32 ``(N, A)``,
int64 ``(N,)`` or int64 ``(N, K)``); :meth:`OfflineDataset.steps` gives the model form
(float32 ``(L, A)``: one-hot per slot for integer actions, ``A = sum(nvec)``; see
:class:`~founder_gym.common.actions.ActionSpec`).
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pyarrow as pa
from minari.serialization import deserialize_space

from founder_gym.common.actions import ActionSpec
from founder_gym.data.storage import (
    DATA_DIR,
    EPISODE_FILE,
    FORMAT_VERSION,
    METADATA_FILE,
    PRIVILEGED,
    DatasetError,
    read_json,
)

DEFAULT_OPEN_EPISODES = 256


class OfflineDataset:
    """A founder-gym dataset directory, read-only.

    Args:
        root: the dataset directory (holding ``data/``).
        max_open_episodes: memory maps kept open at once (the rest are reopened on demand).

    Raises:
        DatasetError: missing or corrupt metadata, or not a founder-gym dataset.
    """

    def __init__(self, root: str | Path, max_open_episodes: int = DEFAULT_OPEN_EPISODES) -> None:
        self.root = Path(root)
        self.data = self.root / DATA_DIR
        meta_path = self.data / METADATA_FILE
        self.metadata = read_json(meta_path)
        founder = self.metadata.get("founder")
        if not founder or founder.get("format_version") != FORMAT_VERSION:
            raise DatasetError(f"{meta_path}: not a founder-gym dataset of format {FORMAT_VERSION}")
        self.domain: str = founder["domain"]
        self.image_size: int = int(founder["image_size"])
        try:
            self.action_space: gym.Space = deserialize_space(self.metadata["action_space"])
            self.action_spec = ActionSpec.from_space(self.action_space)
        except (KeyError, TypeError, ValueError) as error:
            raise DatasetError(f"{meta_path}: unreadable action space ({error})") from error
        self.discrete = self.action_spec.discrete
        self.action_dim = self.action_spec.dim
        count = int(self.metadata["total_episodes"])
        self.episode_meta = [read_json(self.data / str(i) / METADATA_FILE) for i in range(count)]
        self.lengths = np.array([int(m["total_steps"]) for m in self.episode_meta], np.int64)
        self._tables: OrderedDict[int, pa.Table] = OrderedDict()
        self._max_open = max_open_episodes

    def __len__(self) -> int:
        return len(self.lengths)

    @property
    def total_steps(self) -> int:
        """Transitions in the dataset (``sum N``)."""
        return int(self.lengths.sum())

    def check_compatible(
        self,
        domain: str,
        image_size: int | None = None,
        action_dim: int | None = None,
        actions: ActionSpec | None = None,
    ) -> None:
        """Raise :class:`DatasetError` when the dataset does not fit an agent's domain, image
        size, model action size or action space (``actions``: kind, sizes and start)."""
        where = self.data / METADATA_FILE
        if domain != self.domain:
            raise DatasetError(
                f"{where}: dataset of domain {self.domain!r}, the agent's is {domain!r}"
            )
        if image_size is not None and image_size != self.image_size:
            raise DatasetError(
                f"{where}: images are {self.image_size}px, the agent expects {image_size}px"
            )
        if action_dim is not None and action_dim != self.action_dim:
            raise DatasetError(
                f"{where}: action dimension {self.action_dim}, the agent expects {action_dim}"
            )
        if actions is not None and actions != self.action_spec:
            raise DatasetError(
                f"{where}: actions {self.action_spec.describe()} (start "
                f"{list(self.action_spec.start)}), the agent's are {actions.describe()} "
                f"(start {list(actions.start)})"
            )

    def _table(self, index: int) -> pa.Table:
        table = self._tables.get(index)
        if table is not None:
            self._tables.move_to_end(index)
            return table
        path = self.data / str(index) / EPISODE_FILE
        try:
            table = pa.ipc.open_file(pa.memory_map(str(path), "r")).read_all()
        except (OSError, pa.ArrowInvalid) as error:
            raise DatasetError(f"{path}: unreadable episode file ({error})") from error
        expected = int(self.lengths[index]) + 1
        if table.num_rows != expected:
            raise DatasetError(f"{path}: {table.num_rows} rows, its metadata says {expected}")
        self._tables[index] = table
        if len(self._tables) > self._max_open:
            self._tables.popitem(last=False)
        return table

    def _column(self, index: int, name: str) -> pa.Array:
        column = self._table(index).column(name)
        return column.chunk(0) if column.num_chunks == 1 else column.combine_chunks()

    def images(self, index: int) -> np.ndarray:
        """uint8 ``(N + 1, S, S, 3)``, a read-only view of the memory map."""
        flat = self._column(index, "observations").field("image")
        size = self.image_size
        if flat.type.list_size != size * size * 3:
            raise DatasetError(
                f"{self.data / str(index) / EPISODE_FILE}: images of {flat.type.list_size} values, expected {size}x{size}x3"
            )
        values = flat.values.to_numpy(zero_copy_only=True)
        return values.reshape(len(flat), size, size, 3)

    def actions(self, index: int) -> np.ndarray:
        """Taken actions ``a_0 .. a_{N-1}``, raw as stored: float32 ``(N, A)`` (``Box``),
        int64 ``(N,)`` (``Discrete``) or int64 ``(N, K)`` (``MultiDiscrete``).

        Raises:
            DatasetError: stored actions that do not fit the dataset's action space.
        """
        column = self._column(index, "actions")
        spec = self.action_spec
        where = self.data / str(index) / EPISODE_FILE
        if spec.kind == "discrete":
            values = column.to_numpy(zero_copy_only=False)
        else:
            values = column.values.to_numpy(zero_copy_only=False).reshape(len(column), -1)
        try:
            return spec.validate(values[:-1], where)
        except ValueError as error:
            raise DatasetError(str(error)) from error

    def model_actions(self, index: int) -> np.ndarray:
        """Taken actions in the model form, float32 ``(N, A)`` (one-hot per slot)."""
        return self.action_spec.to_model(self.actions(index))

    def privileged(self, index: int) -> dict[str, np.ndarray]:
        """Privileged data (never for FOUNDER's training): ``state``, ``reward/{task}``, ``success/{task}``."""
        infos = self._column(index, "infos")
        out: dict[str, np.ndarray] = {}
        for i, field in enumerate(infos.type):
            if not field.name.startswith(f"{PRIVILEGED}/"):
                continue
            array = infos.field(i)
            key = field.name[len(PRIVILEGED) + 1 :]
            if pa.types.is_fixed_size_list(field.type):
                out[key] = array.values.to_numpy(zero_copy_only=False).reshape(len(array), -1)
            else:
                out[key] = array.to_numpy(zero_copy_only=False)
        return out

    def steps(self, index: int, start: int = 0, length: int | None = None) -> dict[str, np.ndarray]:
        """Steps ``start .. start + length - 1`` of one episode, in the training convention.

        Returns:
            ``image`` uint8 ``(L, S, S, 3)``, ``action`` float32 ``(L, A)`` (integer actions
            one-hot per slot, ``A = sum(nvec)``), ``is_first``, ``is_last``,
            ``is_terminal`` bool ``(L,)``.
        """
        n = int(self.lengths[index])
        length = n + 1 - start if length is None else length
        if start < 0 or length < 1 or start + length > n + 1:
            raise IndexError(
                f"steps {start}..{start + length - 1} outside episode {index} of {n + 1} steps"
            )
        rows = np.arange(start, start + length)
        taken = self.model_actions(index)
        previous = np.zeros((length, self.action_dim), np.float32)
        has_prev = rows > 0
        previous[has_prev] = taken[rows[has_prev] - 1]
        terminated = bool(self.episode_terminated(index))
        return {
            "image": np.asarray(self.images(index)[start : start + length]),
            "action": previous,
            "is_first": rows == 0,
            "is_last": rows == n,
            "is_terminal": (rows == n) & terminated,
        }

    def episode_terminated(self, index: int) -> bool:
        """Whether episode ``index`` ended in a terminal state."""
        terminations = self._column(index, "terminations").to_numpy(zero_copy_only=False)
        return bool(terminations.any())

    def source(self, index: int) -> dict[str, Any]:
        """What produced episode ``index`` (policy, task)."""
        return self.episode_meta[index].get("source", {})

    def episode_fingerprint(self, index: int) -> str:
        """A string that changes when episode ``index``'s file changes (length, size, mtime):
        caches derived from the episode (embeddings, encoded states) compare it."""
        path = self.data / str(index) / EPISODE_FILE
        stat = path.stat()
        return f"{int(self.lengths[index])}:{stat.st_size}:{stat.st_mtime_ns}"

    def content_digest(self) -> dict[str, Any]:
        """What identifies the dataset's content, not its files: episodes, steps and a
        SHA-256 over the set of episodes (each one's length, source and taken actions; the
        pixels follow from them), whatever their order (collection workers write episodes
        in the order they end). Two collections of one recipe with the same seeds give the
        same digest; results made from one dataset are checked against it."""
        import hashlib

        episodes = []
        for i in range(len(self)):
            one = hashlib.sha256(
                f"{int(self.lengths[i])}:{sorted(self.source(i).items())}".encode()
            )
            one.update(np.ascontiguousarray(self.actions(i)).tobytes())
            episodes.append(one.hexdigest())
        digest = hashlib.sha256("".join(sorted(episodes)).encode()).hexdigest()
        return {"episodes": len(self), "steps": self.total_steps, "sha256": digest}

    def disk_bytes(self) -> int:
        """Size of the dataset's files."""
        return sum(p.stat().st_size for p in self.data.rglob("*") if p.is_file())

    def validate(self) -> None:
        """Open every episode file and check its rows and image size (reads headers only)."""
        for i in range(len(self)):
            self.images(i)
            self.actions(i)
