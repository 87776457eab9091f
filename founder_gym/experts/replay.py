"""The replay buffer of expert training, kept on disk in append-only chunks.

``RUN/replay/{start:09d}.safetensors`` holds the transitions ``[start, start + chunk)``:
``state`` ``(C, D)``, ``action`` ``(C, A)``, ``reward`` ``(C,)``, ``next_state`` ``(C, D)``
and ``not_done`` ``(C,)``. A chunk is written once, atomically, when it is full and before
the checkpoint that counts it, so a run killed at any moment resumes with every transition
its checkpoint had.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from safetensors.numpy import load_file, save_file

from founder_gym.common.errors import CheckpointError
from founder_gym.experts.sac import Batch

REPLAY_DIR = "replay"
FIELDS = ("state", "action", "reward", "next_state", "not_done")


class ReplayBuffer:
    """Transitions ``0 .. size - 1`` of a run, in preallocated float32 arrays.

    Args:
        capacity: transitions it can hold (the run's env steps).
        state_dim: ``D``.
        action_dim: ``A``.
    """

    def __init__(self, capacity: int, state_dim: int, action_dim: int) -> None:
        self.capacity = capacity
        self.data = {
            "state": np.zeros((capacity, state_dim), np.float32),
            "action": np.zeros((capacity, action_dim), np.float32),
            "reward": np.zeros(capacity, np.float32),
            "next_state": np.zeros((capacity, state_dim), np.float32),
            "not_done": np.zeros(capacity, np.float32),
        }
        self.size = 0

    def add(
        self,
        state: np.ndarray,
        action: np.ndarray,
        reward: float,
        next_state: np.ndarray,
        done: bool,
    ) -> None:
        """Append one transition (``done``: the episode terminated, not a time limit)."""
        if self.size >= self.capacity:
            raise RuntimeError(f"replay buffer is full ({self.capacity} transitions)")
        i = self.size
        self.data["state"][i] = state
        self.data["action"][i] = action
        self.data["reward"][i] = reward
        self.data["next_state"][i] = next_state
        self.data["not_done"][i] = 0.0 if done else 1.0
        self.size += 1

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """A uniform minibatch of ``batch_size`` transitions."""
        index = rng.integers(0, self.size, batch_size)
        return Batch(*(torch.from_numpy(self.data[k][index]) for k in FIELDS))

    def save_chunks(self, run: Path, chunk: int) -> int:
        """Write every full chunk of ``chunk`` transitions not yet on disk; how many now are."""
        folder = run / REPLAY_DIR
        folder.mkdir(parents=True, exist_ok=True)
        for start in range(0, self.size - chunk + 1, chunk):
            path = folder / f"{start:09d}.safetensors"
            if path.exists():
                continue
            part = {k: np.ascontiguousarray(v[start : start + chunk]) for k, v in self.data.items()}
            tmp = folder / f".{path.name}.{os.getpid()}.tmp"
            save_file(part, str(tmp))
            os.replace(tmp, path)
        return (self.size // chunk) * chunk

    def load_chunks(self, run: Path, chunk: int, size: int) -> None:
        """Read transitions ``0 .. size - 1`` back from ``run``'s chunks.

        Raises:
            CheckpointError: a chunk is missing, unreadable or of the wrong shape.
        """
        if size % chunk:
            raise CheckpointError(f"{run}: checkpoint at {size} steps is not a multiple of {chunk}")
        for start in range(0, size, chunk):
            path = run / REPLAY_DIR / f"{start:09d}.safetensors"
            try:
                part = load_file(str(path))
            except Exception as error:  # missing file, or not safetensors
                raise CheckpointError(f"{path}: replay chunk unreadable ({error})") from error
            for key, array in self.data.items():
                got = part.get(key)
                want = (chunk, *array.shape[1:])
                if got is None or got.shape != want:
                    shape = None if got is None else got.shape
                    raise CheckpointError(f"{path}: {key!r} has shape {shape}, expected {want}")
                array[start : start + chunk] = got
        self.size = size
