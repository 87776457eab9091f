"""A toy dataset with learnable dynamics: a square that moves by the action.

Images ``(S, S, 3)``: a bright square on a dark background; the action (2-d in [-1, 1],
held for a few steps) moves it by ``speed * action`` pixels, clipped at the borders.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from founder_gym.data.episode import Episode
from founder_gym.data.storage import DatasetWriter

ACTION_SPACE = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)


def _frame(pos: np.ndarray, size: int, side: int) -> np.ndarray:
    image = np.full((size, size, 3), 20, np.uint8)
    x, y = np.round(pos).astype(int)
    image[y : y + side, x : x + side] = (240, 200, 60)
    return image


def square_episode(
    length: int, rng: np.random.Generator, size: int = 32, side: int = 12, speed: float = 3.0
) -> Episode:
    pos = rng.uniform(0, size - side, 2)
    images, states, actions = [_frame(pos, size, side)], [pos.copy()], []
    action = rng.uniform(-1, 1, 2)
    for t in range(length):
        if t % 4 == 0:
            action = rng.uniform(-1, 1, 2)
        pos = np.clip(pos + speed * action, 0, size - side)
        actions.append(action.astype(np.float32))
        images.append(_frame(pos, size, side))
        states.append(pos.copy())
    return Episode(
        images=np.stack(images),
        actions=np.stack(actions),
        terminated=False,
        states=np.stack(states).astype(np.float32),
        source={"policy": "random", "task": "reach-center"},
    )


def write_square_dataset(
    root: Path, episodes: int = 24, length: int = 40, size: int = 32, seed: int = 0
) -> Path:
    """Write a toy dataset (domain ``reach``) of ``episodes`` episodes to ``root``."""
    rng = np.random.default_rng(seed)
    writer = DatasetWriter.open(root, "reach", size, ACTION_SPACE)
    for _ in range(episodes):
        writer.write(square_episode(length, rng, size))
    return root


class SquareWorld:
    """The toy dataset's dynamics as a batch of live episodes (for policy rollouts)."""

    def __init__(self, n: int, seed: int, size: int = 32, side: int = 12, speed: float = 3.0):
        self.rng = np.random.default_rng(seed)
        self.size, self.side, self.speed = size, side, speed
        self.pos = self.rng.uniform(0, size - side, (n, 2))

    def images(self) -> np.ndarray:
        return np.stack([_frame(p, self.size, self.side) for p in self.pos])

    def step(self, actions: np.ndarray) -> None:
        actions = np.clip(actions, -1, 1)
        self.pos = np.clip(self.pos + self.speed * actions, 0, self.size - self.side)
