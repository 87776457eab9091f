"""Every kind of saved agent folder in one table: how to recognise it, load it and name its
method. ``evaluate``, ``compare``, ``report``, the CLI and the demo all go through here.

A folder holds ``agent.json`` (FOUNDER and its model-based baselines), ``td3.json``
(offline TD3 or TD3+BC), ``iql.json`` (offline IQL with the prompt-probability reward),
``hilp.json`` (HILP) or ``random.json`` (the uniform random policy).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any


def _founder_method(path: Path) -> str:
    from founder_gym.methods import METHODS

    meta = json.loads((path / "agent.json").read_text())
    reward = meta.get("reward")
    title = METHODS[reward].title if reward in METHODS else f"? ({reward})"
    return f"{title} {UNIVERSAL_SUFFIX}" if meta.get("universal") else title


# A universal agent's column: its method's title and this (one policy for every prompt).
UNIVERSAL_SUFFIX = "(universal)"


def _td3_method(path: Path) -> str:
    bc = json.loads((path / "td3.json").read_text()).get("config", {}).get("bc_alpha")
    return "TD3+BC" if bc else "TD3"


def _load_founder(path: Path, env: str, env_kwargs: dict[str, Any]) -> Any:
    from founder_gym.agents.founder import Founder

    return Founder.load(path, env=env)


def _load_td3(path: Path, env: str, env_kwargs: dict[str, Any]) -> Any:
    from founder_gym.baselines.td3 import OfflineTD3

    return OfflineTD3.load(path, env=env)


def _load_iql(path: Path, env: str, env_kwargs: dict[str, Any]) -> Any:
    from founder_gym.baselines.iql import OfflineIQL

    return OfflineIQL.load(path, env=env)


def _load_hilp(path: Path, env: str, env_kwargs: dict[str, Any]) -> Any:
    from founder_gym.baselines.hilp import HILP

    return HILP.load(path, env=env)


def _load_random(path: Path, env: str, env_kwargs: dict[str, Any]) -> Any:
    from founder_gym.agents.random_agent import RandomPolicy

    return RandomPolicy.load(path, env, env_kwargs)


@dataclass(frozen=True)
class AgentKind:
    """One kind of agent folder: the file that marks it, its loader, its method's name."""

    marker: str
    load: Callable[[Path, str, dict[str, Any]], Any]
    method: Callable[[Path], str]


AGENT_KINDS: dict[str, AgentKind] = {
    "founder": AgentKind("agent.json", _load_founder, _founder_method),
    "td3": AgentKind("td3.json", _load_td3, _td3_method),
    "iql": AgentKind("iql.json", _load_iql, lambda path: "IQL"),
    "hilp": AgentKind("hilp.json", _load_hilp, lambda path: "HILP"),
    "random": AgentKind("random.json", _load_random, lambda path: "random"),
}


def agent_kind(path: str | Path) -> str:
    """The kind of the agent folder ``path``.

    Raises:
        FileNotFoundError: none of the markers is there.
    """
    path = Path(path)
    for name, kind in AGENT_KINDS.items():
        if (path / kind.marker).is_file():
            return name
    markers = ", ".join(k.marker for k in AGENT_KINDS.values())
    raise FileNotFoundError(
        f"{path} is not a saved agent: not a saved FOUNDER agent, offline TD3, offline IQL, "
        f"HILP or random policy (none of {markers})"
    )


def load_agent(path: str | Path, env: str, env_kwargs: dict[str, Any] | None = None) -> Any:
    """The agent saved in ``path``, for task or env id ``env`` (anything with ``predict``)."""
    path = Path(path)
    return AGENT_KINDS[agent_kind(path)].load(path, env, dict(env_kwargs or {}))


def method_of(path: str | Path) -> str:
    """The method name (a result table's column) of the agent folder ``path``."""
    path = Path(path)
    return AGENT_KINDS[agent_kind(path)].method(path)
