"""Action spaces of every kind, stored exactly and fed to the models as vectors.

Three kinds (:data:`KINDS`), each with a raw form (what the env takes and the dataset
stores) and a model form (what the world model and the actor see, float32 ``(..., A)``):

- ``box``: ``Box`` of shape ``(A,)``; raw float32 ``(..., A)``, model form the same.
- ``discrete``: ``Discrete(n, start)``; raw int64 ``(...)``, model form one-hot ``(..., n)``.
- ``multi_discrete``: ``MultiDiscrete(nvec, start)`` of ``K`` slots; raw int64
  ``(..., K)``, model form one one-hot per slot, concatenated: ``(..., sum(nvec))``.

A raw value ``v`` of a slot is its one-hot index ``v - start``; validation refuses values
outside a slot's ``[start, start + n)`` and names the value.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

KINDS = ("box", "discrete", "multi_discrete")


@dataclass(frozen=True)
class ActionSpec:
    """The kind and sizes of an action space.

    Attributes:
        kind: one of :data:`KINDS`.
        nvec: choices per slot (``(n,)`` for ``discrete``); the box's shape ``(A,)`` for
            ``box``.
        start: the smallest raw value of each slot (zeros for ``box``).
    """

    kind: str
    nvec: tuple[int, ...]
    start: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"action kind must be one of {KINDS}, got {self.kind!r}")
        nvec = tuple(int(n) for n in self.nvec)
        if not nvec or min(nvec) < 1:
            raise ValueError(f"action sizes must be >= 1, got {self.nvec!r}")
        if self.kind == "discrete" and len(nvec) != 1:
            raise ValueError(f"a discrete action has one slot, got sizes {self.nvec!r}")
        start = tuple(int(s) for s in self.start) if self.start else (0,) * len(nvec)
        if len(start) != len(nvec):
            raise ValueError(f"action start {self.start!r} does not match sizes {self.nvec!r}")
        object.__setattr__(self, "nvec", nvec)
        object.__setattr__(self, "start", start)

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_space(cls, space: gym.Space) -> ActionSpec:
        """The spec of a gymnasium space.

        Raises:
            TypeError: a space of another type, or a box / multi-discrete that is not 1-D.
        """
        if isinstance(space, gym.spaces.Discrete):
            return cls("discrete", (int(space.n),), (int(space.start),))
        if isinstance(space, gym.spaces.MultiDiscrete):
            if space.nvec.ndim != 1:
                raise TypeError(f"only 1-D MultiDiscrete action spaces are supported, got {space}")
            return cls("multi_discrete", tuple(space.nvec.tolist()), tuple(space.start.tolist()))
        if isinstance(space, gym.spaces.Box):
            if len(space.shape) != 1:
                raise TypeError(f"only 1-D Box action spaces are supported, got {space}")
            return cls("box", space.shape)
        raise TypeError(
            f"unsupported action space {space}: founder-gym takes Box, Discrete and MultiDiscrete"
        )

    @classmethod
    def from_dict(cls, record: Any, source: object = "an action record") -> ActionSpec:
        """The spec :meth:`to_dict` wrote.

        Raises:
            ValueError: not such a record (the message names ``source``).
        """
        if not isinstance(record, dict) or set(record) != {"kind", "nvec", "start"}:
            raise ValueError(f"{source}: an action record has kind, nvec and start, got {record!r}")
        try:
            return cls(str(record["kind"]), tuple(record["nvec"]), tuple(record["start"]))
        except (TypeError, ValueError) as error:
            raise ValueError(f"{source}: bad action record {record!r} ({error})") from error

    def to_dict(self) -> dict[str, Any]:
        """``{"kind", "nvec", "start"}`` (JSON)."""
        return {"kind": self.kind, "nvec": list(self.nvec), "start": list(self.start)}

    # -- sizes ----------------------------------------------------------------------------
    @property
    def discrete(self) -> bool:
        """Integer actions (``discrete`` or ``multi_discrete``)."""
        return self.kind != "box"

    @property
    def dim(self) -> int:
        """``A``, the model-facing size: the box's size, or ``sum(nvec)``."""
        return int(sum(self.nvec)) if self.discrete else int(self.nvec[0])

    @property
    def raw_shape(self) -> tuple[int, ...]:
        """One raw action's shape: ``()``, ``(K,)`` or ``(A,)``."""
        if self.kind == "discrete":
            return ()
        return (len(self.nvec),) if self.kind == "multi_discrete" else (self.dim,)

    @property
    def raw_dtype(self) -> type[np.generic]:
        """int64 for integer actions, else float32."""
        return np.int64 if self.discrete else np.float32

    def describe(self) -> str:
        """E.g. ``multi_discrete[3, 3]`` or ``box(2)``."""
        if self.kind == "box":
            return f"box({self.dim})"
        return f"{self.kind}{list(self.nvec)}"

    # -- conversions ----------------------------------------------------------------------
    def validate(self, actions: Any, where: object = "actions") -> np.ndarray:
        """Raw actions ``(N, *raw_shape)`` checked and cast to :attr:`raw_dtype`.

        Raises:
            ValueError: another shape, non-integer values for an integer space, or a value
                outside its slot's range (named with its row and slot).
        """
        values = np.asarray(actions)
        if values.shape[1:] != self.raw_shape:
            raise ValueError(
                f"{where}: actions of shape {values.shape[1:]}, {self.describe()} takes {self.raw_shape}"
            )
        if not self.discrete:
            return values.astype(np.float32)
        if values.size and not np.issubdtype(values.dtype, np.integer):
            whole = np.isfinite(values).all() and np.array_equal(values, np.round(values))
            if not whole:
                bad = values.reshape(-1)[np.flatnonzero(values != np.round(values))[:1]]
                raise ValueError(f"{where}: {self.describe()} actions must be integers, got {bad}")
        values = values.astype(np.int64)
        flat = values.reshape(len(values), -1)
        low = np.asarray(self.start)
        high = low + np.asarray(self.nvec)
        outside = (flat < low) | (flat >= high)
        if outside.any():
            row, slot = (int(i) for i in np.argwhere(outside)[0])
            raise ValueError(
                f"{where}: action value {int(flat[row, slot])} at row {row}, slot {slot} is "
                f"outside [{int(low[slot])}, {int(high[slot])}) of {self.describe()}"
            )
        return values

    def to_model(self, actions: np.ndarray) -> np.ndarray:
        """float32 ``(N, A)`` model form of raw actions ``(N, *raw_shape)`` (validated)."""
        values = self.validate(actions)
        if not self.discrete:
            return values
        flat = values.reshape(len(values), -1) - np.asarray(self.start)
        out = np.zeros((len(values), self.dim), np.float32)
        offsets = np.cumsum((0, *self.nvec[:-1]))
        rows = np.arange(len(values))[:, None]
        out[rows, flat + offsets] = 1.0
        return out

    def from_model(self, vectors: np.ndarray) -> np.ndarray:
        """Raw actions ``(N, *raw_shape)`` of model-form rows ``(N, A)`` (the argmax of each
        slot for integer kinds; a box's vectors as they are)."""
        vectors = np.asarray(vectors)
        if vectors.shape[-1] != self.dim:
            raise ValueError(
                f"model actions of size {vectors.shape[-1]}, {self.describe()} has {self.dim}"
            )
        if not self.discrete:
            return vectors.astype(np.float32)
        parts = np.split(vectors, np.cumsum(self.nvec)[:-1], axis=-1)
        index = np.stack([p.argmax(-1) for p in parts], -1) + np.asarray(self.start)
        index = index.astype(np.int64)
        return index[..., 0] if self.kind == "discrete" else index

    def space(self) -> gym.Space:
        """A gymnasium space of this spec (a box's bounds are ``[-1, 1]``)."""
        if self.kind == "discrete":
            return gym.spaces.Discrete(self.nvec[0], start=self.start[0])
        if self.kind == "multi_discrete":
            return gym.spaces.MultiDiscrete(list(self.nvec), start=list(self.start))
        return gym.spaces.Box(-1.0, 1.0, (self.dim,), np.float32)


def spec_of(space_or_spec: gym.Space | ActionSpec) -> ActionSpec:
    """An :class:`ActionSpec` from a space or a spec."""
    if isinstance(space_or_spec, ActionSpec):
        return space_or_spec
    return ActionSpec.from_space(space_or_spec)


def check_same(expected: ActionSpec, found: ActionSpec, where: object, what: str) -> None:
    """Raise ``ValueError`` when two specs differ (names both and ``where``/``what``)."""
    if expected != found:
        raise ValueError(
            f"{where}: {what} has actions {found.describe()} (start {list(found.start)}), "
            f"expected {expected.describe()} (start {list(expected.start)})"
        )
