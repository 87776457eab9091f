"""A Table-1-style comparison of saved agents from their evaluation files.

Each agent directory holds ``agent.json`` (FOUNDER and its model-based baselines) or
``td3.json`` (offline TD3) or ``random.json`` (the uniform random policy), and
``eval/{task}-seed{s}.json`` files written by ``founder-gym evaluate``. Columns follow
``COLUMN_ORDER`` (FOUNDER first, the random policy last), whatever the agents' order.
Agents of one method (e.g. FOUNDER trained with two seeds) are the seeds of that method's
cell: the cell is the mean +- std over them of each agent's mean normalized score on the
task.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from founder_gym.agents.kinds import UNIVERSAL_SUFFIX, method_of
from founder_gym.methods import METHODS

COLUMN_ORDER = (
    *(entry.title for entry in METHODS.values()),
    *(f"{entry.title} {UNIVERSAL_SUFFIX}" for entry in METHODS.values()),
    "TD3",
    "TD3+BC",
    "IQL",
    "HILP",
    "random",
)


def collect_scores(agents: list[str | Path]) -> dict[str, dict[str, list[float]]]:
    """method -> task -> per-agent mean normalized score."""
    table: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for agent in map(Path, agents):
        method = method_of(agent)
        per_task: dict[str, list[float]] = defaultdict(list)
        for path in sorted((agent / "eval").glob("*.json")):
            result = json.loads(path.read_text())
            task = result["env_id"].removeprefix("founder/").removesuffix("-v0")
            per_task[task] += result["normalized"]
        for task, scores in per_task.items():
            table[method][task].append(float(np.mean(scores)))
    return table


def comparison(agents: list[str | Path], tasks: list[str] | None = None) -> dict[str, Any]:
    """Rows (tasks, then ``overall``) x columns (methods) of ``(mean, std, seeds)``."""
    table = collect_scores(agents)
    methods = sorted(table, key=lambda m: (*COLUMN_ORDER, m).index(m))
    tasks = tasks or sorted({t for m in table.values() for t in m})
    cells: dict[str, dict[str, Any]] = {}
    for task in tasks:
        cells[task] = {}
        for method in methods:
            values = table[method].get(task, [])
            cells[task][method] = (
                {"mean": float(np.mean(values)), "std": float(np.std(values)), "seeds": len(values)}
                if values
                else None
            )
    cells["overall"] = {}
    for method in methods:
        means = [cells[t][method]["mean"] for t in tasks if cells[t][method]]
        cells["overall"][method] = (
            {"mean": float(np.mean(means)), "std": 0.0, "seeds": len(means)} if means else None
        )
    return {"methods": methods, "tasks": tasks, "cells": cells}


def to_markdown(result: dict[str, Any]) -> str:
    methods = result["methods"]
    lines = ["| task | " + " | ".join(methods) + " |", "|---|" + "---:|" * len(methods)]
    for row, cells in result["cells"].items():
        parts = []
        for method in methods:
            cell = cells[method]
            if cell is None:
                parts.append("-")
            elif row == "overall":
                parts.append(f"{cell['mean']:.2f}")
            else:
                parts.append(f"{cell['mean']:.2f} +- {cell['std']:.2f} ({cell['seeds']})")
        lines.append(f"| {row} | " + " | ".join(parts) + " |")
    return "\n".join(lines)
