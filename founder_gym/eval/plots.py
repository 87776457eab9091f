"""Pictures of results (matplotlib, PNG): learning curves and comparison bars."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (files only, no screen)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, out: str | Path) -> Path:
    """Write ``fig`` as a PNG at ``out`` (folders created) and close it."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    pyplot().close(fig)
    return out


def read_metrics(path: str | Path) -> list[dict[str, float]]:
    """The JSON lines of a ``metrics.jsonl``.

    Raises:
        FileNotFoundError: missing file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no metrics at {path}")
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def plot_curves(
    runs: dict[str, str | Path], keys: tuple[str, ...], out: str | Path, title: str = ""
) -> Path:
    """One panel per metric key, one line per run (label -> ``metrics.jsonl``)."""
    plt = pyplot()
    legend_rows = (len(runs) + 1) // 2
    height = 3.2 + 0.3 * legend_rows
    fig, axes = plt.subplots(1, len(keys), figsize=(4.5 * len(keys), height), squeeze=False)
    for label, path in runs.items():
        rows = read_metrics(path)
        for ax, key in zip(axes[0], keys, strict=True):
            points = [(r["step"], r[key]) for r in rows if key in r]
            if points:
                ax.plot(*zip(*points, strict=True), label=label)
    for ax, key in zip(axes[0], keys, strict=True):
        ax.set_xlabel("gradient step")
        ax.set_ylabel(key)
        ax.grid(alpha=0.3)
    # The legend goes below the panels, where it hides no curve.
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=7, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.3 * legend_rows / height, 1, 1))
    return save_figure(fig, out)


def plot_comparison(result: dict[str, Any], out: str | Path) -> Path:
    """Grouped bars of :func:`founder_gym.eval.compare.comparison` (tasks x methods)."""
    import numpy as np

    plt = pyplot()
    tasks = [t for t in result["cells"] if t != "overall"]
    methods = result["methods"]
    width = 0.8 / max(len(methods), 1)
    fig, ax = plt.subplots(figsize=(max(4.0, 1.6 * len(tasks)), 3.4))
    for k, method in enumerate(methods):
        cells = [result["cells"][t][method] for t in tasks]
        means = [c["mean"] if c else np.nan for c in cells]
        stds = [c["std"] if c else 0.0 for c in cells]
        ax.bar(np.arange(len(tasks)) + k * width, means, width, yerr=stds, label=method, capsize=2)
    ax.set_xticks(np.arange(len(tasks)) + width * (len(methods) - 1) / 2, tasks, rotation=20)
    ax.set_ylabel("normalized score")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out)
