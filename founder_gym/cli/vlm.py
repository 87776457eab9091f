"""CLI commands of the VLM stage: ``embed`` and ``vlm train|eval|align``, and the VLM
arguments (``--vlm``, ``--model``, ``--config``, ``--offline``) other stages take."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rich.console import Console


def add_vlm_arguments(p: argparse.ArgumentParser) -> None:
    """Add the arguments that name a VLM: ``--vlm``, ``--model``, ``--config``, ``--offline``."""
    p.add_argument("--vlm", default="mini", help="mini (default), xclip, clip or internvideo2")
    p.add_argument(
        "--model",
        help="weights file (mini), model id or directory (xclip, clip), or checkpoint (internvideo2)",
    )
    p.add_argument("--config", help="internvideo2: the model's config file")
    p.add_argument("--offline", action="store_true", help="xclip/clip: never download")


def vlm_from_args(args: argparse.Namespace) -> Any:
    """The VLM the ``--vlm``/``--model`` arguments name."""
    from founder_gym.vlm import load_vlm

    kwargs: dict[str, Any] = {}
    if args.vlm == "mini" and args.model:
        kwargs["weights"] = args.model
    elif args.vlm in ("xclip", "clip"):
        if args.model:
            kwargs["model_id_or_path"] = args.model
        kwargs["local_files_only"] = args.offline
    elif args.vlm == "internvideo2":
        kwargs.update(checkpoint=args.model, config=args.config)
    return load_vlm(args.vlm, **kwargs)


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the VLM commands on the ``founder-gym`` parser."""
    p = sub.add_parser("embed", help="embed every step's 8-frame clip of a dataset (cached)")
    p.add_argument("dataset")
    add_vlm_arguments(p)
    p.set_defaults(func=_embed)

    p = sub.add_parser("vlm", help="train the embedded mini VLM or an aligner")
    vsub = p.add_subparsers(dest="vlm_command", required=True)
    _add_train(vsub)
    _add_eval(vsub)
    _add_align(vsub)
    _add_tune_text(vsub)


def _add_train(vsub: argparse._SubParsersAction) -> None:
    q = vsub.add_parser("train", help="train the mini VLM on captioned clips of datasets")
    q.add_argument("datasets", nargs="+")
    q.add_argument("--out", required=True, help="safetensors file")
    q.add_argument("--steps", type=int, default=3000)
    q.add_argument("--batch-size", type=int, default=64)
    q.add_argument("--seed", type=int, default=0)
    q.add_argument(
        "--resume", action="store_true", help="continue from OUT.train/ (same datasets, recipe)"
    )
    q.set_defaults(func=_train)


def _add_eval(vsub: argparse._SubParsersAction) -> None:
    q = vsub.add_parser("eval", help="retrieval and zero-shot task classification on datasets")
    q.add_argument("datasets", nargs="+")
    add_vlm_arguments(q)
    q.add_argument("--aligner", help="aligner safetensors to pass the prompts through")
    q.add_argument(
        "--clips", type=int, default=256, help="held-out clips per dataset for retrieval"
    )
    q.add_argument(
        "--per-task", type=int, default=32, help="expert clips per task for classification"
    )
    q.add_argument(
        "--top",
        type=float,
        help="share of step clips nearest each prompt counted by prompt precision (default: "
        "founder_gym.vlm.evaluate.PROMPT_TOP, the nearest 1%%)",
    )
    q.add_argument(
        "--all-episodes",
        action="store_true",
        help="classify clips of every episode (default: the mini VLM's held-out episodes)",
    )
    q.add_argument(
        "--min-share",
        type=float,
        help="classify only clips earning at least this share of the task's best clip's "
        "reward, in [0, 1); 0 takes the best clips whatever they earn (default: "
        "founder_gym.vlm.evaluate.MIN_REWARD_SHARE, half)",
    )
    q.set_defaults(func=_eval)


def _add_align(vsub: argparse._SubParsersAction) -> None:
    q = vsub.add_parser(
        "align", help="train the text-to-video aligner on a dataset's cached clip embeddings"
    )
    q.add_argument("datasets", nargs="+")
    add_vlm_arguments(q)
    q.add_argument("--out", required=True, help="safetensors file")
    q.add_argument("--steps", type=int, default=2000)
    q.set_defaults(func=_align)


def _add_tune_text(vsub: argparse._SubParsersAction) -> None:
    q = vsub.add_parser(
        "tune-text",
        help="fine-tune the mini VLM's text side on datasets of one domain (video tower "
        "frozen, other domains' texts anchored)",
    )
    q.add_argument("datasets", nargs="+", help="datasets of the domain(s) to tune")
    q.add_argument("--out", required=True, help="safetensors file to write")
    q.add_argument("--base", help="mini VLM weights to start from (default: the shipped ones)")
    q.add_argument(
        "--anchor", nargs="*", default=[], help="datasets of other domains whose captions to keep"
    )
    q.add_argument("--steps", type=int, default=1500)
    q.add_argument("--clips", type=int, default=8192, help="clips embedded once for training")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    q.set_defaults(func=_tune_text)


def _tune_text(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.vlm.tune_text import TextTuneConfig, tune_text

    result = tune_text(
        [OfflineDataset(d) for d in args.datasets],
        args.out,
        base=args.base,
        config=TextTuneConfig(steps=args.steps, clips=args.clips, seed=args.seed),
        anchor_datasets=[OfflineDataset(d) for d in args.anchor],
        resume=args.resume,
    )
    for key, value in result.items():
        console.print(f"{key}: {value:.4f}" if isinstance(value, float) else f"{key}: {value}")
    console.print(f"wrote {args.out}")
    return 0


def _embed(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.vlm.embed import embed_dataset

    out, done = embed_dataset(args.dataset, vlm_from_args(args))
    console.print(f"embedded {done} episodes into {out}")
    return 0


def _train(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.vlm.train_mini import MiniTrainConfig, train_mini

    config = MiniTrainConfig(steps=args.steps, batch_size=args.batch_size, seed=args.seed)
    datasets = [OfflineDataset(d) for d in args.datasets]
    path = train_mini(datasets, args.out, config=config, resume=args.resume)
    console.print(f"wrote {path}")
    return 0


def _eval(args: argparse.Namespace, console: Console) -> int:
    from rich.table import Table

    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.vlm.aligner import load_aligner
    from founder_gym.vlm.evaluate import (
        MIN_REWARD_SHARE,
        PROMPT_TOP,
        model_holdout,
        prompt_precision,
        retrieval,
        zero_shot,
    )

    vlm = vlm_from_args(args)
    aligner = load_aligner(args.aligner, vlm.identity) if args.aligner else None
    ret = Table(title=f"text-to-video retrieval, held-out clips ({vlm.identity})")
    trained = model_holdout(vlm)  # the model's own split
    holdout = None if args.all_episodes else trained
    split = "every episode" if holdout is None else f"held-out episodes ({holdout.describe()})"
    share = MIN_REWARD_SHARE if args.min_share is None else args.min_share
    if not 0 <= share < 1:
        raise ValueError(f"--min-share must be in [0, 1), got {share}")
    shown = (
        f"that show their task (at least {share:.0%} of the best clip's task reward)"
        if share > 0
        else "where their task's reward is highest"
    )
    shot = Table(title=f"zero-shot task classification of expert clips {shown}, {split}")
    for name in ("domain", "queries", "recall@1", "recall@5"):
        ret.add_column(name, justify="left" if name == "domain" else "right")
    for name in ("domain", "clips", "paper prompts", "paraphrases", "per task (paper prompts)"):
        shot.add_column(
            name, justify="left" if name in ("domain", "per task (paper prompts)") else "right"
        )
    top = PROMPT_TOP if args.top is None else args.top
    if not 0 < top <= 1:
        raise ValueError(f"--top must be in (0, 1], got {top}")
    near = Table(
        title=f"prompt precision: the nearest {top:.0%} of step clips ({split}) to each "
        "task's paper prompt that are its expert's"
    )
    for name in ("domain", "steps", "mean", "per task (chance)"):
        near.add_column(name, justify="right" if name in ("steps", "mean") else "left")
    for path in args.datasets:
        data = OfflineDataset(path)
        try:
            p = prompt_precision(vlm, data, top, aligner=aligner, holdout=holdout)
            tasks = ", ".join(f"{t}: {v:.2f} ({p.chance[t]:.2f})" for t, v in p.per_task.items())
            near.add_row(p.domain, str(p.steps), f"{p.mean:.2f}", tasks)
        except ValueError as error:
            console.print(f"[yellow]{error}[/yellow]")
        r = retrieval(vlm, data, clips=args.clips, holdout=trained)
        ret.add_row(r.domain, str(r.queries), f"{r.recall_at_1:.2f}", f"{r.recall_at_5:.2f}")
        try:
            z = zero_shot(
                vlm, data, args.per_task, aligner=aligner, holdout=holdout, min_share=share
            )
        except ValueError as error:
            console.print(f"[yellow]{error}[/yellow]")
            continue
        tasks = ", ".join(f"{t}: {a:.2f}" for t, a in z.per_task.items())
        shot.add_row(
            z.domain, str(z.clips), f"{z.accuracy_paper:.2f}", f"{z.accuracy_paraphrase:.2f}", tasks
        )
    console.print(ret)
    console.print(shot)
    console.print(near)
    return 0


def _align(args: argparse.Namespace, console: Console) -> int:
    import torch

    from founder_gym.vlm.aligner import AlignerConfig, for_vlm, save_aligner, train_aligner
    from founder_gym.vlm.embed import embed_dataset, load_embeddings

    vlm = vlm_from_args(args)
    chunks = []
    for dataset in args.datasets:
        embed_dataset(dataset, vlm)
        chunks += load_embeddings(dataset, vlm.identity)
    model = train_aligner(torch.cat(chunks), for_vlm(AlignerConfig(steps=args.steps), vlm))
    console.print(f"wrote {save_aligner(model, Path(args.out), vlm.identity)}")
    return 0
