"""CLI commands of the privileged experts: ``expert train|eval|export|list``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.console import Console
from rich.table import Table

from founder_gym.experts.config import ALGORITHMS

DEFAULT_RUNS = Path("runs") / "experts"


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``founder-gym expert ...``."""
    p = sub.add_parser("expert", help="train, evaluate and export the privileged experts")
    esub = p.add_subparsers(dest="expert_command", required=True)

    q = esub.add_parser(
        "train", help="train a task's SAC or CrossQ expert on the state (no rendering)"
    )
    q.add_argument("task", help="e.g. walker-run")
    q.add_argument("--steps", type=int, help="env steps (default: the task's budget)")
    q.add_argument(
        "--algo",
        choices=ALGORITHMS,
        help="training algorithm: sac, or crossq (no target critics, batch-renormalised "
        "critics; its settings in experts.config.ALGORITHM_DEFAULTS) (default: the task's, "
        "experts.config.TASK_ALGORITHM, else sac); fixed for a run",
    )
    q.add_argument("--preset", default="small", help="tiny, small or paper")
    q.add_argument("--run", help=f"run directory (default: {DEFAULT_RUNS}/TASK); resumed")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument(
        "--train-episode-steps",
        type=int,
        help="cut training episodes after N steps (bootstrapped; default: the task's "
        "setting, see experts.config.TASK_TRAIN_EPISODE); may change on resume",
    )
    q.add_argument(
        "--tilt-curriculum",
        type=float,
        help="fraction of the run over which the quadruped's reset tilt grows to upside "
        "down (default: the task's setting, see experts.config.TASK_TILT_CURRICULUM); may "
        "change on resume",
    )
    q.add_argument(
        "--train-move-speed",
        type=float,
        help="score training episodes with the task's reward at this target speed (m/s; "
        "walk and run of walker, stickman and quadruped): a shaped reward, evaluations keep the task's "
        "own (default: the task's setting, see experts.config.TASK_TRAIN_MOVE_SPEED); fixed "
        "for a run",
    )
    q.add_argument(
        "--train-low-foot",
        choices=("bfoot", "ffoot"),
        help="score cheetah stand's training episodes as a stand on this foot only (bfoot: "
        "on the back foot, like a human); evaluations keep the task's own reward, either "
        "foot (default: the task's setting, experts.config.TASK_TRAIN_LOW_FOOT); fixed for "
        "a run",
    )
    q.add_argument(
        "--train-still-speed",
        type=float,
        help="score cheetah stand's training episodes higher the more they stay within this "
        "forward speed (m/s): a stand in place; evaluations keep the task's own reward "
        "(default: the task's setting, experts.config.TASK_TRAIN_STILL_SPEED); fixed for a run",
    )
    q.add_argument(
        "--stop-at",
        type=float,
        help="stop once two consecutive checkpoint evaluations reach this normalized score "
        "(default: the task's, experts.config.TASK_STOP); fixed for a run",
    )
    q.add_argument(
        "--train-stand-power",
        type=float,
        help="score the stickman's training episodes with its stand term (torso height, "
        "uprightness) raised to this power >= 1, so a hunched gait earns less than an upright "
        "one; evaluations keep the task's own reward (default: the task's setting, "
        "experts.config.TASK_TRAIN_STAND_POWER); fixed for a run",
    )
    q.add_argument(
        "--init-from",
        help="start the actor from an expert: a .safetensors file or a task whose shipped "
        "final expert is used (default: the task's own shipped expert, else its curriculum, "
        "experts.config.TASK_INIT; 'none' for a run from scratch); a resumed run keeps its own",
    )
    q.set_defaults(func=_train)

    q = esub.add_parser("eval", help="score an expert with the task's ground-truth reward")
    q.add_argument("task")
    q.add_argument("--episodes", type=int, default=10)
    q.add_argument("--expert", help="an expert .safetensors file (default: the shipped one)")
    q.add_argument("--stage", default="final", help="early, middle or final (shipped experts)")
    q.add_argument("--noise", type=float, default=0.0, help="action noise (see expert docs)")
    q.add_argument("--seed", type=int, default=0)
    q.set_defaults(func=_eval)

    q = esub.add_parser("export", help="copy a run's early/middle/final snapshots as experts")
    q.add_argument("task")
    q.add_argument("--run", help=f"run directory (default: {DEFAULT_RUNS}/TASK)")
    q.add_argument("--out", help="folder (default: the package's shipped experts)")
    q.add_argument(
        "--partial",
        action="store_true",
        help="export an unfinished run: its latest checkpoint snapshot is the final stage",
    )
    q.set_defaults(func=_export)

    q = esub.add_parser("list", help="the shipped experts and what they score")
    q.set_defaults(func=_list)


def _train(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.experts.config import ExpertConfig, preset, task_config
    from founder_gym.experts.train import CONFIG_FILE, train_expert

    run = Path(args.run) if args.run else DEFAULT_RUNS / args.task
    saved = run / CONFIG_FILE
    cut = args.train_episode_steps
    init = _init_source(args.task, args.init_from, args.preset, saved)
    if saved.exists():  # resume with the run's own settings; only the step budget may grow
        recorded = json.loads(saved.read_text())["config"]
        config = ExpertConfig.from_json(recorded)
        if cut is None and "train_episode_steps" not in recorded:  # a run from before the cut
            cut = task_config(args.task).train_episode_steps
        changes = {
            "steps": args.steps,
            "train_episode_steps": cut,
            "tilt_curriculum": args.tilt_curriculum,
            "train_move_speed": args.train_move_speed,  # not resumable: the check says so
        }
        changes = {k: v for k, v in changes.items() if v is not None}
        if changes:
            config = preset("small", **{**config.to_json(), **changes})
    else:
        config = task_config(
            args.task,
            args.preset,
            steps=args.steps,
            algorithm=args.algo,
            train_episode_steps=cut,
            tilt_curriculum=args.tilt_curriculum,
            train_move_speed=args.train_move_speed,
            train_low_foot=args.train_low_foot,
            train_still_speed=args.train_still_speed,
            train_stand_power=args.train_stand_power,
            stop_at=args.stop_at,
        )
    report = train_expert(args.task, run, config, seed=args.seed, init_from=init)
    console.print(
        f"{args.task}: {report.steps} steps ({report.seconds:.0f} s this call) in {run}; "
        f"final eval return {report.eval_return}, normalized {report.eval_normalized}"
    )
    return 0


def _init_source(task: str, given: str | None, preset_name: str, saved: Path) -> str | None:
    """The expert file a run starts its actor from: the resumed run's own, else ``given``
    (a file, a task name for its shipped final expert, or ``none``), else at the ``small``
    preset the task's own shipped expert (a partial one continues), else its curriculum."""
    from founder_gym.experts.config import TASK_INIT
    from founder_gym.experts.store import shipped_path

    if saved.exists() and given is None:
        return json.loads(saved.read_text()).get("init_from")
    if given is None and preset_name == "small":
        own, source = shipped_path(task, "final"), TASK_INIT.get(task)
        if own.is_file():
            given = task
        elif source is not None and shipped_path(source, "final").is_file():
            given = source
    if given is None or given == "none":
        return None
    if given.endswith(".safetensors"):
        return given
    return str(shipped_path(given, "final"))


def _eval(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.experts.evaluate import evaluate_expert
    from founder_gym.experts.load import load_expert

    expert = load_expert(args.task, args.stage, args.noise, path=args.expert)
    score = evaluate_expert(expert, args.task, args.episodes, seed=args.seed)
    success = f", success rate {score.success_rate:.2f}" if score.metric == "success" else ""
    console.print(f"{args.episodes} episodes: mean return {score.mean_return:.1f}{success}")
    print(score.line())  # the last line, plain for scripts
    return 0


def _export(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.experts.store import export_stages, shipped_dir

    run = Path(args.run) if args.run else DEFAULT_RUNS / args.task
    for path in export_stages(run, args.task, args.out or shipped_dir(), partial=args.partial):
        console.print(f"wrote {path}")
    return 0


def _list(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.experts.store import shipped_dir

    table = Table(title=f"shipped experts ({shipped_dir()})")
    for column in ("expert", "algorithm", "env steps", "eval return", "normalized"):
        table.add_column(column)
    for path in sorted(shipped_dir().glob("*.json")):
        r = json.loads(path.read_text())
        table.add_row(
            path.stem,
            r["algorithm"],
            str(r["env_steps"]),
            f"{r.get('eval_return', float('nan')):.1f}",
            f"{r.get('eval_normalized', float('nan')):.2f}",
        )
    console.print(table)
    return 0
