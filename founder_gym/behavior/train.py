"""Training a goal-conditioned policy for one goal in imagination (resumable).

A behaviour directory holds ``config.json`` (behaviour config, goal description),
``goal.safetensors`` (the goal features, or the prompt embedding when goals are sampled),
``checkpoint/`` (actor, critic, slow critic and normalisers as safetensors, both Adam
states, step, RNG), TensorBoard scalars under ``tb/`` and the same scalars as JSON lines in
``metrics.jsonl``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import load_file, save_file
from tqdm import tqdm

from founder_gym.behavior.config import BehaviorConfig
from founder_gym.behavior.learner import (
    ImaginationLearner,
    RewardFn,
    cosine_reward,
    freeze,
    start_states,
    temporal_distance_reward,
)
from founder_gym.common.training_state import (
    load_training_state,
    read_run_config,
    write_checkpoint,
    write_run_config,
)
from founder_gym.grounding.states import EncodedStates
from founder_gym.worldmodel.model import WorldModel

GOAL_FILE = "goal.safetensors"
METRICS_FILE = "metrics.jsonl"  # one JSON line per log step (plots read it)
GoalFn = Callable[[int, torch.Generator], torch.Tensor]


class _Optimizers:
    """Both Adam states of a learner behind the one-optimizer checkpoint interface."""

    def __init__(self, learner: ImaginationLearner) -> None:
        self.learner = learner

    def state_dict(self) -> dict:
        return self.learner.optimizer_state()

    def load_state_dict(self, state: dict) -> None:
        self.learner.load_optimizer_state(state)


def make_reward(
    kind: str, distance: torch.nn.Module | None = None, reverse: torch.nn.Module | None = None
) -> RewardFn:
    """The reward function of ``kind``: ``temporal_distance`` (needs the predictor),
    ``cosine`` or ``wm_clip`` (needs the reverse map; goals are prompt embeddings)."""
    if kind == "temporal_distance":
        if distance is None:
            raise ValueError("the temporal-distance reward needs a trained distance predictor")
        return temporal_distance_reward(freeze(distance))
    if kind == "cosine":
        return cosine_reward
    if kind == "wm_clip":
        if reverse is None:
            raise ValueError("the WM-CLIP reward needs a trained reverse map")
        from founder_gym.grounding.reverse import wm_clip_reward

        return wm_clip_reward(freeze(reverse))
    raise ValueError(f"unknown reward {kind!r}")


def fixed_goal(goal: torch.Tensor) -> GoalFn:
    """Every start state gets the same ``(1, F)`` goal."""

    def fn(batch: int, generator: torch.Generator) -> torch.Tensor:
        return goal.expand(batch, -1)

    return fn


def train_behavior(
    out: str | Path,
    wm: WorldModel,
    states: EncodedStates,
    goal_fn: GoalFn,
    reward_fn: RewardFn,
    config: BehaviorConfig,
    meta: dict[str, Any],
    goal_tensors: dict[str, torch.Tensor],
    resume: bool = False,
    progress: bool = True,
) -> tuple[ImaginationLearner, dict[str, float]]:
    """Train (or continue) the policy in ``out``.

    Args:
        out: behaviour directory.
        wm: the world model (frozen here).
        states: encoded dataset rows (start states).
        goal_fn: ``(batch, generator) -> (batch, F)`` goals.
        reward_fn: ``(feat (N, H, F), goal (N, F)) -> (N, H)``.
        config: behaviour settings.
        meta: what ``config.json`` records besides the config (prompt, reward, VLM).
        goal_tensors: saved as ``goal.safetensors``.
        resume: continue from ``out``'s checkpoint.

    Raises:
        FileExistsError: ``out`` holds a policy and ``resume`` is not set.
    """
    out = Path(out)
    freeze(wm)
    torch.manual_seed(config.seed)
    goal_size = int(goal_fn(1, torch.Generator().manual_seed(0)).shape[-1])
    learner = ImaginationLearner(
        states.feat_size, wm.action_dim, meta.get("discrete", False), config, goal_size
    )
    step = 0
    if resume:
        step = int(load_training_state(out, learner, _Optimizers(learner))["step"])
    elif (out / "checkpoint").exists():
        raise FileExistsError(
            f"{out} already holds a policy; pass resume=True (--resume) or remove it"
        )
    else:
        write_run_config(out, {**meta, "config": asdict(config)})
        save_file({k: v.detach().clone() for k, v in goal_tensors.items()}, str(out / GOAL_FILE))
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(out / "tb"), purge_step=step)
    rows = len(states)
    last: dict[str, float] = {}
    start, t0 = step, time.perf_counter()
    bar = tqdm(total=config.steps, initial=step, desc=f"behaviour {out.name}", disable=not progress)
    while step < config.steps:
        rng = np.random.default_rng((config.seed, step))
        gen = torch.Generator().manual_seed(int(rng.integers(2**31)))
        pick = torch.from_numpy(rng.integers(0, rows, config.batch_size))
        begin = start_states(states.deter[pick], states.probs[pick], gen)
        metrics = learner.train_step(wm, begin, goal_fn(config.batch_size, gen), reward_fn)
        if not np.isfinite(metrics["actor_loss"]) or not np.isfinite(metrics["critic_loss"]):
            raise FloatingPointError(f"behaviour loss is not finite at step {step}: {metrics}")
        step += 1
        bar.update(1)
        if step % config.log_every == 0 or step == config.steps:
            last = dict(metrics, steps_per_s=(step - start) / max(time.perf_counter() - t0, 1e-9))
            for name, value in last.items():
                writer.add_scalar(f"behavior/{name}", value, step)
            with (out / METRICS_FILE).open("a") as f:
                f.write(json.dumps({"step": step, **last}) + "\n")
            bar.set_postfix(reward=f"{metrics['reward']:.3f}")
        if step % config.checkpoint_every == 0 or step == config.steps:
            write_checkpoint(out, learner, _Optimizers(learner), {"step": step})
    bar.close()
    writer.close()
    return learner, last


def load_behavior(
    out: str | Path, feat_size: int, action_dim: int
) -> tuple[ImaginationLearner, dict[str, Any], dict[str, torch.Tensor]]:
    """A trained policy: the learner (eval mode), its ``config.json`` and goal tensors."""
    from founder_gym.common.training_state import CHECKPOINT_DIR, WEIGHTS_FILE, read_state

    out = Path(out)
    meta = read_run_config(out)
    read_state(out)
    config = BehaviorConfig(**meta["config"])
    goals = load_file(str(out / GOAL_FILE))
    learner = ImaginationLearner(
        feat_size, action_dim, meta.get("discrete", False), config, int(goals["goal"].shape[-1])
    )
    learner.load_state_dict(load_file(str(out / CHECKPOINT_DIR / WEIGHTS_FILE)))
    return learner.eval(), meta, goals
