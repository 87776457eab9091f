"""WM-CLIP (the baseline of GenRL's paper): a reverse map R(z) -> e from world-model states
to the VLM space, trained with MSE on the dataset's (state, clip embedding) pairs; reward
``cos(R(z_t), e_prompt)``, and the policy is conditioned on the prompt embedding itself.

Its module lives at ``WM/grounding/reverse-{vlm}/``.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from founder_gym.behavior.learner import freeze
from founder_gym.behavior.train import fixed_goal
from founder_gym.common.run_layout import WorldModelRun
from founder_gym.common.training_state import stage_started
from founder_gym.data.dataset import OfflineDataset
from founder_gym.grounding.config import MappingConfig
from founder_gym.grounding.train import (
    check_world_model_step,
    fit,
    grounding_done,
    load_trained,
    paired_states,
    split_train_held,
    stage_config,
    world_model_record,
)
from founder_gym.methods.base import (
    GoalContext,
    Objective,
    PretrainContext,
    RewardMethod,
)
from founder_gym.methods.wm_clip_model import ReverseMap, wm_clip_reward


class WMClipMethod(RewardMethod):
    """WM-CLIP: reward ``cos(R(z_t), e_g)``, goal = the prompt embedding."""

    name = "wm_clip"
    title = "WM-CLIP"

    def pretrain(self, ctx: PretrainContext) -> None:
        out = ctx.wm.reverse(ctx.vlm_identity)
        if not grounding_done(out, ctx.wm.root, ctx.mapping.steps):
            train_reverse(
                ctx.wm.root,
                ctx.vlm_identity,
                ctx.mapping,
                resume=stage_started(out),
                progress=ctx.progress,
                dataset=ctx.dataset,
            )

    def objective(self, ctx: GoalContext) -> Objective:
        reverse = freeze(load_reverse(ctx.wm.root, ctx.vlm_identity))
        goal = ctx.embedding  # WM-CLIP's policy is conditioned on the prompt embedding
        return Objective(wm_clip_reward(reverse), goal, fixed_goal(goal), {"reverse": reverse})


def train_reverse(
    run: str | Path,
    vlm_identity: str,
    config: MappingConfig | None = None,
    resume: bool = False,
    progress: bool = True,
    dataset: OfflineDataset | None = None,
) -> dict[str, Any]:
    """Train WM-CLIP's reverse map R(z) -> e (MSE) on a world-model run (``dataset``: the
    run's, already open). Returns the held-out mean cosine."""
    out = WorldModelRun(run).reverse(vlm_identity)
    check_world_model_step(out, run)
    config = stage_config(out, resume, config, MappingConfig)
    states, embed, frames, _ = paired_states(run, vlm_identity, dataset)
    train_rows, held_rows, _, _ = split_train_held(states, config.holdout_every, frames - 1)
    torch.manual_seed(config.seed)
    module = ReverseMap(states.feat_size, embed.shape[1], config)

    def batch_loss(index: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        rng = np.random.default_rng((config.seed, index))
        gen = torch.Generator().manual_seed(int(rng.integers(2**31)))
        rows = train_rows[torch.from_numpy(rng.integers(0, len(train_rows), config.batch_size))]
        return module.loss(states.features(rows, generator=gen), embed[rows])

    meta = {
        "kind": "reverse",
        "vlm": vlm_identity,
        "embed_dim": int(embed.shape[1]),
        "feat_size": states.feat_size,
        **world_model_record(run),
        "config": asdict(config),
    }
    fit(module, batch_loss, out, meta, config, resume, "reverse map", progress)
    with torch.no_grad():
        module.eval()
        pick = held_rows[:4096]
        _, metrics = module.loss(states.features(pick, sample=False), embed[pick])
    result = {"pairs": len(pick), "held_out_cosine": float(metrics["cosine"])}
    (out / "diagnostic.json").write_text(json.dumps(result, indent=2))
    return result


def load_reverse(run: str | Path, vlm_identity: str) -> ReverseMap:
    """The trained WM-CLIP reverse map of a run for a VLM (raises CheckpointError)."""
    out = WorldModelRun(run).reverse(vlm_identity)
    check_world_model_step(out, run)
    return load_trained(
        out,
        lambda m, c: ReverseMap(int(m["feat_size"]), int(m["embed_dim"]), c),
        f"no WM-CLIP reverse map for {vlm_identity} in {run}",
        MappingConfig,
        ("feat_size", "embed_dim"),
    )
