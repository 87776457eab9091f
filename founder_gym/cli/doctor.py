"""CLI command ``doctor``: the health of every stage of an existing run (each stage's
held-out diagnostic against a reference that needs no learning), as one table."""

from __future__ import annotations

import argparse

from rich.console import Console


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``doctor`` on the ``founder-gym`` parser."""
    p = sub.add_parser("doctor", help="the health of every stage of a run (one table)")
    p.add_argument("run", help="FOUNDER run directory (holds founder.json) or world-model run")
    p.set_defaults(func=_doctor)


def _doctor(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.common.health import format_health
    from founder_gym.eval.doctor import run_health

    rows = run_health(args.run)
    console.print(f"stage health of {args.run}", markup=False, highlight=False)
    console.print(format_health(rows), markup=False, highlight=False, soft_wrap=True)
    return 0  # the table says what is unhealthy
