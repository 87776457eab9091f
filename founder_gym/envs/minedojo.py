"""MineDojo tasks in the prompt-goal interface (needs the ``minedojo`` package).

MineDojo needs Minecraft and Java, which cannot be installed on every machine, so these
ids are registered lazily: making one without ``minedojo`` raises an ``ImportError`` that
says what to install. What is tested here is only the translation logic of this adapter
(observation to image, action mapping, success from inventory and kill counts), against an
in-test object that follows MineDojo's documented observation and action layout; the
adapter has not been run against a real MineDojo install on these machines.

Tasks (the paper's five, prompts from its table) and the MineDojo task ids they make:

===========  =========================  ==================================================
id suffix    prompt                     MineDojo task id (``task_id=`` overrides)
===========  =========================  ==================================================
hunt-cow     hunt a cow                 combat_cow_plains_diamond_armors_iron_sword_shield
shear-sheep  shear a sheep              harvest_wool_with_shears_and_sheep
chop-trees   chop trees to obtain log   harvest_1_log
milk-cow     obtain milk from a cow     harvest_milk_with_empty_bucket_and_cow
hunt-sheep   hunt a sheep               combat_sheep_plains_diamond_armors_iron_sword_shield
===========  =========================  ==================================================

Success: the count of the task's item in ``obs["inventory"]`` (``name``/``quantity``
arrays) rises above its value at reset, or, for hunting, the kill count
``info["stat"]["kill_entity"][mob]`` rises above its value at the episode's first step.

Observation: MineDojo's ``obs["rgb"]`` is uint8 ``(3, H, W)`` at ``sim_size`` (the paper's
128x128); it is transposed and resized to ``image_size``.

Actions: the reduced 5-slot multi-discrete space the paper uses for Harvest and Combat
tasks, ``MultiDiscrete([4, 3, 3, 3, 3])``, mapped onto MineDojo's 8-slot vector
``[fwd/back (3), left/right (3), jump/sneak/sprint (4), pitch (25), yaw (25),
functional (8), craft arg (244), inventory arg (36)]``:

====  ========================================  ======================================
slot  values                                    MineDojo slots written
====  ========================================  ======================================
0     0 noop, 1 forward, 2 back, 3 jump forward  0 <- 0/1/2/1, 2 <- 1 (jump) for value 3
1     0 noop, 1 strafe left, 2 strafe right      1 <- 0/1/2
2     0 keep, 1 look up, 2 look down (15 deg)    3 <- 12/11/13 (12 = no pitch change)
3     0 keep, 1 turn left, 2 turn right (15 deg) 4 <- 12/11/13 (12 = no yaw change)
4     0 noop, 1 attack, 2 use                   5 <- 0/3/1 (MineDojo: 1 use, 3 attack)
====  ========================================  ======================================

Slots 6 and 7 (craft and inventory arguments) stay 0.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from PIL import Image

from founder_gym.envs.prompt_env import PromptEnv

INSTALL_HINT = (
    "MineDojo tasks need the 'minedojo' package (and Java 8 for its Minecraft backend): "
    "see https://docs.minedojo.org for installation, then `pip install minedojo`. "
    "Without it, use the Crafter tasks (founder/crafter-...-v0), which run anywhere."
)
REDUCED_NVEC: tuple[int, ...] = (4, 3, 3, 3, 3)
MINEDOJO_NVEC: tuple[int, ...] = (3, 3, 4, 25, 25, 8, 244, 36)
CAMERA_NOOP = 12
FUNCTIONAL_USE = 1
FUNCTIONAL_ATTACK = 3
DEFAULT_SIM_SIZE = 128
EPISODE_STEPS = 500
STATE_DIM = 4  # life stats and position when available; zeros otherwise


@dataclass(frozen=True)
class MineDojoTask:
    """How one task is made and judged.

    Attributes:
        task_id: the MineDojo programmatic task id.
        item: inventory item whose count rising means success, or None.
        mob: entity whose kill count rising means success, or None.
    """

    task_id: str
    item: str | None = None
    mob: str | None = None


TASKS: dict[str, MineDojoTask] = {
    "hunt-cow": MineDojoTask("combat_cow_plains_diamond_armors_iron_sword_shield", "beef", "cow"),
    "shear-sheep": MineDojoTask("harvest_wool_with_shears_and_sheep", "wool"),
    "chop-trees": MineDojoTask("harvest_1_log", "log"),
    "milk-cow": MineDojoTask("harvest_milk_with_empty_bucket_and_cow", "milk_bucket"),
    "hunt-sheep": MineDojoTask(
        "combat_sheep_plains_diamond_armors_iron_sword_shield", "mutton", "sheep"
    ),
}


def to_minedojo_action(action: np.ndarray) -> np.ndarray:
    """Map a reduced action ``(5,)`` to MineDojo's 8-slot action vector ``(8,)`` int64."""
    move, strafe, pitch, yaw, functional = (int(v) for v in action)
    out = np.zeros(len(MINEDOJO_NVEC), np.int64)
    out[0] = (0, 1, 2, 1)[move]
    out[2] = 1 if move == 3 else 0
    out[1] = strafe
    out[3] = (CAMERA_NOOP, CAMERA_NOOP - 1, CAMERA_NOOP + 1)[pitch]
    out[4] = (CAMERA_NOOP, CAMERA_NOOP - 1, CAMERA_NOOP + 1)[yaw]
    out[5] = (0, FUNCTIONAL_ATTACK, FUNCTIONAL_USE)[functional]
    return out


def rgb_to_image(rgb: np.ndarray, image_size: int) -> np.ndarray:
    """MineDojo's uint8 ``(3, H, W)`` frame as uint8 ``(S, S, 3)``.

    Raises:
        ValueError: the frame is not uint8 ``(3, H, W)``.
    """
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[0] != 3:
        raise ValueError(
            f"MineDojo obs['rgb'] must be uint8 (3, H, W), got {rgb.dtype} {rgb.shape}"
        )
    frame = np.ascontiguousarray(rgb.transpose(1, 2, 0))
    if frame.shape[:2] != (image_size, image_size):
        frame = np.asarray(Image.fromarray(frame).resize((image_size, image_size), Image.BILINEAR))
    return frame


def inventory_count(obs: dict[str, Any], item: str) -> int:
    """Total quantity of ``item`` in MineDojo's ``obs["inventory"]`` (name/quantity arrays)."""
    inventory = obs["inventory"]
    names = np.asarray(inventory["name"]).astype(str)
    quantities = np.asarray(inventory["quantity"])
    return int(quantities[names == item].sum())


def kill_count(info: dict[str, Any], mob: str) -> int:
    """``info["stat"]["kill_entity"][mob]``, 0 when MineDojo does not report it."""
    return int(info.get("stat", {}).get("kill_entity", {}).get(mob, 0))


class MineDojoEnv(PromptEnv):
    """One MineDojo task (``founder/minedojo-{task}-v0``).

    Args:
        task: a key of :data:`TASKS`.
        image_size: side of the square ``image`` observation.
        sim_size: the MineDojo render size (square).
        task_id: MineDojo task id (default: the table's).
        episode_steps: steps before truncation.
        sim: an already made MineDojo-like env (tests); by default ``minedojo.make``.
        prompt: default text prompt (default: the paper's).
        render_mode: ``"rgb_array"`` or None.

    Raises:
        ImportError: ``minedojo`` is not installed (and no ``sim`` was given).
    """

    def __init__(
        self,
        task: str,
        image_size: int = 64,
        sim_size: int = DEFAULT_SIM_SIZE,
        task_id: str | None = None,
        episode_steps: int = EPISODE_STEPS,
        sim: Any = None,
        prompt: str | None = None,
        render_mode: str | None = None,
    ) -> None:
        if task not in TASKS:
            raise ValueError(f"unknown minedojo task {task!r}; known: {sorted(TASKS)}")
        self.spec_task = TASKS[task]
        if sim is None:
            try:
                minedojo = importlib.import_module("minedojo")
            except ImportError as error:
                raise ImportError(f"founder/minedojo-{task}-v0: {INSTALL_HINT}") from error
            sim = minedojo.make(
                task_id=task_id or self.spec_task.task_id, image_size=(sim_size, sim_size)
            )
        super().__init__(
            f"minedojo-{task}",
            spaces.MultiDiscrete(REDUCED_NVEC),
            STATE_DIM,
            image_size=image_size,
            prompt=prompt,
            render_mode=render_mode,
        )
        self.sim = sim
        self.episode_steps = episode_steps
        self._obs: dict[str, Any] | None = None
        self._start_items = 0
        self._kill_base: int | None = None
        self._t = 0

    def _reset_world(self) -> None:
        if hasattr(self.sim, "seed"):
            self.sim.seed(int(self.np_random.integers(2**31)))
        self._obs = self.sim.reset()
        item = self.spec_task.item
        self._start_items = inventory_count(self._obs, item) if item else 0
        # MineDojo reports kill counts in step infos only: the first step's count is the
        # baseline (a kill on the very first step of an episode is not counted).
        self._kill_base: int | None = None
        self._t = 0

    def _step_world(self, action: np.ndarray) -> tuple[float, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        self._obs, _, done, sim_info = self.sim.step(to_minedojo_action(action))
        self._t += 1
        task = self.spec_task
        killed = False
        if task.mob is not None:
            kills = kill_count(sim_info, task.mob)
            if self._kill_base is None:
                self._kill_base = kills
            killed = kills > self._kill_base
        got_item = (
            task.item is not None and inventory_count(self._obs, task.item) > self._start_items
        )
        success = bool(got_item or killed)
        truncated = (not done) and self._t >= self.episode_steps
        return float(success), bool(done), truncated, {"success": success}

    def _image(self) -> np.ndarray:
        return rgb_to_image(self._obs["rgb"], self.image_size)

    def _state(self) -> np.ndarray:
        life = self._obs.get("life_stats", {})
        location = self._obs.get("location_stats", {})
        values = [
            float(np.asarray(life.get("life", 0)).reshape(-1)[0]),
            float(np.asarray(life.get("food", 0)).reshape(-1)[0]),
            *np.asarray(location.get("pos", np.zeros(3)), np.float32).reshape(-1)[[0, 2]],
        ]
        return np.asarray(values, np.float32)

    def close(self) -> None:
        """Close the MineDojo simulator."""
        if getattr(self, "sim", None) is not None and hasattr(self.sim, "close"):
            self.sim.close()
        super().close()
