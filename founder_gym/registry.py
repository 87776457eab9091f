"""Every gymnasium id of founder-gym, registered in one place.

Ids are ``founder/{domain}-{task}-v0``. Entry points are strings, so registering loads no
simulator: the env module is imported by ``gymnasium.make``.
"""

from __future__ import annotations

import importlib.util

import gymnasium as gym

from founder_gym.tasks import OPTIONAL_DOMAINS, TASKS, TaskSpec

_ENTRY_POINTS: dict[str, str] = {
    "cheetah": "founder_gym.envs.dmc:DMCEnv",
    "walker": "founder_gym.envs.dmc:DMCEnv",
    "stickman": "founder_gym.envs.dmc:DMCEnv",
    "quadruped": "founder_gym.envs.dmc:DMCEnv",
    "reach": "founder_gym.envs.reach:ReachEnv",
    "kitchen": "founder_gym.envs.kitchen:KitchenEnv",
    "crafter": "founder_gym.envs.crafter:CrafterEnv",
    # Lazy: the entry point imports minedojo only when the env is made, and says what to
    # install when it is missing.
    "minedojo": "founder_gym.envs.minedojo:MineDojoEnv",
}


def _kwargs(spec: TaskSpec) -> dict[str, str]:
    if spec.domain == "reach":
        return {"target": spec.task}
    if spec.domain in ("kitchen", "crafter", "minedojo"):
        return {"task": spec.task}
    return {"domain": spec.domain, "task": spec.task}


def register_all() -> list[str]:
    """Register every task of :data:`founder_gym.tasks.TASKS`; return the ids (idempotent)."""
    ids = []
    for spec in TASKS.values():
        if spec.env_id not in gym.registry:
            gym.register(
                id=spec.env_id,
                entry_point=_ENTRY_POINTS[spec.domain],
                kwargs=_kwargs(spec),
                max_episode_steps=spec.episode_steps,
            )
        ids.append(spec.env_id)
    return ids


def registered_ids(domain: str | None = None, runnable: bool = False) -> list[str]:
    """The founder-gym ids, optionally of one domain only.

    Args:
        domain: keep this domain's ids only.
        runnable: drop the ids of optional domains whose package is not installed
            (``minedojo``).
    """
    ids = []
    for spec in TASKS.values():
        if domain is not None and spec.domain != domain:
            continue
        needs = OPTIONAL_DOMAINS.get(spec.domain)
        if runnable and needs is not None and importlib.util.find_spec(needs) is None:
            continue
        ids.append(spec.env_id)
    return ids
