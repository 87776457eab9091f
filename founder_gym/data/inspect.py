"""``founder-gym dataset info`` and ``dataset view``: what a dataset holds, in numbers and frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.table import Table

from founder_gym.common.media import label_video, video_grid, write_gif
from founder_gym.data.dataset import OfflineDataset


def info_tables(dataset: OfflineDataset) -> list[Table]:
    """A summary table, per-source counts, and action statistics."""
    summary = Table(title=f"dataset {dataset.root}")
    summary.add_column("field")
    summary.add_column("value", justify="right")
    summary.add_row("domain", dataset.domain)
    summary.add_row("episodes", str(len(dataset)))
    summary.add_row("total", f"{dataset.total_steps} steps")
    summary.add_row("image size", f"{dataset.image_size}x{dataset.image_size}")
    summary.add_row("action space", str(dataset.action_space))
    summary.add_row("disk size", f"{dataset.disk_bytes() / 2**20:.1f} MiB")

    sources: dict[tuple[str, str], list[int]] = {}
    for i in range(len(dataset)):
        src = dataset.source(i)
        entry = sources.setdefault((src.get("policy", "?"), src.get("task", "?")), [0, 0])
        entry[0] += 1
        entry[1] += int(dataset.lengths[i])
    per_source = Table(title="sources")
    for name in ("policy", "task", "episodes", "steps"):
        per_source.add_column(name, justify="right" if name in ("episodes", "steps") else "left")
    for (policy, task), (episodes, steps) in sorted(sources.items()):
        per_source.add_row(policy, task, str(episodes), str(steps))

    actions = (
        np.concatenate(
            [
                np.asarray(dataset.actions(i)).reshape(int(dataset.lengths[i]), -1)
                for i in range(len(dataset))
            ]
        )
        if len(dataset)
        else np.zeros((0, 1))
    )
    stats = Table(title="actions")
    for name in ("dim", "mean", "std", "min", "max"):
        stats.add_column(name, justify="right")
    for d in range(actions.shape[1]):
        col = actions[:, d].astype(np.float64)
        stats.add_row(
            str(d), f"{col.mean():.3f}", f"{col.std():.3f}", f"{col.min():.3f}", f"{col.max():.3f}"
        )
    tables = [summary, per_source, stats]
    coverage = expert_coverage(dataset)
    if coverage:
        tables.append(coverage_table(coverage))
    return tables


BEST_FRACTION = 0.1  # the share of a part's episodes whose score the coverage table reports


def expert_coverage(dataset: OfflineDataset, best: float = BEST_FRACTION) -> list[dict]:
    """Per expert part (episodes whose source is ``expert`` on a task): its episodes and
    the mean and best-``best`` mean of the task's headline score (normalised return, or
    success), from the privileged rewards and successes the dataset stores.

    Returns:
        ``[{"task", "episodes", "metric", "mean", "best"}]``, sorted by task.
    """
    from founder_gym.tasks import get_task, normalized_score

    scores: dict[str, list[float]] = {}
    for i in range(len(dataset)):
        src = dataset.source(i)
        if src.get("policy") != "expert":
            continue
        task = src["task"]
        privileged = dataset.privileged(i)
        if get_task(task).metric == "success":
            value = float(np.any(privileged[f"success/{task}"]))
        else:
            value = normalized_score(task, float(np.sum(privileged[f"reward/{task}"])))
        scores.setdefault(task, []).append(value)
    rows = []
    for task, values in sorted(scores.items()):
        top = np.sort(values)[::-1][: max(1, round(best * len(values)))]
        rows.append(
            {
                "task": task,
                "episodes": len(values),
                "metric": get_task(task).metric,
                "mean": float(np.mean(values)),
                "best": float(np.mean(top)),
            }
        )
    return rows


def coverage_table(rows: list[dict], best: float = BEST_FRACTION) -> Table:
    """:func:`expert_coverage` as a table."""
    table = Table(title="expert parts (task's ground-truth score)")
    for name in ("task", "episodes", "metric", "mean", f"best {best:.0%}"):
        table.add_column(name, justify="left" if name in ("task", "metric") else "right")
    for r in rows:
        metric = "normalized" if r["metric"] == "return" else "success"
        table.add_row(r["task"], str(r["episodes"]), metric, f"{r['mean']:.2f}", f"{r['best']:.2f}")
    return table


def view_gif(
    dataset: OfflineDataset, out: str | Path, episodes: int = 8, frames: int = 48, seed: int = 0
) -> Path:
    """A GIF grid of ``frames`` leading frames of random episodes."""
    if len(dataset) == 0:
        raise ValueError(f"{dataset.root}: the dataset has no episodes")
    rng = np.random.default_rng(seed)
    chosen = rng.choice(len(dataset), size=min(episodes, len(dataset)), replace=False)
    videos = []
    for i in sorted(chosen):
        clip = np.asarray(dataset.images(int(i))[:frames])
        src = dataset.source(int(i))
        videos.append(label_video(clip, f"{i} {src.get('policy', '')}", scale=2))
    return write_gif(out, video_grid(videos, columns=4, scale=1))
