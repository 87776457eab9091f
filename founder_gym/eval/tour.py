"""``founder-gym tour``: a random policy on every registered task.

Lists the tasks and rolls out a random policy on each, writing a GIF grid of each
rollout's first frames and a table of random returns (a quick check that every simulator
runs and renders on this machine).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from founder_gym.common.media import label_video, video_grid, write_gif
from founder_gym.eval.rollouts import RolloutResult, random_rollout
from founder_gym.registry import registered_ids
from founder_gym.reports import tasks_table
from founder_gym.tasks import get_task


@dataclass(frozen=True)
class TourConfig:
    """Settings of the tour.

    Attributes:
        out_dir: where the GIF, Markdown table and JSON results go.
        seed: seed of every rollout.
        gif_frames: leading frames of each rollout shown in the GIF grid.
        gif_columns: tasks per row of the grid.
        env_ids: the tasks to roll out (default: every id whose simulator is installed).
    """

    out_dir: Path = Path("runs/tour")
    seed: int = 0
    gif_frames: int = 32
    gif_columns: int = 5
    env_ids: tuple[str, ...] | None = None


def results_table(results: list[RolloutResult]) -> Table:
    """A rich table of random-policy returns."""
    table = Table(title="Random policy, one episode per task")
    for name in ("task", "steps", "return", "success", "normalized"):
        table.add_column(name, justify="left" if name == "task" else "right")
    for r in results:
        table.add_row(
            r.env_id, str(r.steps), f"{r.episode_return:.1f}", _success(r), f"{r.normalized:.3f}"
        )
    return table


def _success(result: RolloutResult) -> str:
    return "-" if result.success is None else str(int(result.success))


def results_markdown(results: list[RolloutResult]) -> str:
    """The same table as Markdown."""
    lines = ["| task | steps | return | normalized |", "|---|---:|---:|---:|"]
    lines += [
        f"| {r.env_id} | {r.steps} | {r.episode_return:.1f} | {r.normalized:.3f} |" for r in results
    ]
    return "\n".join(lines) + "\n"


def run_tour(config: TourConfig | None = None, console: Console | None = None) -> Path:
    """Run the tour; return the output directory."""
    config = config or TourConfig()
    console = console or Console()
    console.print(tasks_table())
    ids = list(config.env_ids or registered_ids(runnable=True))
    results: list[RolloutResult] = []
    with Progress(console=console) as progress:
        bar = progress.add_task("random rollouts", total=len(ids))
        for env_id in ids:
            progress.update(bar, description=f"random rollout {env_id}")
            results.append(random_rollout(env_id, config.seed, config.gif_frames))
            progress.advance(bar)
    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    videos = [label_video(r.frames, get_task(r.env_id).name, scale=2) for r in results]
    gif = write_gif(out / "random_rollouts.gif", video_grid(videos, config.gif_columns, scale=1))
    (out / "random_returns.md").write_text(results_markdown(results))
    (out / "random_returns.json").write_text(
        json.dumps(
            [
                {
                    "env_id": r.env_id,
                    "return": r.episode_return,
                    "success": r.success,
                    "normalized": r.normalized,
                }
                for r in results
            ],
            indent=2,
        )
    )
    console.print(results_table(results))
    console.print(f"rollout grid: {gif}\nreturns table: {out / 'random_returns.md'}")
    return out
