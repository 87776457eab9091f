"""CLI commands of the dataset stage: ``collect`` and ``dataset info|view|import-genrl``."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console

from founder_gym.cli.common import add_backend_arguments


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the dataset commands on the ``founder-gym`` parser."""
    _add_collect(sub)
    _add_dataset(sub)


def _add_collect(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("collect", help="collect a reward-free offline dataset")
    p.add_argument("domain", help="cheetah, walker, quadruped, stickman, kitchen, crafter, reach")
    p.add_argument("--policy", choices=("random", "explore", "expert"), default="random")
    p.add_argument("--task", help="task the policy runs on (default: the domain's first)")
    p.add_argument("--steps", type=int, help="transitions the dataset holds when done")
    p.add_argument(
        "--recipe",
        help="a named mixture, e.g. cpu-small-cheetah (overrides --policy/--task/--steps)",
    )
    p.add_argument("--out", required=True, help="dataset directory (created, or resumed)")
    p.add_argument("--workers", type=int, default=1, help="collector (render) processes")
    p.add_argument(
        "--experts",
        help="folder of {task}-{stage}.safetensors experts (default: the shipped experts)",
    )
    p.add_argument(
        "--train-experts",
        action="store_true",
        help="train the domain's RL experts on the state first (DIR/experts/runs/, resumable)",
    )
    p.add_argument("--seed", type=int, default=0)
    add_backend_arguments(p, "collection jobs")
    p.set_defaults(func=_collect)


def _add_dataset(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("dataset", help="inspect or import datasets")
    dsub = p.add_subparsers(dest="dataset_command", required=True)
    q = dsub.add_parser("info", help="episodes, steps, sources, action statistics, disk size")
    q.add_argument("dir")
    q.add_argument("--json", help="also write every task's score per source part to this JSON file")
    q.set_defaults(func=_info)
    q = dsub.add_parser("view", help="a GIF grid of random episodes")
    q.add_argument("dir")
    q.add_argument("--out", help="GIF path (default: DIR/view.gif)")
    q.add_argument("--episodes", type=int, default=8)
    q.add_argument("--seed", type=int, default=0)
    q.set_defaults(func=_view)
    q = dsub.add_parser("import-genrl", help="convert a GenRL dataset directory")
    q.add_argument("source", help="directory of {idx}-{ts}-{uuid}-{len}.npz episodes")
    q.add_argument(
        "--task", required=True, help="the data's task, e.g. walker-run (sets the domain)"
    )
    q.add_argument("--out", required=True)
    q.set_defaults(func=_import_genrl)


def _collect(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.data.collect import ExpertSource, collect
    from founder_gym.data.recipes import Part, recipe
    from founder_gym.data.storage import steps_by_source
    from founder_gym.tasks import tasks_of_domain

    if args.recipe:
        parts = list(recipe(args.recipe, args.domain))
    else:
        if args.steps is None:
            raise SystemExit("collect: give --steps N or --recipe NAME")
        task = args.task or tasks_of_domain(args.domain)[0].name
        if not task.startswith(f"{args.domain}-"):
            task = f"{args.domain}-{task}"
        held = steps_by_source(args.out)
        others = sum(held.values()) - held.get((args.policy, task), 0)
        if args.steps - others <= 0:
            console.print(f"{args.out} already holds {sum(held.values())} steps (>= {args.steps})")
            return 0
        parts = [Part(args.policy, task, args.steps - others)]
    if args.experts and args.train_experts:
        raise SystemExit("collect: give --experts DIR or --train-experts, not both")
    report = collect(
        args.domain,
        parts,
        args.out,
        workers=args.workers,
        seed=args.seed,
        experts=ExpertSource(args.experts),
        train_experts=args.train_experts,
        backend=args.backend,
        address=args.address,
    )
    _log_collection(Path(args.out), args, report)
    console.print(
        f"wrote {report.episodes_written} episodes, {report.steps_written} steps in "
        f"{report.seconds:.0f} s ({report.steps_per_second:.0f} frames/s); "
        f"the dataset holds {report.total_steps} steps"
    )
    return 0


def _log_collection(out: Path, args: argparse.Namespace, report: object) -> None:
    """Append what this run wrote and how long it took to ``DIR/collect_runs.jsonl`` (a
    dataset's collection time is the sum over its resumed runs)."""
    import json
    import time

    entry = {
        "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "recipe": args.recipe,
        "policy": None if args.recipe else args.policy,
        "workers": args.workers,
        "steps_written": report.steps_written,
        "episodes_written": report.episodes_written,
        "seconds": round(report.seconds, 1),
        "total_steps": report.total_steps,
    }
    from founder_gym.data.collect import COLLECT_LOG

    with open(out / COLLECT_LOG, "a") as f:
        f.write(json.dumps(entry) + "\n")


def _info(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.data.inspect import info_tables, task_scores

    dataset = OfflineDataset(args.dir)
    for table in info_tables(dataset):
        console.print(table)
    if args.json:
        import json

        record = {"dataset": str(args.dir), "task_scores": task_scores(dataset)}
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(record, indent=2) + "\n")
        console.print(f"wrote {args.json}")
    return 0


def _view(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.data.inspect import view_gif

    out = Path(args.out) if args.out else Path(args.dir) / "view.gif"
    console.print(f"wrote {view_gif(OfflineDataset(args.dir), out, args.episodes, seed=args.seed)}")
    return 0


def _import_genrl(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.data.genrl_import import import_genrl

    steps = import_genrl(args.source, args.out, args.task)
    console.print(f"imported {steps} steps into {args.out}")
    return 0
