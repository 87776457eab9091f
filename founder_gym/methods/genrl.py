"""GenRL and GenRL-TempD, on GenRL's own world model (``RUN/wm-genrl/``: its posterior sees
the observation embedding only, so a stochastic state holds one frame).

A connector maps the prompt embedding to an 8-step target sequence of stochastic states
(``WM/grounding/connector-{vlm}/``), rewarded by the best-aligned cosine to that sequence
(GenRL) or by minus a temporal distance over stochastic states (GenRL-TempD,
``WM/grounding/distance-stoch/``). The policy is conditioned on the target's mean state.
"""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from founder_gym.behavior.learner import freeze
from founder_gym.behavior.train import fixed_goal
from founder_gym.common.run_layout import WorldModelRun
from founder_gym.common.training_state import read_run_config, stage_started
from founder_gym.data.dataset import OfflineDataset
from founder_gym.grounding.config import MappingConfig
from founder_gym.grounding.train import (
    check_world_model_step,
    fit,
    grounding_done,
    load_distance,
    load_trained,
    paired_states,
    split_train_held,
    stage_config,
    train_distance,
    world_model_record,
)
from founder_gym.methods.base import (
    GoalContext,
    Objective,
    PretrainContext,
    RewardMethod,
)
from founder_gym.methods.genrl_connector import Connector, genrl_reward
from founder_gym.worldmodel.config import model_config_from_dict

CONNECTOR_LENGTH = 8  # GenRL's 8-step chunks


class GenRLMethod(RewardMethod):
    """GenRL: the connector's target sequence, best-aligned cosine reward."""

    name = "genrl"
    title = "GenRL"
    per_state = False
    world_model = "genrl"  # its own world model: a posterior on the observation alone
    shared_stages = ("mapping",)  # no distance over full states (TempD trains its own)
    stoch_distance = False

    def pretrain(self, ctx: PretrainContext) -> None:
        out = ctx.wm.connector(ctx.vlm_identity)
        if not grounding_done(out, ctx.wm.root, ctx.mapping.steps):
            train_connector(
                ctx.wm.root,
                ctx.vlm_identity,
                ctx.mapping,
                stage_started(out),
                ctx.progress,
                ctx.dataset,
            )
        if self.stoch_distance:
            stoch = replace(ctx.distance, stoch_only=True)
            out = ctx.wm.distance(stoch_only=True)
            if not grounding_done(out, ctx.wm.root, stoch.steps):
                train_distance(ctx.wm.root, stoch, stage_started(out), ctx.progress, ctx.dataset)

    def objective(self, ctx: GoalContext) -> Objective:
        with torch.no_grad():
            target = load_connector(ctx.wm.root, ctx.vlm_identity).sequence(ctx.embedding)
        modules: dict[str, torch.nn.Module] = {}
        distance = None
        if self.stoch_distance:
            distance = modules["distance"] = freeze(load_distance(ctx.wm.root, stoch_only=True))
        reward = genrl_reward(target, ctx.model.config.deter, distance)
        goal = target.mean(1)  # the policy is conditioned on the target's mean state
        return Objective(reward, goal, fixed_goal(goal), modules)


class GenRLFounderWMMethod(GenRLMethod):
    """GenRL on FOUNDER's world model (h-conditioned posterior): the ablation that tells the
    world model's share of Table 1's gap from the reward's."""

    name = "genrl_founder_wm"
    title = "GenRL (FOUNDER's WM)"
    world_model = "founder"


class GenRLTempDMethod(GenRLMethod):
    """GenRL-TempD: GenRL's target sequence, minus a temporal distance of stochastic parts."""

    name = "genrl_tempd"
    title = "GenRL-TempD"
    stoch_distance = True


def train_connector(
    run: str | Path,
    vlm_identity: str,
    config: MappingConfig | None = None,
    resume: bool = False,
    progress: bool = True,
    dataset: OfflineDataset | None = None,
) -> dict[str, Any]:
    """Train the connector on (clip embedding at ``t``, posterior ``s_{t-L+1..t}``) pairs.
    Returns the held-out KL."""
    out = WorldModelRun(run).connector(vlm_identity)
    check_world_model_step(out, run)
    config = stage_config(out, resume, config, MappingConfig)
    states, embed, frames, wm = paired_states(run, vlm_identity, dataset)
    length = CONNECTOR_LENGTH
    train_rows, held_rows, _, _ = split_train_held(
        states, config.holdout_every, max(frames, length) - 1
    )
    torch.manual_seed(config.seed)
    module = Connector(embed.shape[1], wm, config, length)
    offsets = torch.arange(-length + 1, 1)

    def batch_loss(index: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        rng = np.random.default_rng((config.seed, index))
        rows = train_rows[torch.from_numpy(rng.integers(0, len(train_rows), config.batch_size))]
        return module.loss(embed[rows], states.probs[rows[:, None] + offsets].float())

    meta = {
        "kind": "connector",
        "vlm": vlm_identity,
        "embed_dim": int(embed.shape[1]),
        "length": length,
        **world_model_record(run),
        "config": asdict(config),
    }
    fit(module, batch_loss, out, meta, config, resume, "connector", progress)
    with torch.no_grad():
        pick = held_rows[:2048]
        _, metrics = module.loss(embed[pick], states.probs[pick[:, None] + offsets].float())
    result = {"pairs": len(pick), "held_out_kl": float(metrics["kl"])}
    (out / "diagnostic.json").write_text(json.dumps(result, indent=2))
    return result


def load_connector(run: str | Path, vlm_identity: str) -> Connector:
    """The trained connector of a run for a VLM (raises CheckpointError)."""
    wm = model_config_from_dict(read_run_config(run)["model"])
    out = WorldModelRun(run).connector(vlm_identity)
    check_world_model_step(out, run)
    return load_trained(
        out,
        lambda m, c: Connector(int(m["embed_dim"]), wm, c, int(m["length"])),
        f"no GenRL connector for {vlm_identity} in {run}",
        MappingConfig,
        ("embed_dim", "length"),
    )
