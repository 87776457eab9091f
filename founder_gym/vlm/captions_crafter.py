"""Captions of Crafter clips: what the player did, from its privileged states.

Events come from the achievement counters where the states hold them (what the player
did even when the inventory is full), else from inventory changes; then sleep, idling or
wandering, and the time of day.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def pick(rng: np.random.Generator, options: Sequence[str]) -> str:
    """One of ``options``, drawn with ``rng`` (the paraphrase variety of every caption)."""
    return options[int(rng.integers(len(options)))]


_CRAFTER_ITEMS = (
    "health",
    "food",
    "drink",
    "energy",
    "sapling",
    "wood",
    "stone",
    "coal",
    "iron",
    "diamond",
    "wood_pickaxe",
    "stone_pickaxe",
    "iron_pickaxe",
    "wood_sword",
    "stone_sword",
    "iron_sword",
)
_CRAFTER_GAINS: dict[str, Sequence[str]] = {
    "food": ("the player eats", "eating food", "the player finds something to eat"),
    "drink": (
        "the player drinks from the water",
        "drinking at a lake",
        "the player quenches thirst",
    ),
    "sapling": (
        "the player picks up a sapling",
        "gathering a sapling from the grass",
        "collecting a young plant",
    ),
    "wood": (
        "the player chops a tree and gets wood",
        "cutting wood from a tree",
        "collecting logs",
    ),
    "stone": ("the player mines stone", "digging stone", "collecting rock"),
    "coal": ("the player mines coal", "collecting coal", "digging out coal"),
    "iron": ("the player mines iron", "collecting iron ore", "digging iron"),
    "wood_pickaxe": (
        "the player crafts a wooden pickaxe",
        "making a pickaxe at a table",
        "crafting a tool",
    ),
    "wood_sword": (
        "the player crafts a wooden sword",
        "making a sword at a table",
        "crafting a weapon",
    ),
}
_CRAFTER_LOSSES: dict[str, Sequence[str]] = {
    "wood": ("the player uses up wood", "spending wood", "wood runs out of the inventory"),
    "health": ("the player gets hurt", "the player takes damage", "losing health"),
    "sapling": ("the player plants a sapling", "placing a plant", "planting a tree"),
    "stone": ("the player places a stone block", "building with stone", "using up stone"),
}

# Crafter spends wood on a table (placed in the world) or on a tool or weapon (gained in
# the inventory, in the same clip).
_CRAFTER_WOOD_TOOLS = tuple(
    f"{material}_{tool}" for material in ("wood", "stone", "iron") for tool in ("pickaxe", "sword")
)
_CRAFTER_TABLE = (
    "the player puts down a wooden table",
    "building a workbench out of wood",
    "the player sets up a table to craft on",
)


# Achievement counters after the inventory and the 6 extras (newer Crafter datasets): what
# the player did, told even where the inventory did not change (a full drink bar, food).
_CRAFTER_EXTRAS = 6
_CRAFTER_ACHIEVEMENTS = (
    "collect_coal",
    "collect_diamond",
    "collect_drink",
    "collect_iron",
    "collect_sapling",
    "collect_stone",
    "collect_wood",
    "defeat_skeleton",
    "defeat_zombie",
    "eat_cow",
    "eat_plant",
    "make_iron_pickaxe",
    "make_iron_sword",
    "make_stone_pickaxe",
    "make_stone_sword",
    "make_wood_pickaxe",
    "make_wood_sword",
    "place_furnace",
    "place_plant",
    "place_stone",
    "place_table",
    "wake_up",
)
_CRAFTER_DEEDS: dict[str, Sequence[str]] = {
    "collect_drink": _CRAFTER_GAINS["drink"],
    "collect_sapling": _CRAFTER_GAINS["sapling"],
    "collect_wood": _CRAFTER_GAINS["wood"],
    "collect_stone": _CRAFTER_GAINS["stone"],
    "collect_coal": _CRAFTER_GAINS["coal"],
    "collect_iron": _CRAFTER_GAINS["iron"],
    "collect_diamond": ("the player mines a diamond", "digging out a diamond"),
    "eat_cow": (
        "the player slays a cow and eats it",
        "hunting down a cow for meat",
        "the player strikes a cow until it is eaten",
    ),
    "eat_plant": ("the player eats a ripe plant", "harvesting a plant to eat"),
    "defeat_zombie": (
        "the player kills a zombie",
        "beating a zombie in a fight",
        "the player strikes down a green monster",
    ),
    "defeat_skeleton": ("the player kills a skeleton", "beating a skeleton in a cave"),
    "make_wood_pickaxe": _CRAFTER_GAINS["wood_pickaxe"],
    "make_wood_sword": _CRAFTER_GAINS["wood_sword"],
    "make_stone_pickaxe": ("the player crafts a stone pickaxe", "making a stone tool"),
    "make_stone_sword": ("the player crafts a stone sword", "making a stone weapon"),
    "make_iron_pickaxe": ("the player crafts an iron pickaxe", "making an iron tool"),
    "make_iron_sword": ("the player crafts an iron sword", "making an iron weapon"),
    "place_table": _CRAFTER_TABLE,
    "place_furnace": ("the player builds a furnace", "placing a stone furnace"),
    "place_plant": _CRAFTER_LOSSES["sapling"],
    "place_stone": _CRAFTER_LOSSES["stone"],
    "wake_up": ("the player wakes up", "getting up after sleep"),
}


def _crafter_events(s: np.ndarray, rng: np.random.Generator) -> list[str]:
    """What the player did over the clip: from achievement counters where the state has
    them (and health from the inventory), else from inventory changes alone."""
    n = len(_CRAFTER_ITEMS)
    change = s[-1, :n] - s[0, :n]
    first = n + _CRAFTER_EXTRAS
    last = first + len(_CRAFTER_ACHIEVEMENTS)
    if s.shape[1] >= last:
        done = s[-1, first:last] - s[0, first:last]
        events = [
            pick(rng, _CRAFTER_DEEDS[name])
            for name, d in zip(_CRAFTER_ACHIEVEMENTS, done, strict=True)
            if d > 0
        ]
        if change[_CRAFTER_ITEMS.index("health")] < 0:
            events.append(pick(rng, _CRAFTER_LOSSES["health"]))
        return events
    events = []
    made_tool = any(change[_CRAFTER_ITEMS.index(tool)] > 0 for tool in _CRAFTER_WOOD_TOOLS)
    for i, item in enumerate(_CRAFTER_ITEMS):
        if change[i] > 0 and item in _CRAFTER_GAINS:
            events.append(pick(rng, _CRAFTER_GAINS[item]))
        elif change[i] < 0 and item == "wood" and not made_tool:
            # wood is spent on a tool (gained in the same clip) or else on a table
            events.append(pick(rng, _CRAFTER_TABLE))
        elif change[i] < 0 and item in _CRAFTER_LOSSES:
            events.append(pick(rng, _CRAFTER_LOSSES[item]))
    return events


def caption_crafter(s: np.ndarray, rng: np.random.Generator) -> str:
    """A Crafter clip's caption from its states ``(F, D)`` (``CrafterEnv`` layout)."""
    n = len(_CRAFTER_ITEMS)
    events = _crafter_events(s, rng)
    moved = np.abs(s[-1, n : n + 2] - s[0, n : n + 2]).sum()
    night = float(s[:, n + 4].mean()) < 0.3
    sleeping = float(s[:, n + 5].mean()) > 0.5
    if sleeping:
        events.append(
            pick(rng, ("the player sleeps", "sleeping on the ground", "the player rests"))
        )
    if not events:
        events.append(
            pick(rng, ("the player walks around", "exploring the world", "wandering the grassland"))
            if moved > 1
            else pick(rng, ("the player stands still", "the player waits", "idling in place"))
        )
    text = " and ".join(events)
    if night:
        text += pick(rng, (" at night", " in the dark", " after sunset"))
    return pick(rng, ("{}", "in a blocky 2D world, {}", "top-down game: {}")).format(text)
