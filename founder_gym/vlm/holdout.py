"""The mini VLM's held-out split: the episodes of a dataset it never trains on, and that its
evaluation (``founder-gym vlm eval``) scores it on.

A dataset is recorded in parts (a recipe: random, exploration, and each task's expert at
its early, middle and final checkpoints). Two rules pick its held-out episodes:

- ``per-source`` (models trained since 2026-12-21): every ``every``-th episode *of each
  part* (episodes grouped by their source's policy, task and stage, in recording order), so
  every part of at least ``every`` episodes has held-out episodes in proportion;
- ``every`` (the rule before): every ``every``-th episode of the whole dataset. It can miss
  a part: the stickman dataset of 2026-12-20 held out no episode of its final runner, so
  the zero-shot classification of "run" saw only the runner's early and middle clips.

A model records its rule in its weights' metadata (``holdout``); weights without one were
trained under ``every`` with ``every = 10``, and are evaluated on that split.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np

from founder_gym.data.dataset import OfflineDataset

RULES = ("per-source", "every")
METADATA_KEY = "holdout"
LEGACY_EVERY = 10  # the split of weights that record none


@dataclass(frozen=True)
class Holdout:
    """Which episodes are held out: every ``every``-th by ``rule`` (one of :data:`RULES`)."""

    every: int = 10
    rule: str = "per-source"

    def __post_init__(self) -> None:
        if isinstance(self.every, bool) or not isinstance(self.every, int) or self.every < 2:
            raise ValueError(f"Holdout.every must be an int >= 2, got {self.every!r}")
        if self.rule not in RULES:
            raise ValueError(f"Holdout.rule must be one of {RULES}, got {self.rule!r}")

    def mask(self, dataset: OfflineDataset) -> np.ndarray:
        """Boolean ``(E,)`` over the dataset's episodes: True where held out."""
        count = len(dataset)
        if self.rule == "every":
            return np.arange(count) % self.every == self.every - 1
        held = np.zeros(count, dtype=bool)
        seen: dict[tuple[str, ...], int] = {}
        for i in range(count):
            source = dataset.source(i)
            part = tuple(str(source.get(k, "")) for k in ("policy", "task", "stage"))
            rank = seen.get(part, 0)
            seen[part] = rank + 1
            held[i] = rank % self.every == self.every - 1
        return held

    def describe(self) -> str:
        """Words for tables: ``every 10th episode of each part`` and the like."""
        where = "of each recipe part" if self.rule == "per-source" else "of the dataset"
        return f"every {self.every}th episode {where}"

    def to_metadata(self) -> dict[str, str]:
        """The weights' metadata entry that records this split."""
        return {METADATA_KEY: json.dumps(asdict(self))}

    @classmethod
    def of_weights(cls, metadata: Mapping[str, str] | None) -> Holdout:
        """The split recorded in a model's weights metadata (the legacy split without one).

        Raises:
            ValueError: a recorded split that does not parse or is not valid.
        """
        if not metadata or METADATA_KEY not in metadata:
            return cls(every=LEGACY_EVERY, rule="every")
        try:
            return cls(**json.loads(metadata[METADATA_KEY]))
        except (TypeError, json.JSONDecodeError) as error:
            raise ValueError(
                f"weights metadata {METADATA_KEY!r} = {metadata[METADATA_KEY]!r} is not a "
                f"held-out split: {error}"
            ) from error
