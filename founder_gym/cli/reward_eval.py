"""``founder-gym reward-eval``: the paper's Table 3 (reward consistency of each method) for
one prompt of a FOUNDER run.

By default it follows the paper (:mod:`founder_gym.eval.reward_eval`): every trained policy
of the prompt is rolled out in the env, every method's reward scores every test trajectory,
per-trajectory means on both sides. ``--dataset-episodes`` scores the offline dataset's
episodes instead (:mod:`founder_gym.eval.reward_eval_dataset`; a run without policies).
"""

from __future__ import annotations

import argparse
import json

from rich.console import Console

from founder_gym.cli.vlm import add_vlm_arguments, vlm_from_args
from founder_gym.methods import METHODS


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``reward-eval`` on the ``founder-gym`` parser."""
    p = sub.add_parser(
        "reward-eval",
        help="Table 3: reward consistency of each method on the policies' test episodes",
    )
    p.add_argument("run", help="FOUNDER run directory (holds wm/ and behavior/)")
    p.add_argument("--task", required=True, help="the env and ground-truth reward of the tests")
    p.add_argument("--prompt", help="text prompt whose policies are tested (default: the task's)")
    p.add_argument(
        "--behaviors",
        nargs="+",
        help="behaviour folders to test (default: the prompt's; a video prompt's by hand)",
    )
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    p.add_argument("--episodes", type=int, default=10, help="test episodes per policy")
    p.add_argument("--seed", type=int, default=0, help="episode i resets with seed + i")
    p.add_argument("--max-steps", type=int, help="cut episodes (default: the task's length)")
    p.add_argument(
        "--stochastic", action="store_true", help="sample actions and latents (default: modes)"
    )
    p.add_argument(
        "--env-kwargs", default="{}", help="JSON for gym.make, e.g. '{\"point_radius\": 0.35}'"
    )
    p.add_argument(
        "--dataset-episodes",
        action="store_true",
        help="score the offline dataset's episodes instead (not the paper's protocol; "
        "embeds the prompt with --vlm)",
    )
    p.add_argument("--every", type=int, default=10, help="--dataset-episodes: every n-th one")
    add_vlm_arguments(p)
    p.set_defaults(func=_reward_eval)


def _print_table(console: Console, title: str, rows: dict, skipped: dict) -> None:
    from rich.table import Table

    from founder_gym.eval.reward_eval import METRIC_COLUMNS

    table = Table(title=title)
    table.add_column("method")
    for _, name in METRIC_COLUMNS:
        table.add_column(name, justify="right")
    for row in rows.values():
        table.add_row(row["title"], *(f"{row[key]:.3f}" for key, _ in METRIC_COLUMNS))
    console.print(table)
    for name, why in skipped.items():
        console.print(f"[yellow]{name}: not scored: {why}[/yellow]")


def _reward_eval(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.common.run_layout import RunLayout
    from founder_gym.eval.policy_rollouts import RolloutConfig
    from founder_gym.eval.reward_eval import RewardEvalConfig, reward_eval, write_reward_eval
    from founder_gym.tasks import get_task

    env_kwargs = json.loads(args.env_kwargs)
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
    task = get_task(args.task).name
    if args.dataset_episodes:
        return _dataset_episodes(args, console, task)
    config = RewardEvalConfig(
        RolloutConfig(args.episodes, args.seed, not args.stochastic, args.max_steps),
        tuple(args.methods),
        env_kwargs,
    )
    result = reward_eval(args.run, task, args.prompt, args.behaviors, config)
    n = len(result["trajectories"])
    _print_table(
        console,
        f"reward consistency on {n} test episodes of {len(result['policies'])} policies: "
        f"{task}, prompt {result['prompt']!r}",
        result["methods"],
        result["skipped"],
    )
    out, table = write_reward_eval(result, RunLayout(args.run).reward_eval(task))
    console.print(f"wrote {out} and {table}")
    return 0


def _dataset_episodes(args: argparse.Namespace, console: Console, task: str) -> int:
    from founder_gym.agents import Founder
    from founder_gym.common.run_layout import WORLD_MODEL_DIRS, RunLayout
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.eval.reward_eval import method_rewards, write_reward_eval
    from founder_gym.eval.reward_eval_dataset import evaluate_reward_on_dataset
    from founder_gym.tasks import get_task
    from founder_gym.worldmodel.checkpoint import load_world_model, read_run_config

    if args.every < 1:
        raise ValueError(f"--every must be >= 1, got {args.every}")
    layout = RunLayout(args.run)
    trained = layout.world_models() or [layout.wm]  # GenRL's alone, where FOUNDER's is not
    dataset = OfflineDataset(read_run_config(trained[0].root)["dataset"]["root"])
    agent = Founder(dataset.domain, vlm=vlm_from_args(args), run_dir=args.run)
    prompt = args.prompt or get_task(task).prompt
    models = {
        kind: load_world_model(layout.world_model(kind).root)
        for kind in WORLD_MODEL_DIRS
        if (layout.world_model(kind).root / "checkpoint").is_dir()
    }
    wm = models["founder"] if "founder" in models else next(iter(models.values()))
    methods, skipped = method_rewards(
        args.run,
        models,
        agent.goal_embedding(prompt),
        agent.vlm.identity,
        agent.config(wm.config.image_size).behavior,
        args.methods,
    )
    episodes = list(range(args.every - 1, len(dataset), args.every)) or [0, 1]
    rows = evaluate_reward_on_dataset(models, methods, dataset, task, episodes)
    _print_table(
        console,
        f"reward consistency on {len(episodes)} dataset episodes: {task}, prompt {prompt!r}",
        rows,
        skipped,
    )
    result = {
        "task": task,
        "prompt": prompt,
        "protocol": "dataset episodes (not the paper's): per-episode means of privileged "
        "ground-truth and pseudo rewards",
        "episodes": episodes,
        "policies": [],
        "methods": rows,
        "skipped": skipped,
    }
    out, table = write_reward_eval(result, layout.reward_eval(task, "dataset-episodes"))
    console.print(f"wrote {out} and {table}")
    return 0
