"""HILP as the paper's zero-shot model-free baseline: one pretraining per dataset, then a
task latent per prompt.

:class:`HILP` pretrains (:mod:`founder_gym.baselines.hilp_pretrain`) the Hilbert
representation ``phi`` and the latent policy ``pi(a | s, z)`` on the reward-free dataset
once, in a folder keyed by the dataset (reused, or resumed, by every later prompt). For a
prompt it labels dataset transitions with TD3's VLM reward (:func:`vlm_rewards`: the cosine
of the prompt's embedding and the clip ending at each step), infers the task latent
zero-shot by least squares, ``z* = argmin_z E[(r - phi(s')^T z)^2]`` (``phi(s') - phi(s)``
with ``feature_type="diff"``; a ridge with ``HILPConfig.inference_ridge``), scaled onto the
sphere, and acts with ``pi(a | s, z*)``.

An agent folder holds ``hilp.json`` (prompt, latent, config, pretraining it came from) and
``hilp.safetensors`` (the pretrained networks), so it loads without its pretraining folder.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from founder_gym.baselines.frame_stack import push_frames
from founder_gym.baselines.hilp_nets import PRESETS, HILPConfig, HILPNetworks, to_sphere
from founder_gym.baselines.hilp_pretrain import default_pretrain_dir, pretrain, reward_features
from founder_gym.baselines.hilp_sampler import TransitionSampler
from founder_gym.baselines.prompted import PromptedBaseline
from founder_gym.baselines.td3 import vlm_rewards
from founder_gym.common.checkpoint_io import config_from_dict, load_weights
from founder_gym.common.presets import choose
from founder_gym.data.dataset import OfflineDataset

CONFIG_FILE = "hilp.json"
WEIGHTS_FILE = "hilp.safetensors"
# Transitions encoded at once when inferring the task latent.
ENCODE_CHUNK = 256


def ridge_solution(phi: torch.Tensor, r: torch.Tensor, ridge: float) -> torch.Tensor:
    """``z`` ``(d,)`` minimising ``mean((r - phi z)^2) + ridge * lambda_max * ||z||^2`` for
    features ``phi`` ``(N, d)`` and rewards ``r`` ``(N,)``, where ``lambda_max`` is the
    largest eigenvalue of ``phi^T phi / N`` (``ridge`` 0: least squares)."""
    if ridge == 0:
        return torch.linalg.lstsq(phi, r[:, None]).solution[:, 0]
    moment = phi.T @ phi / len(phi)
    damping = ridge * torch.linalg.eigvalsh(moment)[-1].clamp_min(1e-12)
    eye = torch.eye(len(moment), dtype=moment.dtype)
    return torch.linalg.solve(moment + damping * eye, phi.T @ r / len(phi))


class HILP(PromptedBaseline):
    """HILP pretrained on a dataset, steered to one prompt, with the ``predict`` signature.

    Args:
        env_id_or_domain: the task family (never stepped in training).
        vlm: VLM name or object (rewards and prompt embedding).
        preset: ``tiny``, ``small`` or ``paper``.
        config: overrides the preset.
        pretrain_dir: the pretraining folder (default ``runs/hilp/<dataset name>``).
        vlm_kwargs: the VLM's arguments when ``vlm`` is a name.
        progress: tqdm bars.
    """

    name = "HILP"
    config_file = CONFIG_FILE
    weights_file = WEIGHTS_FILE

    def __init__(
        self,
        env_id_or_domain: str,
        vlm: Any = "mini",
        preset: str = "small",
        config: HILPConfig | None = None,
        pretrain_dir: str | Path | None = None,
        vlm_kwargs: dict[str, Any] | None = None,
        progress: bool = True,
    ) -> None:
        chosen = choose(PRESETS, preset, "HILP")
        super().__init__(env_id_or_domain, vlm, vlm_kwargs, progress)
        self.config = config or chosen
        self.pretrain_dir = Path(pretrain_dir) if pretrain_dir is not None else None
        self.nets: HILPNetworks | None = None
        self.z: torch.Tensor | None = None

    def learn(
        self,
        dataset: str | Path | OfflineDataset,
        prompt: str | np.ndarray,
        total_steps: int | None = None,
        log_dir: str | Path | None = None,
    ) -> HILP:
        """Pretrain on ``dataset`` (skipped when its pretraining folder is done), then infer
        the latent of ``prompt``. ``total_steps``: pretraining gradient steps (default the
        config's); ``log_dir``: TensorBoard of the latent inference (the pretraining logs to
        its folder's ``tb/``).

        Raises:
            DatasetError: another domain, discrete actions, or a pretraining folder of
                another dataset.
            TypeError: a prompt that is neither text nor a video.
        """
        from founder_gym.vlm.embed import embed_dataset

        data = self._open_dataset(dataset)
        embedding = self._embed_prompt(prompt)
        run = self.pretrain_dir or default_pretrain_dir(data.root)
        self.nets, trained = pretrain(data, self.config, run, total_steps, self.progress)
        embed_dataset(data.root, self.vlm, progress=self.progress)
        rewards = vlm_rewards(data.root, self.vlm.identity, embedding)
        self.z, fit = self.infer_latent(data, rewards)
        if log_dir is not None:
            from torch.utils.tensorboard import SummaryWriter

            with SummaryWriter(str(log_dir)) as writer:
                writer.add_scalar("inference/r2", fit, trained)
                writer.add_histogram("inference/z", self.z, trained)
        self.meta = {
            "domain": self.domain,
            **self._prompt_record(prompt),
            "vlm": self.vlm.identity,
            "image_size": data.image_size,
            "action_dim": data.action_dim,
            "config": asdict(self.config),
            "steps": trained,
            "pretrain_dir": str(run),
            "dataset": str(data.root),
            "z": self.z.tolist(),
            "fit_r2": fit,
        }
        return self

    @torch.no_grad()
    def infer_latent(
        self, data: OfflineDataset, rewards: list[np.ndarray]
    ) -> tuple[torch.Tensor, float]:
        """The task latent ``(d,)`` of per-episode rewards ``(N + 1,)`` (entry ``t`` rewards
        arriving at step ``t``) by (ridge) least squares over ``inference_samples`` transitions, and
        the fit's R^2 (the share of the rewards' variance the linear reward explains)."""
        if self.nets is None:
            raise RuntimeError("no pretrained HILP yet: call learn(...) or HILP.load(...)")
        c = self.config
        sampler = TransitionSampler(data, c.frames, c.discount, 0.0, seed=c.seed)
        episodes, steps = sampler.locate(c.inference_samples)
        features, targets = [], []
        for i in range(0, len(episodes), ENCODE_CHUNK):
            e, t = episodes[i : i + ENCODE_CHUNK], steps[i : i + ENCODE_CHUNK]
            h = self.nets.hilbert.encode(sampler.stacks(e, t))
            h_next = self.nets.hilbert.encode(sampler.stacks(e, t + 1))
            features.append(reward_features(self.nets, h, h_next, c.feature_type))
            targets.append(
                torch.tensor([rewards[int(a)][int(b) + 1] for a, b in zip(e, t, strict=True)])
            )
        phi, r = torch.cat(features).double(), torch.cat(targets).double()
        z = ridge_solution(phi, r, c.inference_ridge)
        residual = (r - phi @ z).pow(2).mean() / r.var().clamp_min(1e-12)
        return to_sphere(z.float()), float(1.0 - residual)

    def predict(
        self,
        observation: Any,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """SB3's ``predict``; ``state`` is the uint8 ``(N, 3K, S, S)`` frame stack. The policy
        acts toward the prompt whose latent it inferred and warns, once per prompt, when the
        observation tells another. Actions are the actor's mean either way."""
        if self.nets is None or self.z is None:
            raise RuntimeError("no policy yet: call learn(...) or HILP.load(...)")
        state, single = push_frames(observation, state, episode_start, self.config.frames)
        self._check_observation_prompt(observation, 1 if single else len(state))
        with torch.no_grad():
            h = self.nets.hilbert.encode(torch.from_numpy(np.ascontiguousarray(state)))
            x = self.nets.policy_input(h)
            action = self.nets.actor(x, self.z.expand(len(h), -1)).numpy()
        return (action[0] if single else action), state

    def save(self, path: str | Path) -> Path:
        """``path/hilp.safetensors`` and ``path/hilp.json``."""
        if self.nets is None or self.z is None:
            raise RuntimeError("nothing to save: no HILP learned yet")
        return self._save_module(path, self.nets)

    @classmethod
    def load(cls, path: str | Path, env: str | None = None, progress: bool = True) -> HILP:
        """Rebuild from ``hilp.json`` and ``hilp.safetensors``.

        Raises:
            FileNotFoundError: not a saved HILP agent.
            ValueError: ``env`` of another domain.
            CheckpointError: weights written for other sizes.
        """
        path = Path(path)
        meta = cls._read_record(path, env, ("domain", "config", "image_size", "action_dim", "z"))
        config = config_from_dict(HILPConfig, meta["config"], path / CONFIG_FILE)
        agent = cls(meta["domain"], config=config, progress=progress)
        agent.nets = HILPNetworks(config, int(meta["image_size"]), int(meta["action_dim"]))
        load_weights(agent.nets, path / WEIGHTS_FILE)
        agent.nets.eval()
        agent.z = torch.tensor(meta["z"], dtype=torch.float32)
        agent.meta = meta
        return agent

    def __repr__(self) -> str:
        prompt = self.meta.get("prompt", "no prompt yet")
        return f"HILP({self.domain!r}, prompt={prompt!r}, steps={self.meta.get('steps')})"
