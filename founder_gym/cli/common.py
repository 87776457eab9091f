"""Argument helpers shared by the CLI stage modules: the prompt arguments of ``learn`` and
``baseline td3`` (``--prompt`` / ``--prompt-video`` / ``--task``) and their prompt, and the
``--backend`` / ``--address`` of the commands that fan work out over a Ray cluster."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


def add_prompt_arguments(
    p: argparse.ArgumentParser,
    task_help: str = "use this task's prompt (the paper's)",
    required: bool = True,
) -> None:
    """The mutually exclusive ``--prompt``, ``--prompt-video`` and ``--task`` (one of them
    required unless ``required`` is False)."""
    prompt = p.add_mutually_exclusive_group(required=required)
    prompt.add_argument("--prompt", help="text prompt")
    prompt.add_argument("--prompt-video", help="a .npy file holding a uint8 (8, H, W, 3) video")
    prompt.add_argument("--task", help=task_help)


def load_prompt_video(path: str) -> np.ndarray:
    """The uint8 (F, H, W, 3) prompt video saved at ``path``."""
    import numpy as np

    if not Path(path).is_file():
        raise FileNotFoundError(f"no prompt video at {path}")
    video = np.load(path, allow_pickle=False)
    if video.dtype != np.uint8 or video.ndim != 4 or video.shape[-1] != 3:
        raise ValueError(
            f"{path}: a prompt video must be uint8 (F, H, W, 3), got {video.dtype} {video.shape}"
        )
    return video


def prompt_of(args: argparse.Namespace) -> str | np.ndarray | None:
    """The prompt the arguments of :func:`add_prompt_arguments` give: text or a video (None
    when none was given and none was required)."""
    if args.task is not None:
        from founder_gym.tasks import get_task

        return get_task(args.task).prompt
    if args.prompt is not None:
        return args.prompt
    if args.prompt_video is None:
        return None
    return load_prompt_video(args.prompt_video)


def add_backend_arguments(p: argparse.ArgumentParser, what: str) -> None:
    """``--backend local|ray`` and ``--address`` of commands that fan ``what`` out."""
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help=f"run the {what} here (local) or as tasks of a Ray cluster (ray; "
        "pip install 'founder-gym[distributed]')",
    )
    p.add_argument(
        "--address",
        help="the Ray cluster's address (default $RAY_ADDRESS, else a local instance of "
        "--workers CPUs)",
    )
