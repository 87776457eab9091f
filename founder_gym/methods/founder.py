"""FOUNDER's reward, -D(z_t, z_g) (``temporal_distance``), and its ablation without the
temporal distance, the cosine between state and goal features (``cosine``).

Both condition the policy on the goal state ``z_g = Q(e_g)`` (its mean, or a fresh sample
per rollout with ``goal_sample``) and need nothing beyond the shared pretraining.
"""

from __future__ import annotations

import torch

from founder_gym.behavior.config import BehaviorConfig
from founder_gym.behavior.learner import cosine_reward, freeze, temporal_distance_reward
from founder_gym.behavior.train import fixed_goal
from founder_gym.common.run_layout import WorldModelRun
from founder_gym.grounding.mapping import MappingFunction
from founder_gym.grounding.train import load_distance
from founder_gym.methods.base import (
    GoalContext,
    GoalFn,
    Objective,
    RewardMethod,
    sampled_goal,
)


class _GoalStateMethod(RewardMethod):
    """Goals are states of Q(e_g): its mean, or a fresh sample per rollout."""

    def goal_fn(
        self,
        goal: torch.Tensor,
        embedding: torch.Tensor,
        mapping: MappingFunction,
        behavior: BehaviorConfig,
    ) -> GoalFn:
        return sampled_goal(mapping, embedding) if behavior.goal_sample else fixed_goal(goal)

    def _goal(self, ctx: GoalContext) -> tuple[torch.Tensor, GoalFn]:
        with torch.no_grad():
            goal = ctx.mapping.goal(ctx.embedding)
        return goal, self.goal_fn(goal, ctx.embedding, ctx.mapping, ctx.behavior)


class TemporalDistanceMethod(_GoalStateMethod):
    """FOUNDER: reward ``-D(z_t, z_g)`` from the trained temporal-distance predictor."""

    name = "temporal_distance"
    title = "FOUNDER"

    def objective(self, ctx: GoalContext) -> Objective:
        distance = freeze(load_distance(ctx.wm.root))
        goal, goal_fn = self._goal(ctx)
        return Objective(temporal_distance_reward(distance), goal, goal_fn, {"distance": distance})

    def universal_reward(self, wm: WorldModelRun) -> Objective:
        distance = freeze(load_distance(wm.root))
        return Objective(
            temporal_distance_reward(distance),
            torch.zeros(0),
            fixed_goal(torch.zeros(0)),
            {"distance": distance},
        )


class CosineMethod(_GoalStateMethod):
    """FOUNDER w/o TempD: reward ``cos(z_t, z_g)``."""

    name = "cosine"
    title = "FOUNDER w/o TempD"

    def objective(self, ctx: GoalContext) -> Objective:
        goal, goal_fn = self._goal(ctx)
        return Objective(cosine_reward, goal, goal_fn)

    def universal_reward(self, wm: WorldModelRun) -> Objective:
        return Objective(cosine_reward, torch.zeros(0), fixed_goal(torch.zeros(0)))
