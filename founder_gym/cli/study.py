"""CLI commands ``study`` (one domain's comparison of every method, resumable) and
``readme-tables`` (the README's result tables rewritten from ``results/``)."""

from __future__ import annotations

import argparse
import shlex

from rich.console import Console


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``study`` and ``readme-tables``."""
    p = sub.add_parser("study", help="one domain's study: every method, task and seed, compared")
    p.add_argument("domain", help="cheetah, walker, stickman, quadruped, kitchen, crafter, reach")
    p.add_argument("--preset", default="small", help="tiny, small (default) or paper")
    p.add_argument("--tasks", nargs="+", help="tasks (default: the paper's of the domain)")
    p.add_argument("--methods", nargs="+", help="model-based methods (default: the paper's)")
    p.add_argument("--no-universal", action="store_true", help="leave out the universal policy")
    p.add_argument("--td3-steps", type=int, help="TD3's gradient steps (0: left out)")
    p.add_argument("--hilp-steps", type=int, help="HILP's gradient steps (0: left out)")
    p.add_argument(
        "--iql-steps",
        type=int,
        help="IQL's gradient steps (0: left out; the baseline of discrete-action domains)",
    )
    p.add_argument("--seeds", nargs="+", type=int)
    p.add_argument("--episodes", type=int, help="evaluation episodes per agent and task")
    p.add_argument(
        "--stage-steps", nargs="+", metavar="STAGE=STEPS", help="FOUNDER's stage budgets"
    )
    p.add_argument("--dataset", help="an existing dataset (default: collect the domain's recipe)")
    p.add_argument("--recipe", help="the recipe to collect (default cpu-small-DOMAIN)")
    p.add_argument("--jobs", type=int, help="agents trained side by side (default 2)")
    p.add_argument("--model", help="the mini VLM's weights file (default: the shipped one)")
    p.add_argument(
        "--prompt-sets",
        nargs="+",
        choices=("cross-embodiment", "cross-view"),
        help="also prompt FOUNDER and GenRL with these prompt sets' videos (their own table)",
    )
    p.add_argument("--root", help="study folder (default runs/study/DOMAIN)")
    p.add_argument("--out", help="results folder (default results/DOMAIN)")
    p.add_argument(
        "--restore",
        action="store_true",
        help="first copy the agents committed in --out back into a study folder that lost "
        "them (same config and dataset content; their jobs are then done)",
    )
    p.add_argument(
        "--only",
        nargs="+",
        metavar="TEXT",
        help="run only the jobs whose names contain one of these (e.g. td3 hilp random), "
        "with the jobs they wait for; the results are still written from every job done",
    )
    p.add_argument("--plan", action="store_true", help="print the jobs and what is done; run none")
    p.add_argument(
        "--report",
        action="store_true",
        help="write the results from the jobs done so far (the rest listed as pending); run none",
    )
    p.set_defaults(func=_study)

    q = sub.add_parser("readme-tables", help="rewrite the README's result tables from results/")
    q.add_argument("--readme", default="README.md")
    q.add_argument("--results", default="results")
    q.set_defaults(func=_tables)


def _study(args: argparse.Namespace, console: Console) -> int:
    from pathlib import Path

    from founder_gym.cli.agents import parse_stage_steps
    from founder_gym.study import run_study
    from founder_gym.study.config import study_preset
    from founder_gym.study.plan import SelectionError, StudyLayout, plan_study, select_jobs
    from founder_gym.study.restore import RestoreError
    from founder_gym.study.results import ResultsOverwriteError

    config = study_preset(
        args.preset,
        args.domain,
        tasks=tuple(args.tasks) if args.tasks else None,
        methods=tuple(args.methods) if args.methods else None,
        universal=False if args.no_universal else None,
        td3_steps=args.td3_steps,
        hilp_steps=args.hilp_steps,
        iql_steps=args.iql_steps,
        seeds=tuple(args.seeds) if args.seeds else None,
        episodes=args.episodes,
        stage_steps=parse_stage_steps(args.stage_steps) if args.stage_steps else None,
        dataset=args.dataset,
        recipe=args.recipe,
        jobs=args.jobs,
        vlm_weights=args.model,
        prompt_sets=tuple(args.prompt_sets) if args.prompt_sets else None,
    )
    if args.plan:
        layout = StudyLayout(Path(args.root) if args.root else Path("runs/study") / args.domain)
        jobs = plan_study(config, layout)
        try:
            jobs = select_jobs(jobs, tuple(args.only)) if args.only else jobs
        except SelectionError as error:
            console.print(f"[red]{error}[/red]", highlight=False)
            return 2
        for job in jobs:
            mark = (
                "done"
                if job.is_done()
                else "each run"
                if not job.done
                else ("solo" if job.solo else "to do")
            )
            console.print(f"[{mark}] {job.name}", markup=False, highlight=False)
        return 0
    # the command that runs (or continues) the study, also when this call only reports
    command = "founder-gym " + " ".join(shlex.quote(a) for a in _study_argv(args.argv))
    say = lambda line: console.print(line, markup=False, highlight=False)  # noqa: E731
    try:
        summary, results = run_study(
            config,
            args.root,
            args.out,
            command,
            run=not args.report,
            restore=args.restore,
            say=say,
            only=tuple(args.only or ()),
        )
    except RestoreError as error:
        console.print(f"[red]cannot restore: {error}[/red]")
        return 2
    except (SelectionError, ResultsOverwriteError) as error:
        console.print(f"[red]{error}[/red]", highlight=False)
        return 2
    if args.report:
        console.print(f"wrote {results} from the jobs done so far; ran none")
        return 0
    console.print(
        f"{len(summary.ran)} jobs ran, {len(summary.kept)} were done before; wrote {results}"
    )
    if not summary.ok:
        console.print(
            f"[red]failed: {sorted(summary.failed)}; left out: {len(summary.blocked)} jobs "
            "waiting for them. Rerun the same command to continue.[/red]"
        )
        return 1
    return 0


def _study_argv(argv: list[str]) -> list[str]:
    """``argv`` without ``--report``, ``--restore`` and ``--only`` (with its values): the
    command that runs or continues the whole study."""
    kept, skipping = [], False
    for arg in argv:
        if arg == "--only" or arg.startswith("--only="):
            skipping = arg == "--only"
        elif skipping and not arg.startswith("--"):
            continue
        else:
            skipping = False
            if arg not in ("--report", "--restore"):
                kept.append(arg)
    return kept


def _tables(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.study.results import update_readme

    domains = update_readme(args.readme, args.results)
    console.print(f"rewrote the tables of {', '.join(domains) or 'no domain'} in {args.readme}")
    return 0
