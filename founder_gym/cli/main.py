"""``founder-gym``: one command line for every stage of the pipeline.

Subcommands:
    tasks        print the task table (ids, prompts, normalisation scores)
    demo         the end-to-end pipeline on the embedded defaults (make demo)
    tour         a random policy on every task
    collect      collect a reward-free offline dataset (random, explore, expert, recipes)
    dataset      info, view or import-genrl a dataset
    expert       train, evaluate, export or list the privileged experts
    embed        cache the VLM clip embeddings of every dataset step
    vlm          train or evaluate the mini VLM, or train a text-to-video aligner
    pretrain     pretrain the world model (wm), mapping or distance predictor; export a bundle
    encode       store a world model's posterior states of a dataset
    learn        learn a FOUNDER (or baseline) policy for a text or video prompt, or the
                 universal policy for every prompt (--universal)
    ground       a prompt's goal state as a picture (decoded z_g, heads, nearest frames)
    baseline     an offline TD3 (or TD3+BC) or HILP baseline, or the random policy as an
                 agent
    evaluate     evaluate a saved agent with the task's ground-truth reward
    compare      a Table-1-style table over evaluated agents
    reward-eval  Table 3: reward consistency of each method on the policies' test episodes
    prompt-set   cross-embodiment or cross-view prompt videos
    report       one Markdown page of a FOUNDER run and its agents
    doctor       the health of every stage of a run (held-out diagnostic vs its reference)
    prompt-video render an 8-frame prompt video of a saved expert
    serve        a local page: type a prompt, see its goal, a rollout and the comparison
    study        one domain's study: every method, task and seed, compared, into results/
    readme-tables  rewrite the README's result tables from results/

``tasks``, ``demo`` and ``tour`` live here; every stage's commands live in a module of
``founder_gym.cli`` with an ``add_commands`` function: ``data`` (collect, dataset), ``expert`` (expert), ``vlm``
(embed, vlm), ``worldmodel`` (pretrain wm, encode), ``grounding`` (pretrain mapping, pretrain
distance), ``agents`` (learn, ground), ``baselines`` (baseline), ``eval`` (evaluate, compare,
prompt-set, report, prompt-video), ``reward_eval`` (reward-eval), ``doctor`` (doctor), ``serve`` (serve) and ``study`` (study, readme-tables).

Data-parallel training: ``torchrun --nproc-per-node N founder-gym pretrain wm|mapping|distance
...`` or ``... founder-gym learn ...`` trains over N processes
(:mod:`founder_gym.common.distributed`); other commands refuse to run under torchrun.

Errors of the user's input or files (a bad argument, a missing dataset or checkpoint, a
non-finite loss, a missing optional dependency) print one ``error: ...`` line and exit with
status 2; any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from rich.console import Console

from founder_gym.cli import (
    agents,
    baselines,
    data,
    doctor,
    expert,
    grounding,
    reward_eval,
    serve,
    study,
    vlm,
    worldmodel,
)
from founder_gym.cli import eval as evaluation

PIPED_WIDTH = 160
DATA_PARALLEL = ("pretrain wm", "pretrain mapping", "pretrain distance", "learn")


def _cmd_tasks(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.reports import tasks_table

    console.print(tasks_table())
    return 0


def _cmd_demo(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.demo import DemoConfig, run_demo

    pretrained = {"pretrained": None} if args.from_scratch else {}
    run_demo(DemoConfig(out_dir=Path(args.out), seed=args.seed, **pretrained), console)
    return 0


def _cmd_tour(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.eval.tour import TourConfig, run_tour

    run_tour(TourConfig(out_dir=Path(args.out), seed=args.seed), console)
    return 0


def _add_main_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tasks", help="print the task table")
    p.set_defaults(func=_cmd_tasks)

    p = sub.add_parser("demo", help="run the end-to-end pipeline demo (~40 min on 2 cores)")
    p.add_argument("--out", default="runs/demo", help="output directory (default: runs/demo)")
    p.add_argument("--seed", type=int, default=0, help="seed of every stage (default: 0)")
    p.add_argument(
        "--from-scratch",
        action="store_true",
        help="train the world model, mapping, distance and aligner on the demo's dataset "
        "instead of installing the shipped cheetah bundle (the world model alone: ~25 min)",
    )
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("tour", help="a random policy on every task (GIF grid, returns)")
    p.add_argument("--out", default="runs/tour", help="output directory (default: runs/tour)")
    p.add_argument("--seed", type=int, default=0, help="rollout seed (default: 0)")
    p.set_defaults(func=_cmd_tour)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``founder-gym``."""
    parser = argparse.ArgumentParser(prog="founder-gym", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    _add_main_commands(sub)
    data.add_commands(sub)
    expert.add_commands(sub)
    vlm.add_commands(sub)
    # `pretrain` is shared: the world-model and grounding stages both register on it.
    pretrain = sub.add_parser("pretrain", help="pretrain a FOUNDER stage offline")
    pretrain_sub = pretrain.add_subparsers(dest="pretrain_command", required=True)
    worldmodel.add_commands(sub, pretrain_sub)
    grounding.add_commands(sub, pretrain_sub)
    agents.add_commands(sub)
    agents.add_pretrain_commands(pretrain_sub)
    baselines.add_commands(sub)
    evaluation.add_commands(sub)
    reward_eval.add_commands(sub)
    doctor.add_commands(sub)
    serve.add_commands(sub)
    study.add_commands(sub)
    return parser


def _user_errors() -> tuple[type[Exception], ...]:
    """The exceptions ``main`` prints as one ``error:`` line: wrong input or files, never bugs
    (``RuntimeError``, ``TypeError``, ``AttributeError`` ... keep their traceback)."""
    from founder_gym.common.errors import CheckpointError, NonFiniteLossError
    from founder_gym.data.storage import DatasetError

    return (
        DatasetError,  # a ValueError
        CheckpointError,  # a FileNotFoundError
        NonFiniteLossError,  # a FloatingPointError
        ValueError,
        KeyError,
        FileNotFoundError,
        FileExistsError,
        FloatingPointError,
        ImportError,
    )


def _join_data_parallel(args: argparse.Namespace) -> bool:
    """Join torchrun's process group when launched by it (raises for a command that does
    not train data-parallel); whether this process prints (rank 0)."""
    from founder_gym.common import distributed

    if int(os.environ.get("WORLD_SIZE", "1") or 1) <= 1:
        return True
    command = " ".join(
        part for part in (args.command, getattr(args, "pretrain_command", None)) if part
    )
    if command not in DATA_PARALLEL:
        raise ValueError(
            f"founder-gym {command} does not train data-parallel; run it without torchrun "
            f"(data-parallel commands: {', '.join(DATA_PARALLEL)})"
        )
    return distributed.init_from_env(getattr(args, "device", "cpu")).is_main


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``founder-gym`` console script."""
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command, as typed
    # Piped or captured output gets wide lines instead of rich's 80-column wrapping.
    console = Console() if sys.stdout.isatty() else Console(width=PIPED_WIDTH)
    user_errors = _user_errors()
    try:
        console.quiet = not _join_data_parallel(args)  # ranks > 0 print nothing
        return args.func(args, console)
    except user_errors as error:
        shown = Console(stderr=True) if console.quiet else console  # ranks > 0 say it too
        shown.print(f"[red]error:[/red] {error}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
