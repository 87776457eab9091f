"""CLI commands of the FOUNDER agent stage: ``learn`` (every FOUNDER stage, for a text or
video prompt, with the temporal-distance reward or an ablation's)."""

from __future__ import annotations

import argparse

from rich.console import Console

from founder_gym.cli.common import add_prompt_arguments, prompt_of
from founder_gym.cli.vlm import add_vlm_arguments, vlm_from_args
from founder_gym.methods import METHODS


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``learn`` on the ``founder-gym`` parser."""
    p = sub.add_parser("learn", help="learn a FOUNDER (or baseline) policy for a prompt")
    p.add_argument("env", help="domain or env id, e.g. cheetah or founder/cheetah-run-v0")
    p.add_argument("--dataset", required=True)
    add_prompt_arguments(p, task_help="use this task's prompt (the paper's), e.g. cheetah-run")
    p.add_argument("--preset", default="small", help="tiny, small (default) or paper")
    p.add_argument("--reward", default="temporal_distance", choices=tuple(METHODS))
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
    add_vlm_arguments(p)
    p.set_defaults(func=_learn)


def _stage_steps(items: list[str]) -> dict[str, int]:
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

    prompt = prompt_of(args)
    stage_steps = _stage_steps(args.stage_steps)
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
    agent.learn(args.dataset, prompt, total_steps=args.steps)
    console.print(f"saved the agent to {agent.save(args.out)}")
    return 0
