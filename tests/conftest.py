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


# The files whose module fixtures train a whole pipeline, slowest first (measured with
# `make test`'s --durations). pytest-xdist's --dist loadfile hands files to its workers in
# collection order: starting these first keeps one of them from being the last file left
# running on one core while the other core idles.
SLOW_FILES = (
    "test_founder_agent.py",
    "test_founder_action_kinds.py",
    "test_reach_defaults.py",
    "test_mini_vlm.py",
    "test_hilp.py",
    "test_study.py",
    "test_serve.py",
)


def pytest_collection_modifyitems(config, items):
    """Collect the slow files first (see SLOW_FILES), the others in their usual order."""

    def rank(item):
        name = item.path.name
        return SLOW_FILES.index(name) if name in SLOW_FILES else len(SLOW_FILES)

    items.sort(key=rank)  # stable: each file's tests keep their order
