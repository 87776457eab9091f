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
    scores = task_scores(dataset)
    if scores:
        tables.append(task_scores_table(scores))
    return tables


BEST_FRACTION = 0.1  # the share of a part's episodes whose score the coverage table reports


def expert_coverage(dataset: OfflineDataset, best: float = BEST_FRACTION) -> list[dict]:
    """Per expert part (episodes whose source is ``expert`` on a task): its episodes and
    the mean and best-``best`` mean of the task's headline score (normalised return, or
    success), from the privileged rewards and successes the dataset stores.

    Returns:
        ``[{"task", "episodes", "metric", "mean", "best"}]``, sorted by task.
    """
    from founder_gym.tasks import get_task

    scores: dict[str, list[float]] = {}
    for i in range(len(dataset)):
        src = dataset.source(i)
        if src.get("policy") != "expert":
            continue
        task = src["task"]
        value = _score(task, dataset.privileged(i))
        if value is not None:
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


def _score(task: str, privileged: dict) -> float | None:
    """Episode score on ``task`` (normalised return or success) from the stored privileged
    rewards and successes; ``None`` where the episode stores neither for ``task``."""
    from founder_gym.tasks import get_task, normalized_score

    if get_task(task).metric == "success":
        key = f"success/{task}"
        return float(np.any(privileged[key])) if key in privileged else None
    key = f"reward/{task}"
    return normalized_score(task, float(np.sum(privileged[key]))) if key in privileged else None


def task_scores(dataset: OfflineDataset, best: float = BEST_FRACTION) -> list[dict]:
    """Every task's score on every source part: what the data shows of each task, including
    the tasks no part was recorded for (a cheetah run gait is paid by cheetah-flip's reward).

    Returns:
        ``[{"source", "task", "episodes", "metric", "mean", "best", "max"}]``, one row per
        (source part ``policy/task``, scored task), sorted; ``best`` is the mean of the
        part's best ``best`` share of episodes.
    """
    from founder_gym.tasks import get_task

    scores: dict[tuple[str, str], list[float]] = {}
    for i in range(len(dataset)):
        src = dataset.source(i)
        part = f"{src.get('policy', '?')}/{src.get('task', '?')}"
        privileged = dataset.privileged(i)
        tasks = {k.split("/", 1)[1] for k in privileged if k.startswith(("reward/", "success/"))}
        for task in tasks:
            value = _score(task, privileged)
            if value is not None:
                scores.setdefault((part, task), []).append(value)
    rows = []
    for (part, task), values in sorted(scores.items()):
        ordered = np.sort(values)[::-1]
        rows.append(
            {
                "source": part,
                "task": task,
                "episodes": len(values),
                "metric": get_task(task).metric,
                "mean": float(np.mean(values)),
                "best": float(np.mean(ordered[: max(1, round(best * len(values)))])),
                "max": float(ordered[0]),
            }
        )
    return rows


def task_scores_table(rows: list[dict], best: float = BEST_FRACTION) -> Table:
    """:func:`task_scores` as a table."""
    table = Table(title="every task's score per source part (ground truth)")
    for name in ("source", "task", "episodes", "metric", "mean", f"best {best:.0%}", "max"):
        left = name in ("source", "task", "metric")
        table.add_column(name, justify="left" if left else "right")
    for r in rows:
        metric = "normalized" if r["metric"] == "return" else "success"
        values = (f"{r[k]:.2f}" for k in ("mean", "best", "max"))
        table.add_row(r["source"], r["task"], str(r["episodes"]), metric, *values)
    return table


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
