"""Drop-in parts for Crafter: a vectorised local view, a cached item view, a reproducible world.

Crafter's ``LocalView`` draws the 9x7 cells around the player one by one and walks every
object of the world each frame, which takes most of a Crafter step. :class:`FastLocalView`
draws the material layer as one gather from a texture atlas and looks objects up in the
world's object map around the player only. Lighting, sleep and alpha blending are Crafter's
own (inherited or called), so frames are pixel-identical (tested) and the world's random
stream is consumed exactly as before.
"""

from __future__ import annotations

import collections
from typing import Any

import numpy as np
from crafter import engine

OUTSIDE_VALUE = 127  # Crafter paints cells outside the world grey


class FastLocalView(engine.LocalView):
    """Crafter's ``LocalView`` with a vectorised material layer (same frames)."""

    def __init__(self, world: engine.World, textures: engine.Textures, grid: Any) -> None:
        super().__init__(world, textures, grid)
        self._atlas_unit: int | None = None
        self._atlas: dict[int, np.ndarray] = {}

    def _tile(self, material_id: int, unit: int) -> np.ndarray:
        if self._atlas_unit != unit:
            self._atlas, self._atlas_unit = {}, unit
        tile = self._atlas.get(material_id)
        if tile is None:
            name = self._world._mat_names.get(material_id)
            tile = np.asarray(self._textures.get(name, (unit, unit)))[..., :3]
            self._atlas[material_id] = tile
        return tile

    def __call__(self, player: Any, unit: Any) -> np.ndarray:
        """Render the view around ``player``; ``unit`` is the cell size in pixels."""
        unit_xy = np.array(unit)
        u = int(unit_xy.reshape(-1)[0])
        if np.any(unit_xy != u):
            return super().__call__(player, unit)  # non-square cells: Crafter's own path
        world = self._world
        gx, gy = (int(v) for v in self._grid)
        xs = np.arange(gx) + int(player.pos[0]) - int(self._offset[0])
        ys = np.arange(gy) + int(player.pos[1]) - int(self._offset[1])
        area_x, area_y = world.area
        in_x = (xs >= 0) & (xs < area_x)
        in_y = (ys >= 0) & (ys < area_y)
        cx, cy = np.clip(xs, 0, area_x - 1), np.clip(ys, 0, area_y - 1)
        ids = world._mat_map[np.ix_(cx, cy)]
        tiles = np.empty((gx, gy, u, u, 3), np.uint8)
        for material_id in np.unique(ids):
            tiles[ids == material_id] = self._tile(int(material_id), u)
        tiles[~(in_x[:, None] & in_y[None, :])] = OUTSIDE_VALUE
        canvas = tiles.transpose(0, 2, 1, 3, 4).reshape(gx * u, gy * u, 3)
        objects = world._obj_map[np.ix_(cx, cy)]
        objects[~(in_x[:, None] & in_y[None, :])] = 0
        for i, j in zip(*np.nonzero(objects), strict=True):
            obj = world._objects[objects[i, j]]
            if obj is None:
                continue
            texture = self._textures.get(obj.texture, unit_xy)
            engine._draw_alpha(canvas, np.array([i, j]) * u, texture)
        canvas = self._light(canvas, world.daylight)
        if player.sleeping:
            canvas = self._sleep(canvas)
        return canvas


class CachedItemView(engine.ItemView):
    """Crafter's inventory strip, drawn once per distinct inventory (same frames)."""

    def __init__(self, textures: engine.Textures, grid: Any, max_entries: int = 4096) -> None:
        super().__init__(textures, grid)
        self._cache: dict[tuple, np.ndarray] = {}
        self._max_entries = max_entries

    def __call__(self, inventory: dict[str, int], unit: Any) -> np.ndarray:
        """The inventory strip for ``inventory`` (a new array)."""
        key = (tuple(inventory.items()), tuple(np.array(unit).reshape(-1).tolist()))
        strip = self._cache.get(key)
        if strip is None:
            if len(self._cache) >= self._max_entries:
                self._cache.clear()
            strip = super().__call__(inventory, unit)
            self._cache[key] = strip
        return strip.copy()


class OrderedObjectSet(dict):
    """A set of world objects that iterates in insertion order (a dict of keys)."""

    def add(self, obj: Any) -> None:
        """Insert ``obj`` (kept at its first position)."""
        self[obj] = None

    def remove(self, obj: Any) -> None:
        """Remove ``obj``; ``KeyError`` when absent, like ``set.remove``."""
        del self[obj]


class DeterministicWorld(engine.World):
    """Crafter's world with chunk object sets in insertion order.

    Crafter keeps each chunk's objects in a ``set``, which iterates in memory-address order;
    its despawn step picks a random creature from that order, so one seed gave different
    games in different runs. Insertion order makes a seed reproducible; the game's rules
    and randomness are unchanged.
    """

    def reset(self, seed: int | None = None) -> None:
        """Clear the world and seed its random stream."""
        super().reset(seed)
        self._chunks = collections.defaultdict(OrderedObjectSet)
