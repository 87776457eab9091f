"""CLI commands of the FOUNDER agent stage: ``learn`` (every FOUNDER stage, for a text or
video prompt or, with ``--universal``, for every prompt, with the temporal-distance reward
or an ablation's) and ``ground`` (a prompt's goal state as a picture)."""

from __future__ import annotations

import argparse

from rich.console import Console

from founder_gym.cli.common import add_prompt_arguments, prompt_of
from founder_gym.cli.vlm import add_vlm_arguments, vlm_from_args
from founder_gym.methods import METHODS


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``learn`` on the ``founder-gym`` parser."""
    p = sub.add_parser(
        "learn", help="learn a FOUNDER (or baseline) policy for a prompt, or for every prompt"
    )
    p.add_argument("env", help="domain or env id, e.g. cheetah or founder/cheetah-run-v0")
    p.add_argument("--dataset", required=True)
    add_prompt_arguments(
        p, task_help="use this task's prompt (the paper's), e.g. cheetah-run", required=False
    )
    p.add_argument(
        "--universal",
        action="store_true",
        help="learn the universal policy (goals from the dataset; it acts on the prompt in "
        "each observation) instead of one prompt's",
    )
    p.add_argument(
        "--from-universal",
        action="store_true",
        help="start the prompt's policy from the run's universal policy (fine-tuning)",
    )
    p.add_argument("--preset", default="small", help="tiny, small (default) or paper")
    p.add_argument("--reward", default="temporal_distance", choices=tuple(METHODS))
    p.add_argument(
        "--run",
        "--run-dir",
        dest="run",
        help="stage directory (default runs/founder/{domain}-{preset}); under torchrun write "
        "--run-dir (torchrun takes --run for its own --run-path)",
    )
    p.add_argument("--steps", type=int, help="behaviour gradient steps (default: the preset's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the behaviour stage")
    p.add_argument(
        "--stage-steps",
        nargs="+",
        default=[],
        metavar="STAGE=STEPS",
        help="gradient-step budgets replacing the preset's, e.g. wm=1000 mapping=3000 "
        "(stages: wm, mapping, distance, behavior, aligner, universal)",
    )
    p.add_argument(
        "--pretrained",
        metavar="BUNDLE",
        help="install this pretraining bundle (`pretrain export`) into the run first: its world "
        "model, mapping, distance and aligner are used as trained",
    )
    p.add_argument(
        "--reground",
        action="store_true",
        help="with --pretrained of another VLM: install its world model and distance only, "
        "and train the aligner and mapping for this VLM",
    )
    p.add_argument("--out", required=True, help="where the agent is saved")
    add_vlm_arguments(p)
    p.set_defaults(func=_learn)

    g = sub.add_parser("ground", help="show a prompt's goal state as a picture (PNG)")
    g.add_argument("run", help="a pretrained FOUNDER run directory")
    add_prompt_arguments(g, task_help="use this task's prompt (the paper's)")
    g.add_argument("--out", required=True, help="the PNG (a .json record is written beside)")
    g.add_argument("--nearest", type=int, default=6, help="dataset frames nearest by D")
    add_vlm_arguments(g)
    g.set_defaults(func=_ground)


def add_pretrain_commands(pretrain: argparse._SubParsersAction) -> None:
    """Register ``pretrain export`` (a run's shared pretraining as a bundle)."""
    q = pretrain.add_parser(
        "export", help="write a run's world model, mapping, distance and aligner as a bundle"
    )
    q.add_argument("run", help="a FOUNDER run directory")
    q.add_argument("--out", required=True, help="the bundle folder (replaced if it exists)")
    q.add_argument("--vlm-identity", help="whose mapping and aligner (default: the run's VLM)")
    q.add_argument(
        "--dtype",
        default="float16",
        choices=("float16", "bfloat16", "float32"),
        help="storage type of the weights (default float16: half the size)",
    )
    q.add_argument("--note", default="", help="how the run was made (kept in the manifest)")
    q.set_defaults(func=_export)


def _export(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.agents.pretrained import export_pretraining

    path = export_pretraining(args.run, args.out, args.vlm_identity, args.dtype, args.note)
    console.print(f"wrote the pretraining bundle {path.parent}")
    return 0


def parse_stage_steps(items: list[str]) -> dict[str, int]:
    """The ``--stage-steps STAGE=STEPS ...`` budgets as a dict."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not value.strip().isdigit():
            raise ValueError(f"--stage-steps takes STAGE=STEPS, got {item!r}")
        out[name.strip()] = int(value)
    return out


def _learn(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.agents import Founder
    from founder_gym.agents.stages import preset as stage_preset
    from founder_gym.agents.stages import with_stage_steps

    if args.reground and not args.pretrained:
        raise ValueError("--reground applies to a bundle: give it with --pretrained BUNDLE")
    prompt = prompt_of(args)
    if (prompt is None) != bool(args.universal):
        raise ValueError(
            "give a prompt (--prompt, --prompt-video or --task) or --universal, not both"
            if args.universal
            else "give a prompt (--prompt, --prompt-video or --task) or --universal"
        )
    if args.from_universal and args.universal:
        raise ValueError("--from-universal fine-tunes a prompt's policy: give a prompt")
    stage_steps = parse_stage_steps(args.stage_steps)
    with_stage_steps(stage_preset(args.preset), stage_steps)  # refuse bad names early
    agent = Founder(
        args.env,
        vlm=vlm_from_args(args),
        preset=args.preset,
        reward=args.reward,
        run_dir=args.run,
        seed=args.seed,
        stage_steps=stage_steps,
    )
    agent.pretrain(args.dataset, args.pretrained, args.reground)
    if prompt is None:
        agent.learn(args.dataset, total_steps=args.steps)
    else:
        agent.learn_prompt(prompt, args.steps, from_universal=args.from_universal)
    console.print(f"saved the {agent.kind} agent to {agent.save(args.out)}")
    return 0


def _ground(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.eval.ground import ground_picture

    if args.nearest < 1:
        raise ValueError(f"--nearest must be >= 1, got {args.nearest}")
    record = ground_picture(args.run, prompt_of(args), args.out, vlm_from_args(args), args.nearest)
    console.print(f"wrote {record['picture']} (z_g, {record['heads']} heads, nearest frames)")
    return 0
