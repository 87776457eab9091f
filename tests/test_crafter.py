"""Crafter tasks: success when the achievement counter rises, pixel-identical fast views."""

import numpy as np
import pytest
from crafter import engine, objects

from founder_gym.envs.crafter import ACTION_NAMES, TASK_ACHIEVEMENTS
from founder_gym.envs.crafter_view import CachedItemView, FastLocalView

ACTION = {name: i for i, name in enumerate(ACTION_NAMES)}


def _front(env):
    """The world, the player and the cell the player faces, cleared to grass."""
    world, player = env.game._world, env.game._player
    target = (int(player.pos[0] + player.facing[0]), int(player.pos[1] + player.facing[1]))
    _, obj = world[target]
    if obj is not None:
        world.remove(obj)
    world[target] = "grass"
    return world, player, target


def _setup(task, env):
    world, player, target = _front(env)
    if task == "hunt-cow":
        cow = objects.Cow(world, target)
        cow.health = 1
        world.add(cow)
    elif task == "defeat-zombie":
        zombie = objects.Zombie(world, target, player)
        zombie.health = 1
        world.add(zombie)
    elif task == "chop-trees":
        world[target] = "tree"
    elif task == "drink-water":
        world[target] = "water"
    elif task == "place-table":
        player.inventory["wood"] = 9
    return "place_table" if task == "place-table" else "do"


@pytest.mark.parametrize("task", sorted(TASK_ACHIEVEMENTS))
def test_success_when_the_achievement_counter_rises(make_env, task):
    env = make_env(f"founder/crafter-{task}-v0")
    env.reset(seed=3)
    _, reward, *_, info = env.step(ACTION["noop"])
    assert reward == 0.0 and not info["success"]
    action = _setup(task, env)
    before = info["achievements"][TASK_ACHIEVEMENTS[task]]
    for _ in range(200):  # a sapling drops with probability 0.1 per try
        _, reward, terminated, _, info = env.step(ACTION[action])
        assert not terminated
        if info["success"]:
            break
    assert reward == 1.0 and info["success"]
    assert info["achievements"][TASK_ACHIEVEMENTS[task]] == before + 1
    _, reward, *_ = env.step(ACTION["noop"])
    assert reward == 0.0  # success marks the step the counter rose


def test_fast_views_are_pixel_identical_to_crafters(make_env):
    env = make_env("founder/crafter-hunt-cow-v0")
    env.reset(seed=0)
    game = env.game
    slow_local = engine.LocalView(game._world, game._textures, game._local_view._grid)
    slow_items = engine.ItemView(game._textures, game._item_view._grid)
    fast_items = CachedItemView(game._textures, game._item_view._grid)
    assert isinstance(game._local_view, FastLocalView)
    unit = game._size // game._view
    rng = np.random.default_rng(0)
    nights = 0
    for _ in range(400):  # a day lasts 300 steps: this covers night
        *_, terminated, truncated, _ = env.step(int(rng.integers(len(ACTION_NAMES))))
        if terminated or truncated:
            env.reset()
        nights += game._world.daylight < 0.5
        state = game._world.random.get_state()  # night noise draws from the world's RNG
        expected = slow_local(game._player, unit)
        game._world.random.set_state(state)
        np.testing.assert_array_equal(game._local_view(game._player, unit), expected)
        inventory = game._player.inventory
        np.testing.assert_array_equal(fast_items(inventory, unit), slow_items(inventory, unit))
    assert nights > 0


def test_crafter_determinism_and_action_errors(make_env):
    def frames(seed):
        env = make_env("founder/crafter-drink-water-v0")
        obs, _ = env.reset(seed=seed)
        out = [obs["image"]]
        for a in [1, 2, 3, 4, 5] * 4:
            out.append(env.step(a)[0]["image"])
        return np.stack(out)

    np.testing.assert_array_equal(frames(1), frames(1))
    assert not np.array_equal(frames(1)[0], frames(2)[0])
    env = make_env("founder/crafter-drink-water-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"in \[0, 17\), got 17"):
        env.step(17)
    with pytest.raises(ValueError, match="one integer"):
        env.step(1.5)
