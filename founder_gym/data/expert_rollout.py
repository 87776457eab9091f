"""The expert part of a dataset: episodes of saved experts of increasing competence.

A training buffer holds the whole run of an RL agent, from poor to good; recording the
early, middle and final snapshots of a trained expert (or a scripted one), each episode
with its own action-noise level, gives a dataset the same spread without training while
rendering. Each episode's ``source`` says which stage and noise made it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from founder_gym.data.recorder import EpisodeRecorder
from founder_gym.experts.load import Expert, expert_kind, load_expert
from founder_gym.experts.store import STAGES


@dataclass(frozen=True)
class ExpertMix:
    """How expert episodes are drawn.

    Attributes:
        stage_weights: probability of each stage (``early``, ``middle``, ``final``) of a
            trained expert per episode (scripted experts have only their one controller).
        noise_levels: per-episode action noise, drawn uniformly from these (Gaussian std
            for continuous actions; random-action probability for Crafter).
    """

    stage_weights: tuple[float, float, float] = (0.2, 0.3, 0.5)
    noise_levels: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3)

    def __post_init__(self) -> None:
        if len(self.stage_weights) != len(STAGES) or min(self.stage_weights) < 0:
            raise ValueError(
                f"stage_weights must be {len(STAGES)} weights >= 0, got {self.stage_weights}"
            )
        if not sum(self.stage_weights) > 0:
            raise ValueError(f"stage_weights must not all be 0, got {self.stage_weights}")
        if not self.noise_levels or min(self.noise_levels) < 0:
            raise ValueError(f"noise_levels must be values >= 0, got {self.noise_levels}")


def run_expert(
    env: EpisodeRecorder,
    steps: int,
    mix: ExpertMix,
    seed: int,
    folder: str | Path | None = None,
) -> None:
    """Record ``steps`` transitions of the task's expert (the recorder's task).

    Args:
        env: the recorded env.
        steps: transitions to record (the last episode is finished).
        mix: stage and noise distribution.
        seed: episode seeds and draws.
        folder: trained experts as ``{task}-{stage}.safetensors`` (default: the shipped ones).

    Raises:
        CheckpointError: a trained expert's file is missing or unreadable.
    """
    task = env.task_name
    rng = np.random.default_rng(seed)
    scripted = expert_kind(task) == "scripted"
    stages = ("final",) if scripted else STAGES
    weights = np.asarray(mix.stage_weights if not scripted else (1.0,), np.float64)
    experts: dict[str, Expert] = {s: load_expert(task, s, folder=folder) for s in stages}
    base = dict(env.source)
    episode = 0
    while env.steps_recorded < steps:
        stage = stages[int(rng.choice(len(stages), p=weights / weights.sum()))]
        expert = experts[stage]
        expert.noise = float(rng.choice(mix.noise_levels))
        env.source = {**base, "stage": stage, "noise": expert.noise}
        episode_seed = int(rng.integers(2**31))
        obs, _ = env.reset(seed=episode_seed)
        expert.reset(env, episode_seed)
        episode += 1
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(expert.act(env, obs))
            done = terminated or truncated
