"""Training the universal policy: one goal-conditioned actor-critic for every prompt.

Goals come from the encoded dataset (:class:`~founder_gym.behavior.goals.DatasetGoals`:
hindsight states of the same episode, states of other episodes and ``Q(e)`` of dataset
clips) and the reward is the method's own (``-D(z_t, z_g)`` for FOUNDER). A prompt is then
served at rollout by grounding it (``z_g = Q(e_g)``), with no training
(:mod:`founder_gym.agents.prompt_goals`).
"""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path

import torch

from founder_gym.agents.founder_files import FounderParts
from founder_gym.agents.stages import FounderConfig
from founder_gym.behavior.goals import DatasetGoals
from founder_gym.behavior.train import train_behavior
from founder_gym.common.run_layout import RunLayout
from founder_gym.common.training_state import CHECKPOINT_DIR
from founder_gym.data.dataset import OfflineDataset
from founder_gym.methods.base import RewardMethod

UNIVERSAL_PROMPT = "<universal>"


def train_universal(
    layout: RunLayout,
    method: RewardMethod,
    vlm_identity: str,
    config: FounderConfig,
    seed: int,
    dataset: OfflineDataset | None = None,
    total_steps: int | None = None,
    progress: bool = True,
) -> FounderParts:
    """Train (or resume, or load when done) the universal policy of ``method`` in
    ``RUN/universal/{reward}-seed{k}``.

    Args:
        layout: the pretrained run.
        method: the reward method (its goal must be a world-model state).
        vlm_identity: the VLM of the run's mapping and clip embeddings.
        config: every stage's config (``universal`` and ``behavior`` are used).
        seed: the behaviour seed.
        dataset: the run's dataset, open (default: opened from the run's record).
        total_steps: gradient steps in place of ``config.universal.steps``.

    Raises:
        ValueError: a method whose goal is not a world-model state.
    """
    from founder_gym.grounding.train import load_mapping, paired_states
    from founder_gym.worldmodel.checkpoint import load_world_model, with_dataset_actions

    objective = method.universal_reward(layout.wm)  # refuses WM-CLIP / GenRL first
    if dataset is None:
        from founder_gym.common.training_state import read_run_config

        dataset = OfflineDataset(read_run_config(layout.wm.root)["dataset"]["root"])
    wm = with_dataset_actions(load_world_model(layout.wm.root), dataset)
    states, embed, frames, _ = paired_states(layout.wm.root, vlm_identity, dataset)
    mapping = load_mapping(layout.wm.root, vlm_identity)
    universal = config.universal
    if total_steps is not None:
        universal = replace(universal, steps=total_steps)
    behavior = replace(config.behavior, steps=universal.steps, seed=seed)
    goals = DatasetGoals(states, universal, behavior.goal_sample, embed, mapping, frames)
    out = layout.universal(method.name, seed)
    meta = {
        "prompt": UNIVERSAL_PROMPT,
        "reward": method.name,
        "vlm": vlm_identity,
        "universal": asdict(universal),
    }
    feat = torch.zeros(1, wm.config.feat_size)
    learner, _ = train_behavior(
        out,
        wm,
        states,
        None,
        objective.reward,
        behavior,
        meta,
        {"goal": feat, "embedding": torch.zeros(1, embed.shape[1])},
        resume=(out / CHECKPOINT_DIR).exists(),
        progress=progress,
        row_goals=goals,
    )
    return FounderParts(
        wm,
        learner,
        mapping,
        feat,
        torch.zeros(1, embed.shape[1]),
        learner.config,
        wm.actions,
        objective.modules,
        out,
    )


def universal_init(layout: RunLayout, reward: str, seed: int) -> dict[str, torch.Tensor]:
    """The universal policy's learner weights (actor, critics, normalisers), to start a
    per-prompt policy from.

    Raises:
        FileNotFoundError: no universal policy of ``reward`` and ``seed`` in the run.
    """
    from founder_gym.common.checkpoint_io import read_weights
    from founder_gym.common.training_state import WEIGHTS_FILE

    path = Path(layout.universal(reward, seed)) / CHECKPOINT_DIR / WEIGHTS_FILE
    if not path.is_file():
        raise FileNotFoundError(
            f"no universal policy at {path.parent.parent}; train it first "
            f"(`founder-gym learn DOMAIN --dataset D --universal`, agent.learn(dataset))"
        )
    return read_weights(path)


def wm_image_size(layout: RunLayout) -> int:
    """The image size of the run's world model."""
    from founder_gym.worldmodel.checkpoint import read_run_config
    from founder_gym.worldmodel.config import model_config_from_dict

    return model_config_from_dict(read_run_config(layout.wm.root)["model"]).image_size
