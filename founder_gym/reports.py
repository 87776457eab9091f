"""Tables of the package's metadata for the terminal (rich)."""

from __future__ import annotations

from rich.table import Table

from founder_gym.tasks import TASKS


def tasks_table() -> Table:
    """Every registered task: id, prompt, normalisation scores, episode length."""
    table = Table(title="founder-gym tasks")
    for name in ("id", "domain", "prompt", "random", "expert", "steps"):
        table.add_column(name, justify="right" if name in ("random", "expert", "steps") else "left")
    for spec in TASKS.values():
        table.add_row(
            spec.env_id,
            spec.domain,
            spec.prompt,
            f"{spec.random_score:g}",
            f"{spec.expert_score:g}",
            str(spec.episode_steps),
        )
    return table
