"""Scripted Crafter experts: breadth-first search on the privileged game state.

Each step the controller reads the material and object maps of a square window around the
player (``2 * SEARCH_RADIUS + 1`` cells a side), searches the walkable cells (grass, sand,
path; never lava, never a cell holding an object) breadth-first for the nearest cell from
which the task's target can be acted on, and takes the first move of that path. At the goal
it faces the target (a move into a blocked cell only turns the player) and acts on it
(``do``, or ``place_table``). The plan is recomputed every step, so moving targets (cows,
zombies) are followed; a target acted on for too long without success is dropped for a while.
With no target in the window the player explores: it walks to a random far reachable cell.

Targets per task:

=================  ====================================================================
hunt-cow           a cow (three hits kill and eat it)
chop-trees         a tree (one ``do`` gives wood)
drink-water        a water cell
collect-sapling    a free grass cell faced by the player (a sapling drops with p = 0.1)
place-table        trees until the table's wood is in the inventory, then a free cell of
                   grass, sand or path faced by the player (``place_table``)
defeat-zombie      a zombie (five hits); with none in the window the player wanders on
                   grass, where zombies spawn (mostly at night) and walk to the player
=================  ====================================================================

Every task also fights back a zombie standing next to the player, which would keep hitting.
"""

from __future__ import annotations

import collections
from collections.abc import Callable
from typing import Any

import numpy as np
from crafter import constants, objects

from founder_gym.envs.crafter import ACTION_NAMES, TASK_ACHIEVEMENTS

SCRIPTED_CRAFTER_TASKS: tuple[str, ...] = tuple(f"crafter-{t}" for t in TASK_ACHIEVEMENTS)

SEARCH_RADIUS = 20  # half side (cells) of the window searched for targets and paths
EXPLORE_MIN_DIST = 10  # path length (steps) an exploration goal is at least, where one exists
EXPLORE_STEPS = 40  # steps after which an unreached exploration goal is replaced
ACT_PATIENCE = 40  # acting steps on one target cell without success before it is dropped
BLACKLIST_STEPS = 150  # steps a dropped target cell is ignored
GRASS_RADIUS = 4  # half side of the square whose grass count scores a zombie-waiting cell
GRASS_GOALS = 10  # defeat-zombie explores among this many grassiest far cells
SLEEP_SAFE_DIST = 12  # random actions do not fall asleep with a zombie this close (7 damage)
WALKABLE = ("grass", "sand", "path")  # the player's safe walkable materials (lava kills)
EXPLORE_MATERIALS = ("grass", "sand")  # exploration goals avoid cave paths (skeletons)
TABLE_MATERIALS = tuple(constants.place["table"]["where"])  # cells a table can be placed on
TABLE_WOOD = int(constants.place["table"]["uses"]["wood"])  # wood a table costs

ACTION = {name: i for i, name in enumerate(ACTION_NAMES)}
NUM_ACTIONS = len(ACTION_NAMES)
DIRECTIONS: tuple[tuple[int, int], ...] = ((-1, 0), (1, 0), (0, -1), (0, 1))
MOVES = {
    (-1, 0): ACTION["move_left"],
    (1, 0): ACTION["move_right"],
    (0, -1): ACTION["move_up"],
    (0, 1): ACTION["move_down"],
}
MOVE_DIRECTION = {action: direction for direction, action in MOVES.items()}

Cell = tuple[int, int]
# BFS record of a reached cell: (path length, first move of the path, direction of arrival)
Reached = dict[Cell, tuple[int, tuple[int, int] | None, tuple[int, int]]]


def _task_name(task: str) -> str:
    name = task if task.startswith("crafter-") else f"crafter-{task}"
    if name not in SCRIPTED_CRAFTER_TASKS:
        raise ValueError(
            f"unknown crafter task {task!r}; known: {', '.join(SCRIPTED_CRAFTER_TASKS)}"
        )
    return name


def _search(
    walk: np.ndarray,
    start: Cell,
    facing: tuple[int, int],
    is_goal: Callable[[Cell, tuple[int, int]], bool] | None = None,
) -> tuple[Cell | None, Reached]:
    """Breadth-first search over walkable cells from ``start``.

    Args:
        walk: bool ``(W, H)``, cells the player may step on (``start`` included).
        start: the player's cell in window coordinates.
        facing: the player's facing direction (the arrival direction of ``start``).
        is_goal: ``is_goal(cell, arrival_direction)``; the search stops at the first cell
            it accepts (nearest first). None searches every reachable cell.

    Returns:
        The goal cell (None if none is reachable) and every reached cell's
        ``(distance, first move, arrival direction)``.
    """
    width, height = walk.shape
    reached: Reached = {start: (0, None, facing)}
    queue = collections.deque([start])
    while queue:
        cell = queue.popleft()
        dist, first, arrival = reached[cell]
        if is_goal is not None and is_goal(cell, arrival):
            return cell, reached
        for dx, dy in DIRECTIONS:
            nxt = (cell[0] + dx, cell[1] + dy)
            if nxt in reached or not (0 <= nxt[0] < width and 0 <= nxt[1] < height):
                continue
            if walk[nxt]:
                reached[nxt] = (dist + 1, first or (dx, dy), (dx, dy))
                queue.append(nxt)
    return None, reached


def _box_count(mask: np.ndarray, radius: int) -> np.ndarray:
    """int ``(W, H)``: how many cells of ``mask`` lie in the square of ``radius`` around each."""
    padded = np.pad(mask.astype(np.int32), radius)
    sums = padded.cumsum(0).cumsum(1)
    sums = np.pad(sums, ((1, 0), (1, 0)))
    side = 2 * radius + 1
    width, height = mask.shape
    return (
        sums[side : side + width, side : side + height]
        - sums[:width, side : side + height]
        - sums[side : side + width, :height]
        + sums[:width, :height]
    )


class CrafterScriptedExpert:
    """A scripted expert for one Crafter task, from the privileged game state.

    Args:
        task: one of :data:`SCRIPTED_CRAFTER_TASKS` (the ``crafter-`` prefix may be left out).
        noise: probability of replacing the chosen action with a uniformly random one (a
            random move into lava, or sleep with a zombie near, is replaced by ``noop``).

    Use: ``reset(env, seed)`` at the start of an episode, then ``act(env, observation)``
    every step; ``env`` is the gymnasium env (maybe wrapped) of a ``CrafterEnv``.
    """

    def __init__(self, task: str, noise: float = 0.0) -> None:
        self.task = _task_name(task)
        if not 0.0 <= noise <= 1.0:
            raise ValueError(f"noise must be in [0, 1], got {noise!r}")
        self.noise = float(noise)
        self.achievement = TASK_ACHIEVEMENTS[self.task.removeprefix("crafter-")]
        self._rng = np.random.default_rng(0)
        self._reset_memory()

    def _reset_memory(self) -> None:
        self._t = 0
        self._count = 0
        self._explore_goal: Cell | None = None  # world coordinates
        self._explore_age = 0
        self._act_cell: Cell | None = None  # world coordinates of the target acted on
        self._act_steps = 0
        self._blacklist: dict[Cell, int] = {}  # world cell -> step it is usable again

    def reset(self, env: Any, seed: int) -> None:
        """Start an episode (call it after ``env.reset``): clear the controller's memory and
        seed its random stream with ``seed``."""
        self._rng = np.random.default_rng(seed)
        self._reset_memory()
        player = env.unwrapped.game._player
        self._count = player.achievements[self.achievement] if player is not None else 0

    def act(self, env: Any, observation: dict) -> int:
        """The action (an index into ``ACTION_NAMES``, in ``[0, 17)``) for this step.

        ``observation`` is not read: the controller uses ``env.unwrapped.game``.
        """
        game = env.unwrapped.game
        count = game._player.achievements[self.achievement]
        if count > self._count:  # success: the task's targets become fresh again
            self._count, self._act_cell, self._act_steps = count, None, 0
        action = self._plan(game)
        if self.noise > 0.0 and self._rng.random() < self.noise:
            action = self._random_action(game)
        self._t += 1
        return int(action)

    def _random_action(self, game: Any) -> int:
        action = int(self._rng.integers(NUM_ACTIONS))
        player, world = game._player, game._world
        direction = MOVE_DIRECTION.get(action)
        if direction is not None:
            material, _ = world[(player.pos[0] + direction[0], player.pos[1] + direction[1])]
            if material == "lava":
                return ACTION["noop"]
        if action == ACTION["sleep"] and any(
            isinstance(obj, objects.Zombie) and player.distance(obj) <= SLEEP_SAFE_DIST
            for obj in world.objects
        ):
            return ACTION["noop"]
        return action

    # -- planning -----------------------------------------------------------------------

    def _plan(self, game: Any) -> int:
        world, player = game._world, game._player
        if player.sleeping:
            return ACTION["noop"]  # a sleeping player's actions are ignored
        px, py = int(player.pos[0]), int(player.pos[1])
        area_x, area_y = world.area
        x0, y0 = max(0, px - SEARCH_RADIUS), max(0, py - SEARCH_RADIUS)
        x1, y1 = min(area_x, px + SEARCH_RADIUS + 1), min(area_y, py + SEARCH_RADIUS + 1)
        origin = (x0, y0)
        mats = world._mat_map[x0:x1, y0:y1]
        objs = world._obj_map[x0:x1, y0:y1]
        start = (px - x0, py - y0)
        facing = (int(player.facing[0]), int(player.facing[1]))

        def material(*names: str) -> np.ndarray:
            ids = [world._mat_ids[n] for n in names if n in world._mat_ids]
            return np.isin(mats, ids)

        free = objs == 0
        walk = material(*WALKABLE) & free
        walk[start] = True
        cows, zombies = np.zeros_like(free), np.zeros_like(free)
        for i, j in zip(*np.nonzero(objs), strict=True):
            obj = world._objects[objs[i, j]]
            if isinstance(obj, objects.Zombie):
                zombies[i, j] = True
            elif isinstance(obj, objects.Cow):
                cows[i, j] = True

        # Fight back a zombie next to the player (it hits every few steps otherwise): the one
        # that dies soonest, counting a step to turn toward it.
        fights = []
        for d in DIRECTIONS:
            if self._target_at(zombies, start, d):
                zombie = world[(px + d[0], py + d[1])][1]
                fights.append((zombie.health + (d != facing), d))
        if fights:
            return self._face_and_act(min(fights)[1], facing, ACTION["do"])

        action = ACTION["do"]
        blocked = True  # the target is a blocked cell next to the goal (else: faced on arrival)
        if self.task == "crafter-chop-trees":
            target = material("tree")
        elif self.task == "crafter-drink-water":
            target = material("water")
        elif self.task == "crafter-collect-sapling":
            target, blocked = material("grass") & free, False
        elif self.task == "crafter-hunt-cow":
            target = cows
        elif self.task == "crafter-defeat-zombie":
            target = zombies
        elif player.inventory["wood"] < TABLE_WOOD:
            target = material("tree")
        else:
            target, blocked, action = (
                material(*TABLE_MATERIALS) & free,
                False,
                ACTION["place_table"],
            )
            target[start] = False
        target = self._drop_blacklisted(target, origin)

        if blocked:

            def is_goal(cell: Cell, arrival: tuple[int, int]) -> bool:
                return any(self._target_at(target, cell, d) for d in DIRECTIONS)
        else:

            def is_goal(cell: Cell, arrival: tuple[int, int]) -> bool:
                return self._target_at(target, cell, arrival)

        goal, reached = _search(walk, start, facing, is_goal)
        if goal is None:
            self._act_cell = None
            return self._explore(game, walk, start, facing, origin, material)
        self._explore_goal = None
        if goal != start:
            return MOVES[reached[goal][1]]
        # At the goal: face the target and act on it.
        if blocked:
            options = [d for d in DIRECTIONS if self._target_at(target, start, d)]
            direction = facing if facing in options else options[0]
        else:
            direction = facing
        cell = (px + direction[0], py + direction[1])
        if self._act_cell != cell:
            self._act_cell, self._act_steps = cell, 0
        self._act_steps += 1
        if self._act_steps > ACT_PATIENCE:  # no success here: try elsewhere for a while
            self._blacklist[cell] = self._t + BLACKLIST_STEPS
            self._act_cell = None
        return self._face_and_act(direction, facing, action)

    @staticmethod
    def _inside(cell: Cell, shape: tuple[int, ...]) -> bool:
        return 0 <= cell[0] < shape[0] and 0 <= cell[1] < shape[1]

    def _target_at(self, target: np.ndarray, cell: Cell, direction: tuple[int, int]) -> bool:
        nxt = (cell[0] + direction[0], cell[1] + direction[1])
        return self._inside(nxt, target.shape) and bool(target[nxt])

    @staticmethod
    def _face_and_act(direction: tuple[int, int], facing: tuple[int, int], action: int) -> int:
        # A move toward a blocked cell only turns the player to face it.
        return action if facing == direction else MOVES[direction]

    def _drop_blacklisted(self, target: np.ndarray, origin: Cell) -> np.ndarray:
        self._blacklist = {c: t for c, t in self._blacklist.items() if t > self._t}
        for x, y in self._blacklist:
            cell = (x - origin[0], y - origin[1])
            if self._inside(cell, target.shape):
                target[cell] = False
        return target

    def _explore(
        self,
        game: Any,
        walk: np.ndarray,
        start: Cell,
        facing: tuple[int, int],
        origin: Cell,
        material: Callable[..., np.ndarray],
    ) -> int:
        """Walk toward a random far reachable cell (re-drawn when reached or stale)."""
        _, reached = _search(walk, start, facing)
        goal = None
        if self._explore_goal is not None:
            goal = (self._explore_goal[0] - origin[0], self._explore_goal[1] - origin[1])
        stale = self._explore_age >= EXPLORE_STEPS
        if goal is None or goal == start or goal not in reached or stale:
            goal = self._explore_cell(reached, start, material)
            self._explore_age = 0
            if goal is None:  # boxed in: turn around, something may move
                return MOVES[DIRECTIONS[int(self._rng.integers(4))]]
            self._explore_goal = (goal[0] + origin[0], goal[1] + origin[1])
        self._explore_age += 1
        return MOVES[reached[goal][1]]

    def _explore_cell(
        self, reached: Reached, start: Cell, material: Callable[..., np.ndarray]
    ) -> Cell | None:
        cells = [c for c in reached if c != start]
        if not cells:
            return None
        allowed = material(*EXPLORE_MATERIALS)
        far = [c for c in cells if reached[c][0] >= EXPLORE_MIN_DIST and allowed[c]]
        if not far:
            best = max(reached[c][0] for c in cells)
            far = [c for c in cells if reached[c][0] == best]
        if self.task == "crafter-defeat-zombie":
            # Zombies spawn on grass: wait where the grass is widest.
            grass = _box_count(material("grass"), GRASS_RADIUS)
            far.sort(key=lambda c: -grass[c])
            far = far[:GRASS_GOALS]
        return far[int(self._rng.integers(len(far)))]
