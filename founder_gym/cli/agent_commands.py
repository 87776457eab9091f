"""CLI commands of the agent stage: ``learn`` (FOUNDER and its baselines) and ``evaluate``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from rich.console import Console

REWARD_CHOICES = ("temporal_distance", "cosine", "wm_clip", "genrl", "genrl_tempd")


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the agent commands on the ``founder-gym`` parser."""
    p = sub.add_parser("learn", help="learn a FOUNDER (or baseline) policy for a prompt")
    p.add_argument("env", help="domain or env id, e.g. cheetah or founder/cheetah-run-v0")
    p.add_argument("--dataset", required=True)
    prompt = p.add_mutually_exclusive_group(required=True)
    prompt.add_argument("--prompt", help="text prompt")
    prompt.add_argument("--prompt-video", help="a .npy file holding a uint8 (8, H, W, 3) video")
    prompt.add_argument("--task", help="use this task's prompt (the paper's), e.g. cheetah-run")
    p.add_argument("--preset", default="small", help="tiny, small (default) or paper")
    p.add_argument("--reward", default="temporal_distance", choices=REWARD_CHOICES)
    p.add_argument("--run", help="stage directory (default runs/founder/{domain}-{preset})")
    p.add_argument("--steps", type=int, help="behaviour gradient steps (default: the preset's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the behaviour stage")
    p.add_argument(
        "--stage-steps",
        nargs="+",
        default=[],
        metavar="STAGE=STEPS",
        help="gradient-step budgets replacing the preset's, e.g. wm=1000 mapping=3000 "
        "(stages: wm, mapping, distance, behavior, aligner)",
    )
    p.add_argument("--out", required=True, help="where the agent is saved")
    from founder_gym.cli.vlm_commands import _vlm_arguments

    _vlm_arguments(p)
    p.set_defaults(func=_learn)

    p = sub.add_parser("baseline", help="model-free baselines trained offline (SB3)")
    bsub = p.add_subparsers(dest="baseline", required=True)
    q = bsub.add_parser("td3", help="offline TD3 (or TD3+BC) with VLM rewards from a dataset")
    q.add_argument("--dataset", required=True)
    prompt = q.add_mutually_exclusive_group(required=True)
    prompt.add_argument("--prompt", help="text prompt")
    prompt.add_argument("--prompt-video", help="a .npy file holding a uint8 (8, H, W, 3) video")
    prompt.add_argument("--task", help="use this task's prompt (the paper's)")
    q.add_argument("--preset", default="small", help="tiny, small (default) or paper")
    q.add_argument("--steps", type=int, help="gradient steps (default: the preset's)")
    q.add_argument("--bc", action="store_true", help="TD3+BC (alpha 2.5)")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--out", required=True, help="where the model is saved (td3.zip, td3.json)")
    _vlm_arguments(q)
    q.set_defaults(func=_baseline_td3)
    q = bsub.add_parser("random", help="the uniform random policy, as an agent folder")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--out", required=True, help="agent folder (random.json)")
    q.set_defaults(func=_baseline_random)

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
    p.set_defaults(func=_evaluate)

    p = sub.add_parser("compare", help="Table-1-style comparison of evaluated agents")
    p.add_argument("agents", nargs="+", help="saved agent directories (evaluated)")
    p.add_argument("--tasks", nargs="+", help="rows (default: every evaluated task)")
    p.add_argument("--out", default="runs/results", help="folder for the Markdown and JSON")
    p.set_defaults(func=_compare)

    p = sub.add_parser("reward-eval", help="reward consistency of each method on held-out episodes")
    p.add_argument("run", help="FOUNDER run directory (holds wm/)")
    p.add_argument("--task", required=True, help="ground-truth task of the prompt")
    p.add_argument("--prompt", help="text prompt (default: the task's)")
    p.add_argument("--methods", nargs="+", default=["temporal_distance", "cosine", "wm_clip"])
    p.add_argument("--every", type=int, default=10, help="evaluate every n-th episode")
    from founder_gym.cli.vlm_commands import _vlm_arguments as _vlm_args

    _vlm_args(p)
    p.set_defaults(func=_reward_eval)

    p = sub.add_parser("prompt-set", help="cross-embodiment or cross-view prompt videos")
    p.add_argument("kind", choices=("cross-embodiment", "cross-view"))
    p.add_argument("--datasets", default="runs/datasets", help="folder of the datasets")
    p.add_argument("--pattern", default="cpu-small-{domain}-v0", help="dataset folder names")
    p.add_argument("--out", default="runs/prompts", help="writes OUT/KIND/*.npy, manifest")
    p.set_defaults(func=_prompt_set)

    p = sub.add_parser("report", help="one Markdown page of a FOUNDER run and its agents")
    p.add_argument("run", help="FOUNDER run directory (holds founder.json)")
    p.add_argument("--agents", nargs="*", default=[], help="saved agents to list")
    p.add_argument("--out", help="Markdown file (default RUN/report.md)")
    p.set_defaults(func=_report)

    p = sub.add_parser("prompt-video", help="render an 8-frame prompt video of a saved expert")
    p.add_argument("--from", dest="dataset", required=True, help="dataset holding experts/")
    p.add_argument("--task", required=True, help="the task the expert performs")
    p.add_argument("--camera", help="DMC camera id or name, or kitchen view")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help=".npy file (a GIF is written beside it)")
    p.set_defaults(func=_prompt_video)


def _load_prompt_video(path: str) -> np.ndarray:
    if not Path(path).is_file():
        raise FileNotFoundError(f"no prompt video at {path}")
    video = np.load(path, allow_pickle=False)
    if video.dtype != np.uint8 or video.ndim != 4 or video.shape[-1] != 3:
        raise ValueError(
            f"{path}: a prompt video must be uint8 (F, H, W, 3), got {video.dtype} {video.shape}"
        )
    return video


def _stage_steps(items: list[str]) -> dict[str, int]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not value.strip().isdigit():
            raise ValueError(f"--stage-steps takes STAGE=STEPS, got {item!r}")
        out[name.strip()] = int(value)
    return out


def _prompt_of(args: argparse.Namespace) -> str | np.ndarray:
    if args.task is not None:
        from founder_gym.tasks import get_task

        return get_task(args.task).prompt
    if args.prompt is not None:
        return args.prompt
    return _load_prompt_video(args.prompt_video)


def _baseline_td3(args: argparse.Namespace, console: Console) -> int:
    from dataclasses import replace

    from founder_gym.baselines.td3 import TD3_PRESETS, OfflineTD3
    from founder_gym.cli.vlm_commands import vlm_from_args
    from founder_gym.data.dataset import OfflineDataset

    prompt = _prompt_of(args)
    if args.preset not in TD3_PRESETS:
        raise ValueError(f"unknown TD3 preset {args.preset!r}; known: {', '.join(TD3_PRESETS)}")
    config = replace(TD3_PRESETS[args.preset], seed=args.seed)
    data = OfflineDataset(args.dataset)
    td3 = OfflineTD3(data.domain, vlm=vlm_from_args(args), bc=args.bc, config=config)
    td3.learn(data, prompt, total_steps=args.steps, log_dir=Path(args.out) / "tb")
    console.print(f"saved the baseline to {td3.save(args.out)}")
    return 0


def _baseline_random(args: argparse.Namespace, console: Console) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "random.json").write_text(json.dumps({"seed": args.seed}))
    console.print(f"wrote {out / 'random.json'}")
    return 0


def _learn(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.agents import Founder
    from founder_gym.agents.stages import founder_config, with_stage_steps
    from founder_gym.cli.vlm_commands import vlm_from_args

    prompt = _prompt_of(args)
    stage_steps = _stage_steps(args.stage_steps)
    with_stage_steps(founder_config(args.preset), stage_steps)  # refuse bad names early
    agent = Founder(
        args.env,
        vlm=vlm_from_args(args),
        preset=args.preset,
        reward=args.reward,
        run_dir=args.run,
        seed=args.seed,
        stage_steps=stage_steps,
    )
    agent.learn(args.dataset, prompt, total_steps=args.steps)
    console.print(f"saved the agent to {agent.save(args.out)}")
    return 0


def _evaluate(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.agents import Founder
    from founder_gym.eval.evaluate import evaluate, write_evaluation

    if (Path(args.agent) / "td3.json").is_file():
        from founder_gym.baselines.td3 import OfflineTD3

        agent = OfflineTD3.load(args.agent, env=args.task)
    elif (Path(args.agent) / "random.json").is_file():
        import gymnasium as gym

        from founder_gym.eval.evaluate import RandomPolicy
        from founder_gym.tasks import get_task

        seed = json.loads((Path(args.agent) / "random.json").read_text())["seed"]
        agent = RandomPolicy(gym.make(get_task(args.task).env_id).action_space, seed)
    else:
        agent = Founder.load(args.agent, env=args.task)
    trace_fn = None
    if args.pseudo:
        from founder_gym.eval.pseudo_reward import pseudo_reward_fn

        if not isinstance(agent, Founder):
            raise ValueError(f"{args.agent}: --pseudo needs a FOUNDER agent")
        trace_fn = pseudo_reward_fn(agent)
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

    console.print(f"wrote {write_report(args.run, args.agents, args.out)}")
    return 0


def _prompt_video(args: argparse.Namespace, console: Console) -> int:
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


def _reward_eval(args: argparse.Namespace, console: Console) -> int:
    from rich.table import Table

    from founder_gym.agents import Founder
    from founder_gym.behavior.train import make_reward
    from founder_gym.cli.vlm_commands import vlm_from_args
    from founder_gym.common.errors import CheckpointError
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.eval.reward_eval import evaluate_reward
    from founder_gym.grounding import train as grounding
    from founder_gym.tasks import get_task
    from founder_gym.worldmodel.checkpoint import load_world_model, read_run_config

    if args.every < 1:
        raise ValueError(f"--every must be >= 1, got {args.every}")
    wm_dir = Path(args.run) / "wm"
    dataset = OfflineDataset(read_run_config(wm_dir)["dataset"]["root"])
    agent = Founder(dataset.domain, vlm=vlm_from_args(args), run_dir=args.run)
    prompt = args.prompt or get_task(args.task).prompt
    embed = agent.goal_embedding(prompt)
    wm = load_world_model(wm_dir)
    goal = grounding.load_mapping(wm_dir, agent.vlm.identity).goal(embed).detach()
    episodes = list(range(args.every - 1, len(dataset), args.every)) or [0, 1]
    table = Table(
        title=f"reward consistency on {len(episodes)} episodes: {args.task}, prompt {prompt!r}"
    )
    for name in ("method", "RankCorr", "Spearman", "Regret@1", "precision", "recall", "F1"):
        table.add_column(name, justify="left" if name == "method" else "right")
    rows = {}
    for method in args.methods:
        try:
            if method == "temporal_distance":
                reward, g = make_reward(method, grounding.load_distance(wm_dir)), goal
            elif method == "wm_clip":
                reward, g = (
                    make_reward(method, reverse=grounding.load_reverse(wm_dir, agent.vlm.identity)),
                    embed,
                )
            else:
                reward, g = make_reward(method), goal
        except CheckpointError as error:
            console.print(f"[yellow]{method}: {error}[/yellow]")
            continue
        r = evaluate_reward(wm, reward, g, dataset, args.task, episodes)
        rows[method] = r.as_dict()
        table.add_row(
            method,
            *(
                f"{v:.3f}"
                for v in (r.rank_corr, r.spearman, r.regret_at_1, r.precision, r.recall, r.f1)
            ),
        )
    console.print(table)
    out = Path(args.run) / "reward_eval" / f"{get_task(args.task).name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"prompt": prompt, "episodes": episodes, "methods": rows}, indent=2))
    console.print(f"wrote {out}")
    return 0
