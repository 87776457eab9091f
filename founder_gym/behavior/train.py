"""Training a goal-conditioned policy for one goal in imagination (resumable).

A behaviour directory holds ``config.json`` (behaviour config, goal description),
``goal.safetensors`` (the goal features, or the prompt embedding when goals are sampled),
``checkpoint/`` (actor, critic, slow critic and normalisers as safetensors, both Adam
states, step, RNG), TensorBoard scalars under ``tb/`` and the same scalars as JSON lines in
``metrics.jsonl``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import save_file

from founder_gym.behavior.config import BehaviorConfig
from founder_gym.behavior.learner import (
    ImaginationLearner,
    RewardFn,
    freeze,
    start_states,
)
from founder_gym.common import distributed
from founder_gym.common.actions import ActionSpec
from founder_gym.common.checkpoint_io import (
    config_from_dict,
    load_weights,
    read_weights,
    require_keys,
)
from founder_gym.common.health import behaviour_health, read_metric, warn_if_unhealthy
from founder_gym.common.training_loop import (
    METRICS_FILE,
    LoopSettings,
    TrainingLoop,
    resume_config,
)
from founder_gym.common.training_state import (
    CHECKPOINT_DIR,
    CONFIG_FILE,
    WEIGHTS_FILE,
    read_run_config,
    read_state,
    write_run_config,
)
from founder_gym.grounding.states import EncodedStates
from founder_gym.worldmodel.model import WorldModel

GOAL_FILE = "goal.safetensors"
GoalFn = Callable[[int, torch.Generator], torch.Tensor]
# goals for given start rows: ``(rows (B,), generator) -> (B, G)`` (universal training)
RowGoalFn = Callable[[torch.Tensor, torch.Generator], torch.Tensor]


class _Optimizers:
    """Both Adam states of a learner behind the one-optimizer checkpoint interface."""

    def __init__(self, learner: ImaginationLearner) -> None:
        self.learner = learner

    def state_dict(self) -> dict:
        return self.learner.optimizer_state()

    def load_state_dict(self, state: dict) -> None:
        self.learner.load_optimizer_state(state)


def fixed_goal(goal: torch.Tensor) -> GoalFn:
    """Every start state gets the same ``(1, F)`` goal."""

    def fn(batch: int, generator: torch.Generator) -> torch.Tensor:
        return goal.expand(batch, -1)

    return fn


def recorded_actions(meta: dict[str, Any], action_dim: int, source: object) -> ActionSpec:
    """The action space a behaviour or agent record names: its ``actions`` entry, else
    (records written before action kinds) its ``discrete`` flag over ``action_dim``.

    Raises:
        ValueError: an unreadable ``actions`` entry, or one whose size is not ``action_dim``.
    """
    if "actions" in meta:
        actions = ActionSpec.from_dict(meta["actions"], source)
        if actions.dim != action_dim:
            raise ValueError(
                f"{source}: actions {actions.describe()} of size {actions.dim}, the world "
                f"model takes {action_dim}"
            )
        return actions
    return ActionSpec("discrete" if meta.get("discrete") else "box", (action_dim,))


def train_behavior(
    out: str | Path,
    wm: WorldModel,
    states: EncodedStates,
    goal_fn: GoalFn | None,
    reward_fn: RewardFn,
    config: BehaviorConfig,
    meta: dict[str, Any],
    goal_tensors: dict[str, torch.Tensor],
    resume: bool = False,
    progress: bool = True,
    row_goals: RowGoalFn | None = None,
    init: dict[str, torch.Tensor] | None = None,
) -> tuple[ImaginationLearner, dict[str, float]]:
    """Train (or continue) the policy in ``out``.

    Args:
        out: behaviour directory.
        wm: the world model (frozen here).
        states: encoded dataset rows (start states).
        goal_fn: ``(batch, generator) -> (batch, F)`` goals (one prompt's).
        reward_fn: ``(feat (N, H, F), goal (N, F)) -> (N, H)``.
        config: behaviour settings.
        meta: what ``config.json`` records besides the config (prompt, reward, VLM); the
            action space (``actions``) is the world model's and is added here.
        goal_tensors: saved as ``goal.safetensors``.
        resume: continue from ``out``'s checkpoint.
        row_goals: in place of ``goal_fn``, a goal per start row (the universal policy's
            dataset goals).
        init: learner weights a fresh run starts from (e.g. the universal policy's, to
            fine-tune it for one prompt); ignored on resume.

    Raises:
        FileExistsError: ``out`` holds a policy and ``resume`` is not set.
        ValueError: neither or both of ``goal_fn`` and ``row_goals``.
    """
    if (goal_fn is None) == (row_goals is None):
        raise ValueError("train_behavior takes exactly one of goal_fn and row_goals")
    if row_goals is None:
        prompt_goals = goal_fn

        def row_goals(rows: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
            return prompt_goals(len(rows), generator)  # type: ignore[misc]

    out = Path(out)
    freeze(wm)
    if resume:
        stored = config_from_dict(
            BehaviorConfig, read_run_config(out).get("config"), out / CONFIG_FILE
        )
        config = resume_config(stored, config, f"behaviour {out.name}")
    torch.manual_seed(config.seed)
    probe = torch.Generator().manual_seed(0)
    one = row_goals(torch.zeros(1, dtype=torch.long), probe)
    meta = {**meta, "actions": wm.actions.to_dict(), "discrete": wm.actions.discrete}
    learner = ImaginationLearner(states.feat_size, wm.actions, config, int(one.shape[-1]))
    if init is not None and not resume:
        learner.load_state_dict(init)
    settings = LoopSettings(
        config.steps,
        config.log_every,
        config.checkpoint_every,
        f"behaviour {out.name}",
        "behavior",
        postfix=("reward",),
        log_first=True,  # the untrained actor's imagined reward: the health check's baseline
    )
    loop = TrainingLoop(out, learner, _Optimizers(learner), settings, progress)
    if resume:
        loop.restore()
    else:
        loop.fresh()
        if distributed.is_main():
            goals = {k: v.detach().clone() for k, v in goal_tensors.items()}
            save_file(goals, str(out / GOAL_FILE))
    write_run_config(out, {**meta, "config": asdict(config)})
    rows, shard = len(states), distributed.shard(config.batch_size)
    early = np.flatnonzero(states.step.numpy() < config.reset_window)  # rows near a reset
    n_early = round(config.reset_fraction * config.batch_size)
    line = distributed.describe(
        learner.precision.describe(), "cpu", f"{config.batch_size}x{config.horizon}"
    )
    distributed.announce(settings.desc, line)

    def step_fn(step: int) -> dict[str, float]:
        rng = np.random.default_rng((config.seed, step))
        gen = torch.Generator().manual_seed(int(rng.integers(2**31)))
        pick = rng.integers(0, rows, config.batch_size)
        if n_early:
            pick[:n_early] = early[rng.integers(0, len(early), n_early)]
        pick = torch.from_numpy(pick[shard])
        begin = start_states(states.deter[pick], states.probs[pick], gen)
        return learner.train_step(wm, begin, row_goals(pick, gen), reward_fn)

    result = loop.run(step_fn)
    if result.steps_run and distributed.is_main():
        rewards = read_metric(out / METRICS_FILE, "reward")
        warn_if_unhealthy(behaviour_health(rewards, f"behaviour {out.name}"))
    return learner, result.last


def load_behavior(
    out: str | Path, feat_size: int, action_dim: int
) -> tuple[ImaginationLearner, dict[str, Any], dict[str, torch.Tensor]]:
    """A trained policy: the learner (eval mode), its ``config.json`` and goal tensors
    (its action space from the record, of the world model's size ``action_dim``)."""
    out = Path(out)
    meta = read_run_config(out)
    read_state(out)
    config = config_from_dict(BehaviorConfig, meta.get("config"), out / CONFIG_FILE)
    goals = read_weights(out / GOAL_FILE)
    require_keys(goals, ("goal",), out / GOAL_FILE)
    actions = recorded_actions(meta, action_dim, out / CONFIG_FILE)
    learner = ImaginationLearner(feat_size, actions, config, int(goals["goal"].shape[-1]))
    load_weights(learner, out / CHECKPOINT_DIR / WEIGHTS_FILE)
    return learner.eval(), meta, goals
