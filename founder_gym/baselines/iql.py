"""Offline IQL on VLM clip embeddings with the prompt-probability reward (MineCLIP-IQL).

The paper's Minecraft oracle baseline with this package's VLM, on every domain:
observations are the VLM's embedding of the clip of the last ``F`` frames (the dataset's
cached embeddings, :mod:`founder_gym.vlm.embed`), the reward of arriving at a step is
``max(P_G - 1 / N_T, 0)`` (:mod:`founder_gym.baselines.prompt_reward`) and the policy is
learned with Implicit Q-Learning (Kostrikov et al. 2021):

- ``V(s)`` regresses ``min_i Q_target_i(s, a)`` with the expectile loss
  ``|tau - 1(u < 0)| u^2``;
- twin ``Q_i(s, a)`` regress ``r + gamma (1 - done) V(s')``, with Polyak-averaged targets;
- the policy maximises ``exp(beta (Q_target(s, a) - V(s)))``-weighted log-likelihood of
  the dataset's actions (advantage-weighted regression, the weights clipped).

``predict`` keeps the last ``F`` frames of each env in ``state`` (the first frame repeated
at an episode's start, as the dataset's embeddings do) and embeds the clip with the VLM.
An agent folder holds ``iql.json`` and ``iql.safetensors`` (weights only, nothing pickled).
"""

from __future__ import annotations

import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from minari.serialization import deserialize_space, serialize_space

from founder_gym.agents.vlm_record import vlm_record
from founder_gym.baselines import prompt_reward
from founder_gym.baselines.iql_data import Transitions, build_transitions
from founder_gym.baselines.iql_networks import ActionCodec, IQLNetworks
from founder_gym.baselines.prompted import PromptedBaseline, check_prompt_type
from founder_gym.common.checkpoint_io import (
    config_from_dict,
    load_weights,
    read_weights,
)
from founder_gym.common.errors import CheckpointError
from founder_gym.common.presets import choose
from founder_gym.common.training_loop import LoopSettings, TrainingLoop, gradient_step
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.storage import DatasetError

CONFIG_FILE = "iql.json"
WEIGHTS_FILE = "iql.safetensors"
META_KEYS = (
    "domain",
    "prompt",
    "prompt_id",
    "vlm",
    "frames",
    "image_size",
    "action_space",
    "config",
)


@dataclass(frozen=True)
class IQLConfig:
    """Offline IQL settings.

    Attributes:
        steps: gradient steps.
        batch_size: transitions per step.
        lr: Adam's learning rate (critics, value and policy alike).
        gamma: discount.
        expectile: ``tau`` of the value's expectile loss (0.5 is the mean). The reward is
            sparse (zero wherever the prompt is not the likeliest), as in AntMaze, so the
            default is IQL's AntMaze 0.9 (its locomotion tasks use 0.7).
        beta: inverse temperature of the advantage weights (IQL's AntMaze 10; 3 for
            locomotion).
        max_weight: the advantage weights are clipped at this.
        target_tau: Polyak rate of the target critics.
        hidden: hidden layers of every network.
        log_std_min, log_std_max: range of the Gaussian policy's log standard deviation.
        logit_scale: inverse temperature of the prompt softmax on cosine similarities
            (CLIP's 100).
        video_negatives: dataset clips a video prompt is compared with.
        min_obs_std: floor of the observation normalisation's standard deviation.
        grad_clip: global gradient norm clip (``None``: none).
        log_every: steps between logged scalars.
        seed: seed of the networks, the batches and the policy's samples.
    """

    steps: int = 50_000
    batch_size: int = 256
    lr: float = 3e-4
    gamma: float = 0.99
    expectile: float = 0.9
    beta: float = 10.0
    max_weight: float = 100.0
    target_tau: float = 0.005
    hidden: tuple[int, ...] = (256, 256)
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    logit_scale: float = 100.0
    video_negatives: int = 15
    min_obs_std: float = 1e-3
    grad_clip: float | None = None
    log_every: int = 100
    seed: int = 0

    def __post_init__(self) -> None:
        for name in (
            "steps",
            "batch_size",
            "lr",
            "beta",
            "max_weight",
            "logit_scale",
            "video_negatives",
            "min_obs_std",
            "log_every",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"IQLConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("expectile", "target_tau"):
            if not 0 < getattr(self, name) < 1:
                raise ValueError(f"IQLConfig.{name} must be in (0, 1), got {getattr(self, name)!r}")
        if not 0 <= self.gamma < 1:
            raise ValueError(f"IQLConfig.gamma must be in [0, 1), got {self.gamma!r}")
        if not self.hidden or any(h <= 0 for h in self.hidden):
            raise ValueError(f"IQLConfig.hidden must be positive widths, got {self.hidden!r}")
        if self.log_std_min >= self.log_std_max:
            raise ValueError(
                f"IQLConfig.log_std_min must be < log_std_max, got "
                f"{self.log_std_min!r} >= {self.log_std_max!r}"
            )
        if self.grad_clip is not None and self.grad_clip <= 0:
            raise ValueError(f"IQLConfig.grad_clip must be > 0 or None, got {self.grad_clip!r}")


# The tiny preset trains for few steps: big batches, faster targets and a shorter horizon
# let the values settle within them (the small and paper presets keep IQL's own settings).
PRESETS: dict[str, IQLConfig] = {
    "tiny": IQLConfig(
        steps=800,
        batch_size=512,
        hidden=(128, 128),
        lr=1e-3,
        gamma=0.95,
        target_tau=0.02,
        log_every=50,
    ),
    "small": IQLConfig(),
    "paper": IQLConfig(steps=1_000_000),
}


def preset(name: str, **overrides: Any) -> IQLConfig:
    """The offline IQL config of preset ``name`` with fields replaced (raises ValueError)."""
    return choose(PRESETS, name, "IQL", **overrides)


class OfflineIQL(PromptedBaseline):
    """IQL trained offline on a dataset's clip embeddings for one prompt (``predict`` as SB3's).

    Args:
        env_id_or_domain: the task family (its action space comes from the dataset).
        vlm: VLM name or object (rewards, prompt embedding and the clips at ``predict``).
        preset: ``tiny``, ``small`` or ``paper``.
        config: overrides the preset.
        vlm_kwargs: ``load_vlm`` arguments when ``vlm`` is a name.
        device: torch device of the networks.
        progress: progress bars.
    """

    name = "offline IQL"
    config_file = CONFIG_FILE
    weights_file = WEIGHTS_FILE

    def __init__(
        self,
        env_id_or_domain: str,
        vlm: Any = "mini",
        preset: str = "small",
        config: IQLConfig | None = None,
        vlm_kwargs: dict[str, Any] | None = None,
        device: str = "cpu",
        progress: bool = True,
    ) -> None:
        chosen = choose(PRESETS, preset, "IQL")
        super().__init__(env_id_or_domain, vlm, vlm_kwargs, progress)
        self.config = config or chosen
        self.device = torch.device(device)
        self.nets: IQLNetworks | None = None
        self._generator = torch.Generator(device=self.device).manual_seed(self.config.seed)

    def _prompt_embeddings(
        self, prompt: str | np.ndarray, negatives: list[str] | None, clips: list[torch.Tensor]
    ) -> tuple[torch.Tensor, torch.Tensor, list[str] | int]:
        """The prompt's ``(1, D)`` embedding, the negatives' ``(M, D)`` and what they were."""
        e = self._embed_prompt(prompt)
        if isinstance(prompt, str):
            chosen = (
                list(negatives)
                if negatives is not None
                else prompt_reward.default_negatives(self.domain, prompt)
            )
        elif negatives is None:
            count = self.config.video_negatives
            sampled = prompt_reward.sample_clips(clips, count, self.config.seed)
            return e, sampled, len(sampled)
        else:
            chosen = list(negatives)
        if not chosen:
            raise ValueError(
                f"no negative prompts for {prompt if isinstance(prompt, str) else '<video>'!r}: "
                f"domain {self.domain!r} has no other task prompt; pass negatives=[...]"
            )
        return e, self.vlm.embed_text(chosen), chosen

    def learn(
        self,
        dataset: str | Path | OfflineDataset,
        prompt: str | np.ndarray,
        total_steps: int | None = None,
        log_dir: str | Path | None = None,
        negatives: list[str] | None = None,
        resume: bool = False,
    ) -> OfflineIQL:
        """Embed the dataset (cached), reward it for ``prompt`` and train.

        Args:
            dataset: the offline dataset (directory or opened).
            prompt: text, or a uint8 ``(F, H, W, 3)`` video.
            total_steps: gradient steps (default: the config's).
            log_dir: the training folder (``tb/``, ``metrics.jsonl``, ``checkpoint/``);
                default a temporary one.
            negatives: the other prompts of the softmax (default: the domain's other task
                prompts for text, dataset clips for a video).
            resume: continue the checkpoint in ``log_dir``.

        Raises:
            DatasetError: a dataset of another domain.
            TypeError: a prompt that is neither text nor a video.
            ValueError: no negative prompt.
        """
        from founder_gym.vlm.embed import embed_dataset, load_embeddings

        data = self._open_dataset(dataset)
        check_prompt_type(prompt)
        codec = ActionCodec.of(data.action_space)
        embed_dataset(data.root, self.vlm, progress=self.progress)
        clips = load_embeddings(data.root, self.vlm.identity)
        e, negative_embeddings, chosen = self._prompt_embeddings(prompt, negatives, clips)
        rewards = prompt_reward.episode_rewards(
            clips, e, negative_embeddings, self.config.logit_scale
        )
        transitions = build_transitions(data, clips, rewards, codec)
        if len(transitions) == 0:
            raise DatasetError(f"{data.root}: no transitions to learn from")
        steps = total_steps or self.config.steps
        self._train(transitions, codec, steps, log_dir, resume)
        self.meta = {
            "domain": self.domain,
            **self._prompt_record(prompt),
            "negatives": chosen,
            "vlm": vlm_record(self.vlm, self._vlm_spec, self._vlm_kwargs, self.vlm.identity),
            "frames": int(self.vlm.frames_per_clip),
            "image_size": data.image_size,
            "action_space": serialize_space(data.action_space),
            "config": asdict(self.config),
            "steps": steps,
            "mean_reward": float(transitions.rewards.mean()),
        }
        return self

    def _train(
        self,
        transitions: Transitions,
        codec: ActionCodec,
        steps: int,
        log_dir: str | Path | None,
        resume: bool,
    ) -> None:
        c = self.config
        if resume and log_dir is None:
            raise ValueError("resume=True needs the log_dir of the run to continue")
        torch.manual_seed(c.seed)
        nets = IQLNetworks(
            transitions.embeddings.shape[1], codec, c.hidden, (c.log_std_min, c.log_std_max)
        ).to(self.device)
        nets.set_normalisation(transitions.embeddings.to(self.device), c.min_obs_std)
        trainable = [p for p in nets.parameters() if p.requires_grad]
        optimizer = torch.optim.Adam(trainable, lr=c.lr)
        settings = LoopSettings(
            steps=steps,
            log_every=min(c.log_every, steps),
            checkpoint_every=steps,
            desc="offline IQL",
            tag="iql",
            postfix=("q_loss", "v_loss", "policy_loss"),
        )

        def step_fn(step: int) -> dict[str, torch.Tensor]:
            batch = transitions.batch(c.batch_size, c.seed, step, self.device)
            metrics = self._losses(nets, batch)
            gradient_step(metrics["total"], trainable, optimizer, c.grad_clip, "offline IQL", step)
            nets.update_targets(c.target_tau)
            return {k: v.detach() for k, v in metrics.items()}

        with tempfile.TemporaryDirectory(prefix="iql-") as tmp:
            out = Path(log_dir) if log_dir is not None else Path(tmp)
            loop = TrainingLoop(out, nets, optimizer, settings, progress=self.progress)
            if resume:
                loop.restore()
            else:
                loop.fresh()
            loop.run(step_fn)
        nets.eval()
        self.nets = nets

    def _losses(self, nets: IQLNetworks, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """IQL's three losses on one batch (``B`` transitions) and their diagnostics."""
        c = self.config
        obs, next_obs = nets.normalise(batch["obs"]), nets.normalise(batch["next_obs"])
        action = nets.codec.critic_input(batch["action"])
        b = len(obs)
        with torch.no_grad():
            q_target = nets.q(obs, action, target=True).min(0).values  # (B,)
        values = nets.value(torch.cat([obs, next_obs]))[:, 0]  # one pass: V(s), V(s')
        v, next_v = values[:b], values[b:].detach()
        backup = batch["reward"] + c.gamma * (1.0 - batch["done"]) * next_v
        u = q_target - v
        v_loss = (torch.abs(c.expectile - (u < 0).float()) * u.square()).mean()
        q = nets.q(obs, action)  # (2, B)
        q_loss = F.mse_loss(q[0], backup) + F.mse_loss(q[1], backup)
        advantage = (q_target - v.detach()).detach()
        weight = torch.exp(c.beta * advantage).clamp(max=c.max_weight)
        policy_loss = -(weight * nets.policy.log_prob(obs, batch["action"])).mean()
        return {
            "total": v_loss + q_loss + policy_loss,
            "v_loss": v_loss,
            "q_loss": q_loss,
            "policy_loss": policy_loss,
            "q": q.mean(),
            "v": v.mean(),
            "advantage": advantage.mean(),
            "weight": weight.mean(),
            "reward": batch["reward"].mean(),
        }

    def predict(
        self,
        observation: Any,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """SB3's ``predict``; ``state`` is the uint8 ``(N, F, H, W, 3)`` clip of the last
        ``F`` frames. The policy acts toward the prompt it was trained for and warns, once
        per prompt, when the observation tells another.

        Raises:
            RuntimeError: nothing learned or loaded.
            ValueError: images of another size than the dataset's.
        """
        if self.nets is None:
            raise RuntimeError("no policy yet: call learn(...) or OfflineIQL.load(...)")
        image = observation["image"] if isinstance(observation, dict) else observation
        image = np.asarray(image)
        single = image.ndim == 3
        frames = image[None] if single else image
        size = int(self.meta["image_size"])
        if frames.ndim != 4 or frames.shape[1:] != (size, size, 3):
            raise ValueError(
                f"IQL agent trained on {size}x{size} RGB images, got observations of shape "
                f"{image.shape}"
            )
        self._check_observation_prompt(observation, len(frames))
        k = int(self.meta["frames"])
        start = (
            np.ones(len(frames), bool)
            if state is None or episode_start is None
            else np.atleast_1d(np.asarray(episode_start, bool))
        )
        if state is None:
            state = np.repeat(frames[:, None], k, axis=1)
        state = np.concatenate([state[:, 1:], frames[:, None]], axis=1)
        state[start] = np.repeat(frames[start][:, None], k, axis=1)
        clip = self.vlm.embed_video(state.astype(np.uint8), progress=False).to(self.device)
        with torch.no_grad():
            chosen = self.nets.policy.act(self.nets.normalise(clip), deterministic, self._generator)
        action = self.nets.codec.to_env(chosen)
        return (action[0] if single else action), state

    def save(self, path: str | Path) -> Path:
        """``path/iql.safetensors`` (every network and the normalisation) and ``path/iql.json``."""
        if self.nets is None:
            raise RuntimeError("nothing to save: no policy learned yet")
        return self._save_module(path, self.nets)

    @classmethod
    def load(
        cls,
        path: str | Path,
        env: str | None = None,
        vlm: Any = None,
        device: str = "cpu",
        progress: bool = True,
    ) -> OfflineIQL:
        """Rebuild from ``iql.json`` and the safetensors weights.

        Args:
            path: a folder written by :meth:`save`.
            env: an env id or domain the agent must belong to (checked).
            vlm: the VLM (name or object) instead of the recorded one; its identity must match.

        Raises:
            FileNotFoundError: not a saved offline IQL.
            CheckpointError: a record or weights written for another model.
            ValueError: ``env`` of another domain, or another VLM.
        """
        path = Path(path)
        meta = cls._read_record(path, env, META_KEYS)
        config = config_from_dict(IQLConfig, meta["config"], path / CONFIG_FILE)
        record = meta["vlm"]
        kwargs = {k: v for k, v in record.items() if k not in ("name", "identity")}
        agent = cls(
            meta["domain"],
            vlm=vlm if vlm is not None else record["name"],
            vlm_kwargs=kwargs if vlm is None else None,
            config=config,
            device=device,
            progress=progress,
        )
        agent._identity = record["identity"]
        if vlm is not None and not isinstance(vlm, str) and vlm.identity != record["identity"]:
            raise ValueError(
                f"{path}: IQL agent trained on VLM {record['identity']!r}, the given VLM is "
                f"{vlm.identity!r}"
            )
        codec = ActionCodec.of(deserialize_space(meta["action_space"]))
        weights = path / WEIGHTS_FILE
        tensors = read_weights(weights)
        if "obs_mean" not in tensors:
            raise CheckpointError(f"{weights}: key 'obs_mean' is missing; not an IQL agent")
        nets = IQLNetworks(
            int(tensors["obs_mean"].shape[0]),
            codec,
            config.hidden,
            (config.log_std_min, config.log_std_max),
        )
        load_weights(nets, tensors, str(weights))
        agent.nets = nets.to(agent.device).eval()
        agent.meta = meta
        return agent
