"""An initial-state curriculum for the quadruped's experts: start upright, then ever more
tilted, until the task's own resets (a uniformly random orientation) take over.

The quadruped is dropped at a random orientation at every reset, and most drops leave it on
its back, where every task's reward is zero (``upright`` is -1) and no motion a random
search tried rolls it over reliably (results/issue15). SAC that starts there learns little
in a 2-core budget. With this curriculum the first training episodes start near upright,
where the rewards teach standing and moving; the largest tilt then grows linearly to 180
degrees over the curriculum's part of the run, so that righting is learnt from ever larger
tilts. Evaluations always use the task's own resets.
"""

from __future__ import annotations

import math

import numpy as np

FULL_TILT = math.pi  # radians: upside down


def max_tilt(step: int, curriculum_steps: int) -> float | None:
    """The largest tilt from upright (radians) of a reset at ``step``; None once the
    curriculum is over (the task's own reset)."""
    if curriculum_steps <= 0 or step >= curriculum_steps:
        return None
    return FULL_TILT * step / curriculum_steps


def tilted_orientation(max_angle: float, rng: np.random.Generator) -> np.ndarray:
    """A unit quaternion ``(w, x, y, z)``: any heading, tilted from upright by an angle drawn
    uniformly in ``[0, max_angle]`` about a random horizontal axis."""
    heading = rng.uniform(0.0, 2.0 * math.pi)
    yaw = np.array([math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2)])
    angle = rng.uniform(0.0, max_angle)
    direction = rng.uniform(0.0, 2.0 * math.pi)
    axis = np.array([math.cos(direction), math.sin(direction), 0.0])
    tilt = np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])
    return _multiply(yaw, tilt)


def _multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product ``a * b`` of quaternions ``(w, x, y, z)`` (``b`` applied first)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )
