"""CLI commands of the grounding stage: ``pretrain mapping`` (Q(z | e) for a VLM) and
``pretrain distance`` (the temporal-distance predictor D(z_t, z_g))."""

from __future__ import annotations

import argparse

from rich.console import Console

from founder_gym.cli.vlm import add_vlm_arguments, vlm_from_args
from founder_gym.common.precision import PRECISIONS


def add_commands(sub: argparse._SubParsersAction, pretrain: argparse._SubParsersAction) -> None:
    """Register ``pretrain mapping`` and ``pretrain distance`` on the shared ``pretrain`` group
    (the grounding stage has no top-level command of its own on ``sub``)."""
    q = pretrain.add_parser("mapping", help="train the mapping function Q(z | e) for a VLM")
    q.add_argument("run", help="world-model run directory (encoded with `founder-gym encode`)")
    _grounding_arguments(q)
    add_vlm_arguments(q)
    q.set_defaults(func=_pretrain_mapping)
    q = pretrain.add_parser("distance", help="train the temporal-distance predictor D(z_t, z_g)")
    q.add_argument("run", help="world-model run directory (encoded with `founder-gym encode`)")
    _grounding_arguments(q)
    q.set_defaults(func=_pretrain_distance)


def _grounding_arguments(q: argparse.ArgumentParser) -> None:
    q.add_argument("--preset", default="small", help="tiny, small (default) or paper")
    q.add_argument("--steps", type=int, help="total gradient steps (default: the preset's)")
    q.add_argument("--seed", type=int)
    q.add_argument("--resume", action="store_true", help="continue the stage's checkpoint")
    q.add_argument(
        "--precision",
        choices=PRECISIONS,
        help="auto (default: bf16 where this machine runs it faster), fp32 or bf16",
    )


def _preset_args(args: argparse.Namespace) -> dict:
    return {
        "name": args.preset,
        "steps": args.steps,
        "seed": args.seed,
        "precision": args.precision,
    }


def _pretrain_mapping(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.grounding.config import preset
    from founder_gym.grounding.train import train_mapping
    from founder_gym.vlm.embed import embed_dataset
    from founder_gym.worldmodel.checkpoint import read_run_config

    vlm = vlm_from_args(args)
    dataset = read_run_config(args.run)["dataset"]["root"]
    embed_dataset(dataset, vlm)  # cached: only missing episodes are embedded
    mapping = preset(**_preset_args(args)).mapping
    result = train_mapping(args.run, vlm.identity, mapping, resume=args.resume)
    console.print(
        "held-out mapping diagnostic: distance of Q(e_t) to the true state "
        f"{result['distance_to_true_state']:.3f}, to a random state "
        f"{result['distance_to_random_state']:.3f}; closer to the true state for "
        f"{100 * result['closer_to_true_than_random']:.1f}% of {result['pairs']} pairs"
    )
    return 0


def _pretrain_distance(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.grounding.config import preset
    from founder_gym.grounding.train import train_distance

    distance = preset(**_preset_args(args)).distance
    result = train_distance(args.run, distance, resume=args.resume)
    console.print(
        "held-out distance diagnostic: Spearman(predicted, true gap) "
        f"{result['spearman_positive_gap']:.3f}; mean prediction {result['mean_pred_positive']:.3f} "
        f"on same-episode pairs, {result['mean_pred_negative']:.3f} across episodes"
    )
    return 0
