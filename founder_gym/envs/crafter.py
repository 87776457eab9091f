"""Crafter tasks: the Minecraft-like family that runs on these machines.

Crafter (PyPI ``crafter``) is a 2D open-world survival game with Minecraft's structure
(collect, craft, fight). Each task maps a text prompt onto one Crafter achievement:

=================  =========================  ================
id suffix          prompt                     achievement
=================  =========================  ================
hunt-cow           hunt a cow                 eat_cow
chop-trees         chop trees to obtain log   collect_wood
drink-water        drink water                collect_drink
collect-sapling    collect a sapling          collect_sapling
place-table        place a crafting table     place_table
defeat-zombie      defeat a zombie            defeat_zombie
=================  =========================  ================

- Observation ``image``: Crafter's 64x64 egocentric view (9x7 cells and the inventory).
- Actions: ``Discrete(17)``, Crafter's action list (``ACTION_NAMES``).
- ``reward``: sparse task success, 1.0 on a step at which the task's achievement counter
  rises; ``info["success"]`` says the same, ``info["achievements"]`` holds every counter.
  The metric is the success rate (an episode succeeds if any step does).
- Episodes last 500 steps, or end (terminated) when the player dies.
- ``state``: inventory counts (``ITEM_NAMES``), position (2), facing (2), daylight,
  sleeping, then the achievement counters (``ACHIEVEMENT_NAMES``) (privileged: captions
  read what the player did from them, even where the inventory is full).
"""

from __future__ import annotations

from typing import Any

import crafter
import numpy as np
from crafter import constants
from gymnasium import spaces

from founder_gym.envs.crafter_view import CachedItemView, DeterministicWorld, FastLocalView
from founder_gym.envs.prompt_env import PromptEnv, check_positive_int

TASK_ACHIEVEMENTS: dict[str, str] = {
    "hunt-cow": "eat_cow",
    "chop-trees": "collect_wood",
    "drink-water": "collect_drink",
    "collect-sapling": "collect_sapling",
    "place-table": "place_table",
    "defeat-zombie": "defeat_zombie",
}
ACTION_NAMES: tuple[str, ...] = tuple(constants.actions)
ITEM_NAMES: tuple[str, ...] = tuple(constants.items)
ACHIEVEMENT_NAMES: tuple[str, ...] = tuple(constants.achievements)
STATE_EXTRAS = 6  # position (2), facing (2), daylight, sleeping
EPISODE_STEPS = 500
WORLD_AREA = (64, 64)
VIEW_CELLS = (9, 9)
CHUNK_SIZE = (12, 12)  # Crafter's own
SEED_RANGE = 2**31 - 1


def _no_semantic_map() -> None:
    return None


class CrafterEnv(PromptEnv):
    """One Crafter task (``founder/crafter-{task}-v0``).

    Args:
        task: a key of :data:`TASK_ACHIEVEMENTS`.
        image_size: side of the square ``image`` (Crafter renders it directly; >= 9).
        episode_steps: steps before truncation.
        prompt: default text prompt (default: the task table's).
        render_mode: ``"rgb_array"`` or None.
        all_tasks: also report every Crafter task's success in ``info["task_success"]``
            and ``info["task_rewards"]`` (data collection; privileged).
    """

    def __init__(
        self,
        task: str,
        image_size: int = 64,
        episode_steps: int = EPISODE_STEPS,
        prompt: str | None = None,
        render_mode: str | None = None,
        all_tasks: bool = False,
    ) -> None:
        if task not in TASK_ACHIEVEMENTS:
            raise ValueError(f"unknown crafter task {task!r}; known: {sorted(TASK_ACHIEVEMENTS)}")
        check_positive_int("episode_steps", episode_steps)
        # state: inventory, position (2), facing (2), daylight, sleeping, achievements
        super().__init__(
            f"crafter-{task}",
            spaces.Discrete(len(ACTION_NAMES)),
            len(ITEM_NAMES) + STATE_EXTRAS + len(ACHIEVEMENT_NAMES),
            image_size=image_size,
            prompt=prompt,
            render_mode=render_mode,
        )
        self.achievement = TASK_ACHIEVEMENTS[task]
        self.episode_steps = episode_steps
        self._game = crafter.Env(
            area=WORLD_AREA,
            view=VIEW_CELLS,
            size=(image_size, image_size),
            reward=False,
            length=None,
        )
        # A world whose seed reproduces the game, faster pixel-identical renderers (see
        # founder_gym.envs.crafter_view), and no per-step semantic map: Crafter computes
        # it for its info dict, which we do not pass on.
        world = DeterministicWorld(WORLD_AREA, constants.materials, CHUNK_SIZE)
        self._game._world = world
        local, items = self._game._local_view, self._game._item_view
        self._game._local_view = FastLocalView(world, local._textures, local._grid)
        self._game._item_view = CachedItemView(items._textures, items._grid)
        self._game._sem_view = _no_semantic_map
        self._image_now: np.ndarray | None = None
        self._count = 0
        self._t = 0
        self.all_tasks = all_tasks
        self._counts: dict[str, int] = {}

    @property
    def game(self) -> crafter.Env:
        """The underlying Crafter game (world, player), for scripted tests and captions."""
        return self._game

    def _reset_world(self) -> None:
        # Crafter seeds its world from (seed, episode index); pin both so that a seeded
        # reset is reproducible and unseeded ones draw a fresh world from np_random.
        self._game._seed = int(self.np_random.integers(SEED_RANGE))
        self._game._episode = 0
        self._image_now = self._game.reset()
        self._count = self._game._player.achievements[self.achievement]
        self._counts = dict(self._game._player.achievements)
        self._t = 0

    def _step_world(self, action: int) -> tuple[float, bool, bool, dict[str, Any]]:
        if self._image_now is None:
            raise RuntimeError("call reset() before step()")
        self._image_now, _, _, game_info = self._game.step(action)
        self._t += 1
        count = game_info["achievements"][self.achievement]
        success = count > self._count
        self._count = count
        dead = game_info["discount"] == 0
        info = {
            "success": success,
            "achievements": game_info["achievements"],
            "inventory": game_info["inventory"],
        }
        if self.all_tasks:
            achieved = game_info["achievements"]
            outcomes = {
                f"crafter-{t}": achieved[a] > self._counts[a] for t, a in TASK_ACHIEVEMENTS.items()
            }
            self._counts = dict(achieved)
            info["task_success"] = outcomes
            info["task_rewards"] = {t: float(v) for t, v in outcomes.items()}
        return float(success), dead, (not dead) and self._t >= self.episode_steps, info

    def _image(self) -> np.ndarray:
        return np.array(self._image_now, np.uint8)

    def _state(self) -> np.ndarray:
        player = self._game._player
        inventory = [player.inventory[name] for name in ITEM_NAMES]
        extra = [*player.pos, *player.facing, self._game._world.daylight, float(player.sleeping)]
        achieved = [player.achievements[name] for name in ACHIEVEMENT_NAMES]
        return np.asarray(inventory + extra + achieved, np.float32)
