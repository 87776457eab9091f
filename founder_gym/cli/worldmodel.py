"""CLI commands of the world-model stage: ``pretrain wm`` and ``encode``."""

from __future__ import annotations

import argparse

from rich.console import Console

from founder_gym.common.precision import PRECISIONS


def add_commands(sub: argparse._SubParsersAction, pretrain: argparse._SubParsersAction) -> None:
    """Register ``pretrain wm`` on the shared ``pretrain`` group and ``encode`` on ``sub``."""
    _add_pretrain_wm(pretrain)
    p = sub.add_parser("encode", help="store the world model's posterior states of a dataset")
    p.add_argument("run", help="world-model run directory")
    p.add_argument("--dataset", required=True)
    p.set_defaults(func=_encode)


def _add_pretrain_wm(pretrain: argparse._SubParsersAction) -> None:
    q = pretrain.add_parser("wm", help="train the DreamerV3 world model on a reward-free dataset")
    q.add_argument("--dataset", required=True, help="dataset directory")
    q.add_argument("--out", required=True, help="run directory (checkpoints, TensorBoard, videos)")
    q.add_argument("--preset", default="small", help="tiny, small (default) or paper")
    q.add_argument("--steps", type=int, help="total gradient steps (default: the preset's)")
    q.add_argument("--resume", action="store_true", help="continue the run in --out")
    q.add_argument("--batch-size", type=int)
    q.add_argument("--seq-len", type=int)
    q.add_argument(
        "--precision",
        choices=PRECISIONS,
        help="auto (default: bf16 where this machine runs it faster), fp32 or bf16",
    )
    q.add_argument("--compile", action="store_true", default=None, help="torch.compile")
    q.add_argument("--channels-last", action="store_true", default=None)
    q.add_argument(
        "--recompute",
        action="store_true",
        default=None,
        help="recompute the conv activations in the backward pass (less memory, ~20%% slower)",
    )
    q.add_argument("--checkpoint-every", type=int)
    q.add_argument("--video-every", type=int)
    q.add_argument("--seed", type=int)
    q.add_argument("--device", default="cpu")
    q.set_defaults(func=_pretrain_wm)


def _pretrain_wm(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.worldmodel.config import preset
    from founder_gym.worldmodel.trainer import train_world_model

    data = OfflineDataset(args.dataset)
    chosen = preset(
        args.preset,
        image_size=data.image_size,
        batch_size=args.batch_size,
        seq_len=args.seq_len,
        precision=args.precision,
        compile=args.compile,
        channels_last=args.channels_last,
        recompute=args.recompute,
        checkpoint_every=args.checkpoint_every,
        video_every=args.video_every,
        seed=args.seed,
    )
    result = train_world_model(
        data,
        args.out,
        chosen.model,
        chosen.train,
        resume=args.resume,
        steps=args.steps,
        device=args.device,
    )
    console.print(
        f"{result.run}: step {result.step} ({result.steps_run} steps in {result.seconds:.0f} s)"
    )
    if result.quality is not None:
        q = result.quality
        console.print(
            f"held-out MSE per pixel: reconstruction {q.recon_mse:.5f}, open loop "
            f"{q.openloop_mse:.5f} (copy last frame {q.copy_mse:.5f}, mean image "
            f"{q.mean_image_mse:.5f})"
        )
    return 0


def _encode(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.worldmodel.encode import encode_dataset

    out, done = encode_dataset(args.run, args.dataset)
    console.print(f"encoded {done} episodes into {out}")
    return 0
