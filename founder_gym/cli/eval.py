"""CLI commands of the evaluation stage: ``evaluate`` (a saved agent with the task's
ground-truth reward), ``compare`` (a Table-1-style table over evaluated agents),
``report`` (one
Markdown page of a FOUNDER run), ``prompt-set`` (cross-embodiment or cross-view prompt videos)
and ``prompt-video`` (an 8-frame prompt video of a saved expert)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.console import Console

from founder_gym.cli.common import add_backend_arguments


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the evaluation commands on the ``founder-gym`` parser."""
    _add_evaluate(sub)
    _add_compare(sub)
    _add_prompt_set(sub)
    _add_report(sub)
    _add_prompt_video(sub)


def _add_evaluate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="evaluate a saved agent on a task (ground-truth reward)")
    p.add_argument("agent", help="directory written by `founder-gym learn --out`")
    p.add_argument("--task", required=True, help="task name or env id")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--video-dir", help="write a GIF of the episodes here")
    p.add_argument(
        "--pseudo",
        action="store_true",
        help="also record the agent's own reward along its rollouts and plot real vs pseudo "
        "return (FOUNDER, w/o TempD, WM-CLIP)",
    )
    p.add_argument(
        "--workers", type=int, default=2, help="Ray tasks the episodes are cut into (--backend ray)"
    )
    add_backend_arguments(p, "evaluation episodes")
    p.set_defaults(func=_evaluate)


def _add_compare(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="Table-1-style comparison of evaluated agents")
    p.add_argument("agents", nargs="+", help="saved agent directories (evaluated)")
    p.add_argument("--tasks", nargs="+", help="rows (default: every evaluated task)")
    p.add_argument("--out", default="runs/results", help="folder for the Markdown and JSON")
    p.set_defaults(func=_compare)


def _add_prompt_set(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("prompt-set", help="cross-embodiment or cross-view prompt videos")
    p.add_argument("kind", choices=("cross-embodiment", "cross-view"))
    p.add_argument("--datasets", default="runs/datasets", help="folder of the datasets")
    p.add_argument("--pattern", default="cpu-small-{domain}-v0", help="dataset folder names")
    p.add_argument("--out", default="runs/prompts", help="writes OUT/KIND/*.npy, manifest")
    p.set_defaults(func=_prompt_set)


def _add_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="one Markdown page of a FOUNDER run and its agents")
    p.add_argument("run", help="FOUNDER run directory (holds founder.json)")
    p.add_argument("--agents", nargs="*", default=[], help="saved agents to list")
    p.add_argument("--out", help="Markdown file (default RUN/report.md)")
    p.add_argument(
        "--html",
        action="store_true",
        help="also write the page as one self-contained HTML file beside it (images embedded)",
    )
    p.add_argument(
        "--model",
        help="the mini VLM's weights file that grounds the goal pictures (default: the VLM "
        "each agent recorded)",
    )
    p.set_defaults(func=_report)


def _add_prompt_video(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("prompt-video", help="render an 8-frame prompt video of a saved expert")
    p.add_argument("--from", dest="dataset", required=True, help="dataset holding experts/")
    p.add_argument("--task", required=True, help="the task the expert performs")
    p.add_argument("--camera", help="DMC camera id or name, or kitchen view")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help=".npy file (a GIF is written beside it)")
    p.set_defaults(func=_prompt_video)


def _evaluate(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.agents import Founder
    from founder_gym.agents.kinds import load_agent
    from founder_gym.eval.evaluate import evaluate, write_evaluation

    agent = load_agent(args.agent, args.task)
    trace_fn = None
    if args.pseudo:
        from founder_gym.eval.pseudo_reward import pseudo_reward_fn

        if not isinstance(agent, Founder):
            raise ValueError(f"{args.agent}: --pseudo needs a FOUNDER agent")
        trace_fn = pseudo_reward_fn(agent)
    if args.backend == "ray":
        from founder_gym.eval.ray_evaluate import evaluate_on_ray

        if args.video_dir:
            raise ValueError("--video-dir needs --backend local (each Ray task runs apart)")
        result = evaluate_on_ray(
            args.agent if trace_fn is None else agent,
            args.task,
            n_episodes=args.episodes,
            seed=args.seed,
            workers=args.workers,
            address=args.address,
            trace_fn=trace_fn,
        )
    else:
        result = evaluate(
            agent,
            args.task,
            n_episodes=args.episodes,
            seed=args.seed,
            video_dir=args.video_dir,
            trace_fn=trace_fn,
        )
    console.print(
        f"{result['env_id']}: mean return {result['mean_return']:.1f}, "
        f"normalized {result['mean_normalized']:.3f} over {args.episodes} episodes"
        + (f", success {result['success_rate']:.2f}" if result["success_rate"] is not None else "")
    )
    out = Path(args.agent) / "eval" / f"{Path(result['env_id']).name}-seed{args.seed}.json"
    if trace_fn is not None:
        from founder_gym.eval.pseudo_reward import plot_real_vs_pseudo, real_pseudo_correlation

        result["real_pseudo_correlation"] = real_pseudo_correlation(result)
        picture = plot_real_vs_pseudo(result, out.with_suffix(".png"))
        console.print(
            f"real vs pseudo reward: Pearson {result['real_pseudo_correlation']:.3f}; "
            f"wrote {picture}"
        )
    console.print(f"wrote {write_evaluation(args.agent, result, args.seed)}")
    return 0


def _compare(args: argparse.Namespace, console: Console) -> int:
    from rich.table import Table

    from founder_gym.eval.compare import comparison, to_markdown

    result = comparison(args.agents, args.tasks)
    table = Table(title="normalized score, mean +- std over seeds (number of seeds)")
    table.add_column("task")
    for method in result["methods"]:
        table.add_column(method, justify="right")
    for row, cells in result["cells"].items():
        table.add_row(
            row,
            *[
                "-"
                if c is None
                else (
                    f"{c['mean']:.2f}"
                    if row == "overall"
                    else f"{c['mean']:.2f} +- {c['std']:.2f} ({c['seeds']})"
                )
                for c in (cells[m] for m in result["methods"])
            ],
        )
    console.print(table)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "comparison.md").write_text(to_markdown(result) + "\n")
    (out / "comparison.json").write_text(json.dumps(result, indent=2))
    from founder_gym.eval.plots import plot_comparison

    plot_comparison(result, out / "comparison.png")
    console.print(f"wrote {out / 'comparison.md'}, comparison.json and comparison.png")
    return 0


def _prompt_set(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.eval.prompt_sets import make_prompt_set

    manifest = make_prompt_set(args.kind, args.datasets, args.out, args.pattern)
    for video in manifest["videos"]:
        console.print(f"{video['file']}: prompt for {', '.join(video['target_tasks'])}")
    for video in manifest["missing"]:
        console.print(f"[yellow]skipped {video['name']}: {video['why']}[/yellow]")
    console.print(f"wrote {len(manifest['videos'])} videos to {Path(args.out) / args.kind}")
    return 0


def _report(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.eval.report import write_report

    vlm = None
    if args.model:
        from founder_gym.vlm import load_vlm

        vlm = load_vlm("mini", weights=args.model)
    written = write_report(args.run, args.agents, args.out, vlm)
    console.print(f"wrote {written}")
    if args.html:
        from founder_gym.eval.report_html import write_html_report

        console.print(f"wrote {write_html_report(written)}")
    return 0


def _prompt_video(args: argparse.Namespace, console: Console) -> int:
    import numpy as np

    from founder_gym.common.media import write_gif
    from founder_gym.eval.prompt_videos import render_prompt_video

    camera: int | str | None = args.camera
    if camera is not None and camera.isdigit():
        camera = int(camera)
    video = render_prompt_video(args.dataset, args.task, camera, args.seed)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.save(out, video)
    write_gif(out.with_suffix(".gif"), video.repeat(2, 1).repeat(2, 2), fps=8)
    console.print(f"wrote {out} {video.shape} and {out.with_suffix('.gif')}")
    return 0
