"""CLI commands of the model-free baselines: ``baseline td3`` (offline TD3 or TD3+BC with VLM
rewards, SB3), ``baseline iql`` (offline IQL on VLM clip embeddings with the
prompt-probability reward, the paper's MineCLIP-IQL), ``baseline hilp`` (HILP pretrained once
per dataset, a task latent per prompt) and ``baseline random`` (the uniform random policy as
an agent folder)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console

from founder_gym.cli.common import add_prompt_arguments, prompt_of
from founder_gym.cli.vlm import add_vlm_arguments, vlm_from_args

IQL_TRAIN_DIR = "train"


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``baseline td3|iql|hilp|random`` on the ``founder-gym`` parser."""
    p = sub.add_parser("baseline", help="model-free baselines trained offline")
    bsub = p.add_subparsers(dest="baseline", required=True)
    q = bsub.add_parser("td3", help="offline TD3 (or TD3+BC) with VLM rewards from a dataset")
    _add_common(q)
    q.add_argument("--bc", action="store_true", help="TD3+BC (alpha 2.5)")
    q.add_argument("--out", required=True, help="where the model is saved (td3.zip, td3.json)")
    q.set_defaults(func=_baseline_td3)
    q = bsub.add_parser(
        "iql",
        help="offline IQL on VLM clip embeddings, prompt-probability reward (MineCLIP-IQL)",
    )
    _add_common(q)
    q.add_argument(
        "--negative",
        action="append",
        help="a negative prompt of the reward's softmax (repeat it; default: the domain's "
        "other task prompts, or dataset clips for a video prompt)",
    )
    q.add_argument("--device", default="cpu", help="torch device of the networks")
    q.add_argument(
        "--resume", action="store_true", help=f"continue the training in OUT/{IQL_TRAIN_DIR}/"
    )
    q.add_argument(
        "--out", required=True, help="where the agent is saved (iql.safetensors, iql.json)"
    )
    q.set_defaults(func=_baseline_iql)
    q = bsub.add_parser(
        "hilp", help="HILP: Hilbert representation and latent policy, VLM-reward task latent"
    )
    _add_common(q)
    q.add_argument(
        "--pretrain-dir",
        help="the dataset's pretraining folder, reused by every prompt "
        "(default runs/hilp/<dataset folder name>)",
    )
    q.add_argument("--out", required=True, help="where the agent is saved (hilp.json, weights)")
    q.set_defaults(func=_baseline_hilp)
    q = bsub.add_parser("random", help="the uniform random policy, as an agent folder")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--out", required=True, help="agent folder (random.json)")
    q.set_defaults(func=_baseline_random)


def _add_common(q: argparse.ArgumentParser) -> None:
    """``--dataset``, the prompt, ``--preset``, ``--steps``, ``--seed`` and the VLM."""
    q.add_argument("--dataset", required=True)
    add_prompt_arguments(q)
    q.add_argument("--preset", default="small", help="tiny, small (default) or paper")
    q.add_argument("--steps", type=int, help="gradient steps (default: the preset's)")
    q.add_argument("--seed", type=int, default=0)
    add_vlm_arguments(q)


def _baseline_td3(args: argparse.Namespace, console: Console) -> int:

    from founder_gym.baselines.td3 import OfflineTD3, preset
    from founder_gym.data.dataset import OfflineDataset

    prompt = prompt_of(args)
    config = preset(args.preset, seed=args.seed)
    data = OfflineDataset(args.dataset)
    td3 = OfflineTD3(data.domain, vlm=vlm_from_args(args), bc=args.bc, config=config)
    td3.learn(data, prompt, total_steps=args.steps, log_dir=Path(args.out) / "tb")
    console.print(f"saved the baseline to {td3.save(args.out)}")
    return 0


def _baseline_iql(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.baselines.iql import OfflineIQL, preset
    from founder_gym.data.dataset import OfflineDataset

    prompt = prompt_of(args)
    config = preset(args.preset, seed=args.seed)
    data = OfflineDataset(args.dataset)
    iql = OfflineIQL(data.domain, vlm=vlm_from_args(args), config=config, device=args.device)
    iql.learn(
        data,
        prompt,
        total_steps=args.steps,
        log_dir=Path(args.out) / IQL_TRAIN_DIR,
        negatives=args.negative,
        resume=args.resume,
    )
    console.print(
        f"mean reward {iql.meta['mean_reward']:.4f} over the dataset's transitions; "
        f"saved the baseline to {iql.save(args.out)}"
    )
    return 0


def _baseline_hilp(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.baselines.hilp import HILP
    from founder_gym.baselines.hilp_nets import preset
    from founder_gym.data.dataset import OfflineDataset

    prompt = prompt_of(args)
    config = preset(args.preset, seed=args.seed)
    data = OfflineDataset(args.dataset)
    agent = HILP(
        data.domain, vlm=vlm_from_args(args), config=config, pretrain_dir=args.pretrain_dir
    )
    agent.learn(data, prompt, total_steps=args.steps, log_dir=Path(args.out) / "tb")
    console.print(
        f"pretraining in {agent.meta['pretrain_dir']} ({agent.meta['steps']} steps); task "
        f"latent fit R^2 {agent.meta['fit_r2']:.3f}"
    )
    console.print(f"saved the baseline to {agent.save(args.out)}")
    return 0


def _baseline_random(args: argparse.Namespace, console: Console) -> int:
    from founder_gym.agents.random_agent import RANDOM_FILE, RandomPolicy

    out = RandomPolicy.save_seed(args.out, args.seed)
    console.print(f"wrote {out / RANDOM_FILE}")
    return 0
