"""One collected episode, in memory, before it is written.

Conventions (Minari's): an episode of ``N`` transitions has ``N + 1`` observations
``o_0 .. o_N`` and ``N`` actions, action ``a_t`` taken at ``o_t`` leading to ``o_{t+1}``.
Per observation row ``t`` we also keep ``is_first`` (t == 0), ``is_last`` (t == N),
``is_terminal`` (t == N and the episode terminated) and the privileged data: simulator
state and, for every task of the domain, the ground-truth reward and success received on
arriving at ``o_t`` (0 at ``t = 0``). FOUNDER's training never reads the privileged data.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Episode:
    """Arrays of one episode (``N`` transitions).

    Attributes:
        images: uint8 ``(N + 1, S, S, 3)``.
        actions: as the env took them: float32 ``(N, A)`` for a ``Box``, int64 ``(N,)`` for a
            ``Discrete``, int64 ``(N, K)`` for a ``MultiDiscrete`` of ``K`` slots.
        terminated: whether the episode ended in a terminal state (not a time limit).
        states: float32 ``(N + 1, D)`` privileged simulator features.
        task_rewards: task name -> float32 ``(N + 1,)`` ground-truth rewards.
        task_success: task name -> bool ``(N + 1,)``.
        source: what produced it, e.g. ``{"policy": "expert", "task": "cheetah-run"}``.
        seed: the reset seed, when known.
    """

    images: np.ndarray
    actions: np.ndarray
    terminated: bool
    states: np.ndarray
    task_rewards: dict[str, np.ndarray] = field(default_factory=dict)
    task_success: dict[str, np.ndarray] = field(default_factory=dict)
    source: dict[str, Any] = field(default_factory=dict)
    seed: int | None = None

    @property
    def length(self) -> int:
        """``N``, the number of transitions."""
        return len(self.actions)

    def validate(self) -> None:
        """Check shapes and dtypes.

        Raises:
            ValueError: naming the mismatching array.
        """
        n = self.length
        if self.images.dtype != np.uint8 or self.images.ndim != 4 or self.images.shape[-1] != 3:
            raise ValueError(
                f"episode images must be uint8 (N+1, S, S, 3), got {self.images.dtype} {self.images.shape}"
            )
        if len(self.images) != n + 1:
            raise ValueError(
                f"episode has {n} actions but {len(self.images)} images (expected {n + 1})"
            )
        if len(self.states) != n + 1:
            raise ValueError(f"episode has {len(self.states)} states (expected {n + 1})")
        for name, values in {**self.task_rewards, **self.task_success}.items():
            if len(values) != n + 1:
                raise ValueError(
                    f"episode's privileged {name!r} has {len(values)} rows (expected {n + 1})"
                )


class EpisodeBuilder:
    """Accumulates one episode step by step (used by the recording wrapper)."""

    def __init__(self, source: dict[str, Any], seed: int | None = None) -> None:
        self.source = source
        self.seed = seed
        self.images: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.states: list[np.ndarray] = []
        self.rewards: dict[str, list[float]] = {}
        self.success: dict[str, list[bool]] = {}

    def first(self, image: np.ndarray, state: np.ndarray, tasks: list[str]) -> None:
        """Record ``o_0``."""
        self.images.append(image)
        self.states.append(state)
        self.rewards = {t: [0.0] for t in tasks}
        self.success = {t: [False] for t in tasks}

    def add(
        self,
        action: Any,
        image: np.ndarray,
        state: np.ndarray,
        rewards: dict[str, float],
        success: dict[str, bool],
    ) -> None:
        """Record ``a_t`` and what arrived with ``o_{t+1}``."""
        self.actions.append(np.asarray(action))
        self.images.append(image)
        self.states.append(state)
        for task in self.rewards:
            self.rewards[task].append(float(rewards.get(task, 0.0)))
            self.success[task].append(bool(success.get(task, False)))

    def __len__(self) -> int:
        return len(self.actions)

    def build(self, terminated: bool) -> Episode:
        """The finished :class:`Episode`."""
        actions = np.stack(self.actions)
        actions = actions.astype(
            np.int64 if np.issubdtype(actions.dtype, np.integer) else np.float32
        )
        return Episode(
            images=np.stack(self.images),
            actions=actions,
            terminated=terminated,
            states=np.stack(self.states).astype(np.float32),
            task_rewards={t: np.asarray(v, np.float32) for t, v in self.rewards.items()},
            task_success={t: np.asarray(v, bool) for t, v in self.success.items()},
            source=dict(self.source),
            seed=self.seed,
        )
