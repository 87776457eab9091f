"""What a reward method is: the protocol every method of the comparison implements.

A method (FOUNDER, FOUNDER w/o TempD, WM-CLIP, GenRL, GenRL-TempD, ...) shares FOUNDER's
pretraining (world model, encoding, clip embeddings, aligner, mapping Q(z | e), distance
D) and adds two things:

* :meth:`RewardMethod.pretrain`: the modules of its own it trains on a world-model run (a
  reverse map, a connector, ...), each skipped when done and resumed when started;
* :meth:`RewardMethod.objective`: for a prompt embedding, the reward the actor-critic
  maximises in imagination and the goal the policy is conditioned on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import torch

from founder_gym.behavior.config import BehaviorConfig
from founder_gym.behavior.learner import RewardFn
from founder_gym.behavior.train import GoalFn, fixed_goal
from founder_gym.common.run_layout import WorldModelRun
from founder_gym.data.dataset import OfflineDataset
from founder_gym.grounding.config import DistanceConfig, MappingConfig
from founder_gym.grounding.mapping import MappingFunction


@dataclass(frozen=True)
class PretrainContext:
    """What a method's pretraining gets.

    Attributes:
        wm: the world-model run (its encodings and the shared grounding are done).
        dataset: the run's dataset, open.
        vlm_identity: the VLM whose cached clip embeddings pair with the states.
        mapping, distance: the run's grounding configs (the baselines size their own
            modules like the mapping function).
        progress: progress bars.
    """

    wm: WorldModelRun
    dataset: OfflineDataset
    vlm_identity: str
    mapping: MappingConfig
    distance: DistanceConfig
    progress: bool = True


@dataclass(frozen=True)
class GoalContext:
    """What a method builds a prompt's objective from.

    Attributes:
        wm: the world-model run (trained modules are loaded from it).
        model: the world model itself.
        mapping: the trained Q(z | e).
        embedding: ``(1, E)`` the prompt's VLM embedding.
        vlm_identity: the VLM it came from.
        behavior: the behaviour config (``goal_sample``).
    """

    wm: WorldModelRun
    model: Any
    mapping: MappingFunction
    embedding: torch.Tensor
    vlm_identity: str
    behavior: BehaviorConfig


@dataclass
class Objective:
    """A prompt's objective under one method.

    Attributes:
        reward: ``(feat (N, H, F), goal (N, G)) -> (N, H)``.
        goal: ``(1, G)`` what the policy is conditioned on (saved with the agent).
        goal_fn: ``(batch, generator) -> (batch, G)`` goals per rollout (fixed or sampled).
        modules: the trained modules the reward uses, by name (kept with the agent).
    """

    reward: RewardFn
    goal: torch.Tensor
    goal_fn: GoalFn
    modules: dict[str, torch.nn.Module] = field(default_factory=dict)


class RewardMethod:
    """One method of the comparison (subclass, set the class attributes, register it in
    :data:`founder_gym.methods.METHODS`).

    Attributes:
        name: its key (``--reward``, ``agent.json``'s ``reward``).
        title: its column in result tables.
        per_state: its reward is a function of one state and the goal (pseudo-reward traces
            are defined for it); otherwise it scores state sequences (``reward-eval``
            scores it over whole trajectories).
        world_model: the world model it is trained on, a key of
            :data:`~founder_gym.common.run_layout.WORLD_MODEL_DIRS` (``founder``: DreamerV3's
            h-conditioned posterior; ``genrl``: GenRL's observation-only posterior).
        shared_stages: which of the shared grounding stages (``mapping``, ``distance``) it
            needs on its world model.
    """

    name: ClassVar[str]
    title: ClassVar[str]
    per_state: ClassVar[bool] = True
    world_model: ClassVar[str] = "founder"
    shared_stages: ClassVar[tuple[str, ...]] = ("mapping", "distance")

    def pretrain(self, ctx: PretrainContext) -> None:
        """Train the modules this method adds to the shared pretraining (default none)."""

    def objective(self, ctx: GoalContext) -> Objective:
        """The reward and goal of the prompt in ``ctx``."""
        raise NotImplementedError

    def universal_reward(self, wm: WorldModelRun) -> Objective:
        """The reward of the universal policy, whose goals are world-model states drawn from
        the dataset (its ``goal`` is unused).

        Raises:
            ValueError: the method's goal is not a world-model state (WM-CLIP, GenRL).
        """
        raise ValueError(
            f"reward {self.name!r} has no universal policy: its goal is not a world-model "
            "state; use temporal_distance (FOUNDER) or cosine"
        )

    def goal_fn(
        self,
        goal: torch.Tensor,
        embedding: torch.Tensor,
        mapping: MappingFunction,
        behavior: BehaviorConfig,
    ) -> GoalFn:
        """The goals a saved policy acts toward (default: always its ``(1, G)`` goal)."""
        return fixed_goal(goal)


def sampled_goal(mapping: MappingFunction, embedding: torch.Tensor) -> GoalFn:
    """A fresh sample of Q(z | e_g) per rollout (``generator`` seeds it)."""

    def fn(batch: int, generator: torch.Generator) -> torch.Tensor:
        with torch.no_grad():
            return mapping.goal(embedding.expand(batch, -1), sample=True, generator=generator)

    return fn
