"""The MineDojo adapter's translation logic, against an object with MineDojo's layout.

This is all that is tested of MineDojo here: the real simulator (Minecraft, Java) cannot be
installed on these machines.
"""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from founder_gym.envs.minedojo import (
    MINEDOJO_NVEC,
    MineDojoEnv,
    rgb_to_image,
    to_minedojo_action,
)

SLOTS = 36


class FakeMineDojo:
    """Follows MineDojo's documented layout: old gym API, obs["rgb"] (3, H, W), inventory
    name/quantity arrays, life and location stats, info["stat"]["kill_entity"]."""

    def __init__(self, size=128, gain_at=None, item="milk_bucket", kill_at=None, mob=None):
        self.size, self.gain_at, self.item, self.kill_at, self.mob = (
            size,
            gain_at,
            item,
            kill_at,
            mob,
        )
        self.actions = []

    def seed(self, seed):
        self.rng = np.random.default_rng(seed)

    def _obs(self):
        names = np.array(["air"] * SLOTS, dtype=object)
        quantity = np.zeros(SLOTS, np.int64)
        names[0], quantity[0] = "bucket", 1
        if self.gain_at is not None and self.t >= self.gain_at:
            names[3], quantity[3] = self.item, 1
        shade = np.uint8(self.t % 256)
        rgb = np.full((3, self.size, self.size), shade, np.uint8)
        rgb[0] = self.rng.integers(0, 256, (self.size, self.size), dtype=np.uint8)
        return {
            "rgb": rgb,
            "inventory": {"name": names, "quantity": quantity},
            "life_stats": {"life": np.array([20.0]), "food": np.array([18.0])},
            "location_stats": {"pos": np.array([1.0, 64.0, -3.0])},
        }

    def reset(self):
        self.t = 0
        return self._obs()

    def step(self, action):
        action = np.asarray(action)
        assert action.shape == (8,) and np.all(action >= 0) and np.all(action < MINEDOJO_NVEC)
        self.actions.append(action)
        self.t += 1
        kills = 1 if self.kill_at is not None and self.t >= self.kill_at else 0
        info = {"stat": {"kill_entity": {self.mob: kills}}} if self.mob else {}
        return self._obs(), 0.0, False, info


@pytest.mark.parametrize(
    ("reduced", "expected"),
    [
        ((0, 0, 0, 0, 0), (0, 0, 0, 12, 12, 0, 0, 0)),
        ((1, 0, 0, 0, 1), (1, 0, 0, 12, 12, 3, 0, 0)),  # forward + attack
        ((2, 2, 1, 2, 2), (2, 2, 0, 11, 13, 1, 0, 0)),  # back, right, look up, turn right, use
        ((3, 1, 2, 1, 0), (1, 1, 1, 13, 11, 0, 0, 0)),  # jump forward, left, down, turn left
    ],
)
def test_action_mapping(reduced, expected):
    np.testing.assert_array_equal(to_minedojo_action(np.array(reduced)), expected)


def test_rgb_to_image():
    rgb = np.zeros((3, 128, 128), np.uint8)
    rgb[1] = 200
    image = rgb_to_image(rgb, 64)
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8
    assert (image[..., 1] == 200).all() and (image[..., 0] == 0).all()
    with pytest.raises(ValueError, match="must be uint8"):
        rgb_to_image(np.zeros((128, 128, 3), np.uint8), 64)


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_check_env_with_minedojo_layout():
    check_env(MineDojoEnv("milk-cow", sim=FakeMineDojo()))


def test_success_from_inventory():
    sim = FakeMineDojo(gain_at=3, item="milk_bucket")
    env = MineDojoEnv("milk-cow", sim=sim)
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (64, 64, 3)
    rewards = [env.step(np.array([1, 0, 0, 0, 2]))[1] for _ in range(4)]
    assert rewards == [0.0, 0.0, 1.0, 1.0]
    assert sim.actions[0].tolist() == [1, 0, 0, 12, 12, 1, 0, 0]


def test_success_from_kills():
    env = MineDojoEnv("hunt-sheep", sim=FakeMineDojo(kill_at=2, mob="sheep", item="none"))
    env.reset(seed=0)
    rewards = [env.step(np.array([0, 0, 0, 0, 1]))[1] for _ in range(3)]
    assert rewards == [0.0, 1.0, 1.0]


def test_action_out_of_range():
    env = MineDojoEnv("chop-trees", sim=FakeMineDojo())
    env.reset(seed=0)
    with pytest.raises(ValueError, match="outside"):
        env.step(np.array([4, 0, 0, 0, 0]))


def test_make_without_minedojo_says_what_to_install():
    pytest.importorskip("gymnasium")
    try:
        import minedojo  # noqa: F401

        pytest.skip("minedojo is installed")
    except ImportError:
        pass
    with pytest.raises(ImportError, match="pip install minedojo"):
        gym.make("founder/minedojo-hunt-cow-v0")
