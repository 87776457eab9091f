"""Shared fixtures: every test runs headless and offline."""

import os

import gymnasium as gym
import pytest
import torch

import founder_gym  # noqa: F401  (registers the ids; sets MUJOCO_GL=egl when unset)

# Numbers must not depend on the machine: precision "auto" resolves to fp32 in tests (the
# probe itself is tested in test_precision.py with this override lifted).
os.environ.setdefault("FOUNDER_GYM_PRECISION", "fp32")
# pytest-xdist runs one test process per core: one torch thread each avoids oversubscription.
torch.set_num_threads(1)


@pytest.fixture
def make_env():
    """``make_env(env_id, **kw)``: the unwrapped env, closed after the test."""
    made = []

    def _make(env_id: str, **kwargs):
        env = gym.make(env_id, **kwargs)
        made.append(env)
        return env.unwrapped

    yield _make
    for env in made:
        env.close()
