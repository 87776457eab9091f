"""Offline TD3 (and TD3+BC) from pixels with VLM rewards, on stable-baselines3.

The paper's model-free baseline (after GenRL): a frame stack of 3, DrQ-v2's encoder with
random shifts, and reward ``cos(VLM(prompt), VLM(last 8 frames))`` from the dataset's
cached clip embeddings. Training never touches the environment: SB3's ``TD3.train`` draws
batches from :class:`DatasetReplayBuffer`, which reads the dataset on disk. The model is
saved as a normal SB3 zip plus ``td3.json``; :meth:`OfflineTD3.load` reads only the zip's
policy weights (``torch.load(weights_only=True)``), never its pickled parts.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3 import TD3
from tqdm import trange

from founder_gym.baselines.dataset_buffer import DatasetReplayBuffer
from founder_gym.baselines.drq import DrQEncoder
from founder_gym.baselines.frame_stack import push_frames
from founder_gym.baselines.prompted import PromptedBaseline
from founder_gym.common.checkpoint_io import config_from_dict, load_weights
from founder_gym.common.distributed import announce, describe
from founder_gym.common.precision import autocast, check_precision
from founder_gym.common.precision import resolve as resolve_precision
from founder_gym.common.presets import choose
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.experts import sb3_policy_weights
from founder_gym.data.storage import DatasetError

CONFIG_FILE = "td3.json"
MODEL_FILE = "td3.zip"


@dataclass(frozen=True)
class TD3Config:
    """Offline TD3 settings.

    Attributes:
        frames: frame stack ``K``.
        steps: gradient steps.
        batch_size, lr, gamma, tau, policy_delay: TD3.
        net_arch: actor and critic hidden layers.
        features_dim: DrQ-v2 encoder output size.
        pad: random-shift padding in pixels.
        bc_alpha: TD3+BC's alpha (``None``: plain TD3).
        train_chunk: gradient steps per ``TD3.train`` call (progress bar granularity).
        seed: seed.
        precision: ``auto`` (bf16 autocast of the updates where this machine runs it faster),
            ``fp32`` or ``bf16``.
    """

    frames: int = 3
    steps: int = 20_000
    batch_size: int = 256
    lr: float = 1e-4
    gamma: float = 0.99
    tau: float = 0.01
    policy_delay: int = 2
    net_arch: tuple[int, ...] = (256, 256)
    features_dim: int = 50
    pad: int = 4
    bc_alpha: float | None = None
    train_chunk: int = 50
    seed: int = 0
    precision: str = "auto"

    def __post_init__(self) -> None:
        check_precision(self.precision, "TD3Config.precision")
        for name in (
            "frames",
            "steps",
            "batch_size",
            "lr",
            "policy_delay",
            "features_dim",
            "train_chunk",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"TD3Config.{name} must be > 0, got {getattr(self, name)!r}")
        if self.bc_alpha is not None and self.bc_alpha <= 0:
            raise ValueError(f"TD3Config.bc_alpha must be > 0 or None, got {self.bc_alpha!r}")


PRESETS: dict[str, TD3Config] = {
    "tiny": TD3Config(steps=100, batch_size=32, net_arch=(64, 64), features_dim=32, train_chunk=25),
    "small": TD3Config(),
    "paper": TD3Config(steps=500_000, net_arch=(1024, 1024)),
}


def preset(name: str, **overrides: Any) -> TD3Config:
    """The offline TD3 config of preset ``name`` with fields replaced (raises ValueError)."""
    return choose(PRESETS, name, "TD3", **overrides)


class TD3BC(TD3):
    """TD3 whose actor loss adds behaviour cloning when ``bc_alpha`` is set:
    ``-lambda Q(s, pi(s)) + ||pi(s) - a||^2`` with ``lambda = alpha / mean|Q|``."""

    bc_alpha: float | None = None

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        if self.bc_alpha is None:
            return super().train(gradient_steps, batch_size)
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        for _ in range(gradient_steps):
            self._n_updates += 1
            batch = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            with torch.no_grad():
                noise = (torch.randn_like(batch.actions) * self.target_policy_noise).clamp(
                    -self.target_noise_clip, self.target_noise_clip
                )
                next_action = (self.actor_target(batch.next_observations) + noise).clamp(-1, 1)
                next_q = torch.cat(self.critic_target(batch.next_observations, next_action), 1)
                target = (
                    batch.rewards + (1 - batch.dones) * self.gamma * next_q.min(1, keepdim=True)[0]
                )
            critic_loss = sum(
                F.mse_loss(q, target) for q in self.critic(batch.observations, batch.actions)
            )
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            if self._n_updates % self.policy_delay == 0:
                action = self.actor(batch.observations)
                q = self.critic.q1_forward(batch.observations, action)
                lam = self.bc_alpha / q.abs().mean().detach().clamp_min(1e-6)
                actor_loss = -lam * q.mean() + F.mse_loss(action, batch.actions)
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                from stable_baselines3.common.utils import polyak_update

                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                polyak_update(
                    self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0
                )
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)
        self.logger.record("train/n_updates", self._n_updates)


class _Spaces(gym.Env):
    """Only the spaces SB3 needs to build a model; it is never stepped."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None):  # pragma: no cover
        raise RuntimeError("offline TD3 never interacts with an environment")

    def step(self, action):  # pragma: no cover
        raise RuntimeError("offline TD3 never interacts with an environment")


def vlm_rewards(
    dataset_root: str | Path, identity: str, prompt_embedding: torch.Tensor
) -> list[np.ndarray]:
    """Per episode ``(N + 1,)`` cosine of each step's cached clip embedding with the prompt's."""
    from founder_gym.vlm.embed import load_embeddings

    e = F.normalize(prompt_embedding.reshape(1, -1).float(), dim=-1)
    return [
        (F.normalize(x, dim=-1) @ e[0]).numpy().astype(np.float32)
        for x in load_embeddings(dataset_root, identity)
    ]


class OfflineTD3(PromptedBaseline):
    """SB3 TD3 trained offline on a dataset for one prompt, with the ``predict`` signature.

    Args:
        env_id_or_domain: the task family (its action space; never stepped in training).
        vlm: VLM name or object (rewards and prompt embedding).
        preset: ``tiny``, ``small`` or ``paper``.
        bc: TD3+BC with alpha 2.5 instead of plain TD3.
        config: overrides the preset.
        vlm_kwargs: ``load_vlm`` arguments when ``vlm`` is a name.
        progress: progress bars.
    """

    name = "offline TD3"
    config_file = CONFIG_FILE
    weights_file = MODEL_FILE

    def __init__(
        self,
        env_id_or_domain: str,
        vlm: Any = "mini",
        preset: str = "small",
        bc: bool = False,
        config: TD3Config | None = None,
        vlm_kwargs: dict[str, Any] | None = None,
        progress: bool = True,
    ) -> None:
        chosen = choose(PRESETS, preset, "TD3")
        super().__init__(env_id_or_domain, vlm, vlm_kwargs, progress)
        self.config = config or chosen
        if bc and self.config.bc_alpha is None:
            self.config = replace(self.config, bc_alpha=2.5)
        self.model: TD3BC | None = None

    def _build(self, image_size: int, action_space: gym.spaces.Box) -> TD3BC:
        c = self.config
        obs_space = gym.spaces.Box(0, 255, (3 * c.frames, image_size, image_size), np.uint8)
        model = TD3BC(
            "CnnPolicy",
            _Spaces(obs_space, action_space),
            learning_rate=c.lr,
            batch_size=c.batch_size,
            gamma=c.gamma,
            tau=c.tau,
            policy_delay=c.policy_delay,
            learning_starts=0,
            # The dataset-backed buffer replaces SB3's; a 1M-slot default of 64x64 frame
            # stacks would ask numpy for 34 GiB before it is replaced.
            buffer_size=1,
            seed=c.seed,
            policy_kwargs={
                "features_extractor_class": DrQEncoder,
                "features_extractor_kwargs": {"features_dim": c.features_dim, "pad": c.pad},
                "net_arch": list(c.net_arch),
            },
            device="cpu",
        )
        model.bc_alpha = c.bc_alpha
        return model

    def learn(
        self,
        dataset: str | Path | OfflineDataset,
        prompt: str | np.ndarray,
        total_steps: int | None = None,
        log_dir: str | Path | None = None,
    ) -> OfflineTD3:
        """Fill the buffer from ``dataset`` (rewards for ``prompt``) and train."""
        from stable_baselines3.common.logger import configure

        from founder_gym.vlm.embed import embed_dataset

        data = self._open_dataset(dataset)
        if data.discrete:
            raise DatasetError(
                f"{data.root}: TD3 needs continuous actions, the dataset's are discrete"
            )
        e = self._embed_prompt(prompt)
        embed_dataset(data.root, self.vlm, progress=self.progress)
        rewards = vlm_rewards(data.root, self.vlm.identity, e)
        self.model = self._build(data.image_size, data.action_space)
        self.model.replay_buffer = DatasetReplayBuffer(
            data,
            rewards,
            self.model.observation_space,
            data.action_space,
            self.config.frames,
            seed=self.config.seed,
        )
        self.model.set_logger(
            configure(str(log_dir) if log_dir else None, ["tensorboard"] if log_dir else [])
        )
        self.model._current_progress_remaining = 1.0
        steps = total_steps or self.config.steps
        chunk = self.config.train_chunk
        choice = resolve_precision(self.config.precision, self.model.device)
        line = describe(choice.describe(), self.model.device, str(self.config.batch_size))
        announce("offline TD3", line)
        for done in trange(0, steps, chunk, desc="offline TD3", disable=not self.progress):
            with autocast(choice, self.model.device):
                self.model.train(
                    gradient_steps=min(chunk, steps - done), batch_size=self.config.batch_size
                )
        self.meta = {
            "domain": self.domain,
            **self._prompt_record(prompt),
            "vlm": self.vlm.identity,
            "image_size": data.image_size,
            "action_space": {
                "low": data.action_space.low.tolist(),
                "high": data.action_space.high.tolist(),
            },
            "config": asdict(self.config),
            "steps": steps,
        }
        return self

    def predict(
        self,
        observation: Any,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """SB3's ``predict``; ``state`` is the ``(N, 3K, S, S)`` frame stack. The policy acts
        toward the prompt it was trained for and warns, once per prompt, when the
        observation tells another."""
        if self.model is None:
            raise RuntimeError("no policy yet: call learn(...) or OfflineTD3.load(...)")
        state, single = push_frames(observation, state, episode_start, self.config.frames)
        self._check_observation_prompt(observation, 1 if single else len(state))
        action, _ = self.model.predict(state, deterministic=deterministic)
        return (action[0] if single else action), state

    def save(self, path: str | Path) -> Path:
        """``path/td3.zip`` (a normal SB3 zip) and ``path/td3.json``."""
        if self.model is None:
            raise RuntimeError("nothing to save: no policy learned yet")
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        buffer, self.model.replay_buffer = self.model.replay_buffer, None
        try:
            self.model.save(path / MODEL_FILE)
        finally:
            self.model.replay_buffer = buffer
        self._write_record(path)
        return path

    @classmethod
    def load(cls, path: str | Path, env: str | None = None, progress: bool = True) -> OfflineTD3:
        """Rebuild from ``td3.json`` and load the zip's ``policy.pth`` weights only.

        Raises:
            FileNotFoundError: not a saved offline TD3.
            ValueError: ``env`` of another domain.
        """
        path = Path(path)
        meta = cls._read_record(path, env, ("domain", "image_size", "action_space"))
        config = config_from_dict(TD3Config, meta.get("config"), path / CONFIG_FILE)
        agent = cls(meta["domain"], preset="small", config=config, progress=progress)
        space = gym.spaces.Box(
            np.array(meta["action_space"]["low"], np.float32),
            np.array(meta["action_space"]["high"], np.float32),
        )
        agent.model = agent._build(int(meta["image_size"]), space)
        load_weights(
            agent.model.policy, sb3_policy_weights(path / MODEL_FILE), str(path / MODEL_FILE)
        )
        agent.model.policy.set_training_mode(False)
        agent.meta = meta
        return agent
