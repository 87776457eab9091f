"""Data-collection policies: correlated random, intrinsically motivated exploration, and
privileged experts (stable-baselines3 trained online on the state with the task reward).

Each ``run_*`` function drives an :class:`EpisodeRecorder`-wrapped env until the recorder
has ``steps`` transitions (the last episode is finished, so it may exceed them a little).

Experts are stored and read back by :mod:`founder_gym.data.experts` (safetensors + JSON,
weights only: a dataset folder never runs code).
"""

from __future__ import annotations

import json
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from founder_gym.data.experts import (
    EXPERT_SUFFIX,
    LEGACY_SUFFIX,
    SB3_POLICY,
    load_sb3_expert,
    save_sb3_expert,
    sb3_algorithm,
    sb3_policy_weights,
)
from founder_gym.data.recorder import EpisodeRecorder
from founder_gym.envs.wrappers import SB3ObservationWrapper

if TYPE_CHECKING:
    pass


@dataclass(frozen=True)
class PolicyConfig:
    """Settings of the collection policies.

    Attributes:
        correlation: AR(1) coefficient of random continuous actions (0: white noise); for
            integer actions, the probability of repeating the previous action (of each
            slot, independently, for multi-discrete actions).
        noise_scale: standard deviation of the random actions before clipping to [-1, 1].
        rnd_dim: output size of the random-network-distillation target.
        rnd_hidden: hidden width of the RND networks.
        rnd_lr: learning rate of the RND predictor.
        checkpoint_every: steps between expert checkpoints.
        sac_learning_starts: random steps before SAC updates.
        sac_net: hidden sizes of SAC's actor and critics.
        sac_batch: SAC minibatch size. With (128, 128) and 128 an update takes about 6 ms on
            2 CPU cores (SB3's defaults, (256, 256) and 256, take about 20 ms).
        ppo_steps: PPO rollout length.
    """

    correlation: float = 0.8
    noise_scale: float = 0.6
    rnd_dim: int = 32
    rnd_hidden: int = 128
    rnd_lr: float = 1e-3
    checkpoint_every: int = 10_000
    sac_learning_starts: int = 1_000
    sac_net: tuple[int, ...] = (128, 128)
    sac_batch: int = 128
    ppo_steps: int = 512


class CorrelatedRandomPolicy:
    """Temporally correlated random actions, so random data is not only jitter.

    Continuous: ``a_t = clip(rho * a_{t-1} + sqrt(1 - rho^2) * N(0, scale^2))``.
    Discrete: repeat the previous action with probability ``rho``, else draw uniformly.
    MultiDiscrete: the same per slot, independently (int64 ``(K,)``).
    """

    def __init__(self, space: gym.Space, correlation: float, scale: float, seed: int) -> None:
        if not 0.0 <= correlation < 1.0:
            raise ValueError(f"correlation must be in [0, 1), got {correlation}")
        self.space = space
        self.rho = correlation
        self.scale = scale
        self.rng = np.random.default_rng(seed)
        self._last: Any = None

    def reset(self) -> None:
        """Forget the previous action (new episode)."""
        self._last = None

    def __call__(self) -> Any:
        """The next action."""
        if isinstance(self.space, gym.spaces.Discrete):
            if self._last is None or self.rng.random() >= self.rho:
                self._last = int(self.space.start + self.rng.integers(self.space.n))
            return self._last
        if isinstance(self.space, gym.spaces.MultiDiscrete):
            fresh = self.space.start + self.rng.integers(0, self.space.nvec)
            if self._last is not None:
                keep = self.rng.random(self.space.nvec.shape) < self.rho
                fresh = np.where(keep, self._last, fresh)
            self._last = fresh.astype(np.int64)
            return self._last.copy()
        noise = self.rng.normal(0.0, self.scale, self.space.shape)
        if self._last is None:
            value = noise
        else:
            value = self.rho * self._last + np.sqrt(1 - self.rho**2) * noise
        self._last = np.clip(value, -1.0, 1.0)
        return self._last.astype(np.float32)


def run_random(env: EpisodeRecorder, steps: int, config: PolicyConfig, seed: int) -> None:
    """Collect ``steps`` transitions with :class:`CorrelatedRandomPolicy`."""
    policy = CorrelatedRandomPolicy(env.action_space, config.correlation, config.noise_scale, seed)
    episode = 0
    while env.steps_recorded < steps:
        env.reset(seed=seed + episode)
        policy.reset()
        episode += 1
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(policy())
            done = terminated or truncated


class RNDReward(gym.Wrapper):
    """Replace the reward by a random-network-distillation novelty bonus on the state.

    The bonus is the predictor's squared error against a fixed random target network,
    divided by a running standard deviation; the predictor takes one gradient step per env
    step on the new state. The task reward is never used.
    """

    def __init__(self, env: gym.Env, config: PolicyConfig, seed: int) -> None:
        super().__init__(env)
        import torch
        from torch import nn

        torch.manual_seed(seed)
        dim = int(np.prod(env.observation_space.shape))

        def mlp() -> nn.Module:
            return nn.Sequential(
                nn.Linear(dim, config.rnd_hidden),
                nn.ReLU(),
                nn.Linear(config.rnd_hidden, config.rnd_dim),
            )

        self._torch = torch
        self.target, self.predictor = mlp(), mlp()
        for p in self.target.parameters():
            p.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.predictor.parameters(), lr=config.rnd_lr)
        self._count, self._mean, self._m2 = 0, 0.0, 0.0
        self._obs_mean = np.zeros(dim)
        self._obs_m2 = np.ones(dim)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Step; return the novelty bonus as the reward."""
        obs, _, terminated, truncated, info = self.env.step(action)
        torch = self._torch
        self._count += 1
        flat = np.asarray(obs, np.float64).reshape(-1)
        delta = flat - self._obs_mean
        self._obs_mean += delta / self._count
        self._obs_m2 += delta * (flat - self._obs_mean)
        normed = (flat - self._obs_mean) / np.sqrt(self._obs_m2 / max(self._count, 2) + 1e-8)
        x = torch.as_tensor(np.clip(normed, -5, 5), dtype=torch.float32)[None]
        error = (self.predictor(x) - self.target(x)).pow(2).mean()
        self.optimizer.zero_grad()
        error.backward()
        self.optimizer.step()
        value = float(error.detach())
        d = value - self._mean
        self._mean += d / self._count
        self._m2 += d * (value - self._mean)
        std = np.sqrt(self._m2 / max(self._count - 1, 1)) + 1e-8
        return obs, value / std, terminated, truncated, info


def sb3_expert(path: Path, env: gym.Env, seed: int, config: PolicyConfig) -> Any:
    """The model :func:`run_sb3` trains: resumed from ``path`` (see :func:`save_sb3_expert`);
    else from the policy weights of a legacy SB3 zip beside it (fresh optimisers, with a
    warning naming the file; ``num_timesteps`` from its ``data`` entry parsed as plain
    JSON, whose base64 pickles are never decoded); else new."""
    from founder_gym.common.checkpoint_io import load_weights

    if path.exists():
        return load_sb3_expert(path, env, seed)
    name, algorithm = sb3_algorithm(env.action_space)
    if name == "sac":
        built = {"learning_starts": config.sac_learning_starts}
    else:
        built = {"n_steps": config.ppo_steps}
    model = algorithm(SB3_POLICY, env, seed=seed, verbose=0, **built)
    legacy = path.with_suffix(LEGACY_SUFFIX)
    if legacy.exists():
        load_weights(model.policy, sb3_policy_weights(legacy), origin=str(legacy))
        try:
            with zipfile.ZipFile(legacy) as archive:
                steps = json.loads(archive.read("data")).get("num_timesteps")
        except (KeyError, ValueError, AttributeError):  # no data entry, not JSON, no object
            steps = 0
        model.num_timesteps = steps if type(steps) is int and steps >= 0 else 0
        warnings.warn(
            f"resuming from the policy weights of the legacy SB3 zip {legacy} with fresh "
            f"optimisers (its pickled parts are never loaded); checkpoints now go to {path}",
            stacklevel=2,
        )
    return model


def run_sb3(
    env: EpisodeRecorder,
    steps: int,
    config: PolicyConfig,
    seed: int,
    model_path: Path,
    intrinsic: bool,
    on_checkpoint: Callable[[Path], None] | None = None,
) -> Path:
    """Train SAC (``Box``) or PPO (``Discrete``, ``MultiDiscrete``) online on the privileged
    state while the recorder keeps every transition of the run (the training buffer,
    random to expert).

    Args:
        env: the recorded env.
        steps: transitions to record.
        config: policy settings.
        seed: SB3 seed.
        model_path: where the model is saved (``.safetensors`` and a ``.json`` record, see
            :func:`save_sb3_expert`); an existing one (or a legacy ``.zip`` beside it, see
            :func:`sb3_expert`) is loaded weights-only and its training continued.
        intrinsic: reward with :class:`RNDReward` instead of the task reward (``explore``).
        on_checkpoint: called with the path after each save.

    Returns:
        ``model_path``.

    Raises:
        ValueError: ``model_path`` does not end in ``.safetensors``.
        CheckpointError: the saved expert is unreadable or written for another model.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    if model_path.suffix != EXPERT_SUFFIX:
        raise ValueError(f"model_path must end in {EXPERT_SUFFIX}, got {model_path}")
    state_env: gym.Env = SB3ObservationWrapper(env, ("state",))
    if intrinsic:
        state_env = RNDReward(state_env, config, seed)
    state_env.reset(seed=seed)
    model = sb3_expert(model_path, state_env, seed, config)

    class _Budget(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.last_save = env.steps_recorded

        def _on_step(self) -> bool:
            if env.steps_recorded - self.last_save >= config.checkpoint_every:
                save_sb3_expert(model, model_path)
                self.last_save = env.steps_recorded
                if on_checkpoint is not None:
                    on_checkpoint(model_path)
            return env.steps_recorded < steps  # stops at an episode's end

    episode_cap = env.unwrapped.task_spec.episode_steps
    model.learn(
        total_timesteps=steps + 2 * episode_cap, callback=_Budget(), reset_num_timesteps=False
    )
    save_sb3_expert(model, model_path)
    return model_path
