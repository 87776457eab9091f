"""The frame stack of the pixel baselines' ``predict`` (TD3, HILP): the last ``K`` frames of
each env, channel-first, carried in SB3's ``state``."""

from __future__ import annotations

from typing import Any

import numpy as np


def push_frames(
    observation: Any, state: np.ndarray | None, episode_start: np.ndarray | None, frames: int
) -> tuple[np.ndarray, bool]:
    """The uint8 ``(N, 3K, S, S)`` stack after this step's frames, and whether the
    observation was a single env's.

    Args:
        observation: the env's dict (its ``image``) or the image itself, ``(S, S, 3)`` or
            ``(N, S, S, 3)``.
        state: the previous stack (``None``: every env starts now).
        episode_start: bool ``(N,)``; an env that starts gets its frame repeated ``K`` times.
        frames: ``K``.
    """
    image = np.asarray(observation["image"] if isinstance(observation, dict) else observation)
    single = image.ndim == 3
    now = (image[None] if single else image).transpose(0, 3, 1, 2)
    start = (
        np.ones(len(now), bool)
        if state is None or episode_start is None
        else np.atleast_1d(np.asarray(episode_start, bool))
    )
    if state is None:
        state = np.tile(now, (1, frames, 1, 1))
    state = np.concatenate([state[:, 3:], now], 1)
    state[start] = np.tile(now[start], (1, frames, 1, 1))
    return state, single
