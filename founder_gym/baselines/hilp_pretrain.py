"""HILP's reward-free pretraining: the Hilbert representation and the latent policy.

One step (:func:`update`) trains, on one batch of :class:`HILPBatch`:

1. the Hilbert heads (and the encoder) by IQL's expectile regression of the goal-conditioned
   value ``V(s, g) = -||phi(s) - phi(g)||`` toward ``r + gamma V_target(s', g)`` with reward
   -1 (0 and no bootstrap at the goal), so ``||phi(s) - phi(g)||`` learns temporal distance;
2. the successor features ``F(s, a, z)`` by TD on the intrinsic reward features ``phi(s')``
   (or ``phi(s') - phi(s)``, ``intrinsic_reward``), for ``z`` uniform on the sphere or set
   by batch states, on the
   encoder's features detached: only the Hilbert loss shapes the encoder (HILP's code lets
   the successor loss train it too, which saturated the tanh features and collapsed ``phi``
   on the toy task);
3. the actor by DDPG on ``Q(s, pi(s, z), z) = F^T z`` (TD3+BC's loss when ``bc_alpha``), or
   by advantage-weighted regression onto the dataset's actions (``actor_loss="awr"``);
   2 and 3 take ``policy_updates`` steps per Hilbert step on the batch's encoded frames.

A pretraining lives in its own folder, reused by every prompt of the dataset::

    DIR/config.json    the HILP config, the dataset and its digest
    DIR/checkpoint/    weights, optimiser, RNG and step (resumable)
    DIR/tb/            TensorBoard
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from tqdm import tqdm

from founder_gym.baselines.hilp_nets import HILPConfig, HILPNetworks, sample_sphere, to_sphere
from founder_gym.baselines.hilp_sampler import HILPBatch, TransitionSampler
from founder_gym.common.checkpoint_io import config_from_dict
from founder_gym.common.distributed import announce, describe
from founder_gym.common.errors import CheckpointError
from founder_gym.common.precision import autocast
from founder_gym.common.precision import resolve as resolve_precision
from founder_gym.common.training_state import (
    CHECKPOINT_DIR,
    load_training_state,
    read_run_config,
    write_checkpoint,
    write_run_config,
)
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.storage import DatasetError

RUNS_ROOT = Path("runs") / "hilp"
# Fields that may change between a pretraining and its resumption (they do not change what
# is trained): the step budget, the checkpoint and log cadence, inference and precision.
RESUMABLE_FIELDS = (
    "steps",
    "checkpoint_every",
    "log_every",
    "inference_samples",
    "inference_ridge",
    "precision",
)
# An agent of another seed reuses the pretraining (as FOUNDER's agents share theirs): its seed
# seeds its task-latent inference, and the pretraining keeps the seed it was started with.
SHARED_FIELDS = ("seed",)


def dataset_digest(data: OfflineDataset) -> str:
    """A SHA-256 that changes when the dataset's domain, image size or any episode file does."""
    h = hashlib.sha256(f"{data.domain}:{data.image_size}:{len(data)}".encode())
    for i in range(len(data)):
        h.update(data.episode_fingerprint(i).encode())
    return h.hexdigest()


def default_pretrain_dir(dataset_root: str | Path) -> Path:
    """``runs/hilp/<dataset folder name>``."""
    return RUNS_ROOT / Path(dataset_root).resolve().name


def reward_features(
    nets: HILPNetworks, h: torch.Tensor, h_next: torch.Tensor, feature_type: str
) -> torch.Tensor:
    """``(B, d)``: ``phi(s')`` (``state``) or ``phi(s') - phi(s)`` (``diff``) of features
    ``h``, ``h_next`` ``(B, F)``."""
    phi_next = nets.hilbert.phi(h_next)
    return phi_next if feature_type == "state" else phi_next - nets.hilbert.phi(h)


def _hilbert_loss(
    nets: HILPNetworks, h: torch.Tensor, h_next: torch.Tensor, h_goal: torch.Tensor, batch, c
) -> tuple[torch.Tensor, dict[str, float]]:
    hb = nets.hilbert
    reached = batch.at_goal.float()
    reward, mask = reached - 1.0, 1.0 - reached
    next_v = hb.values(h_next, h_goal, target=True)  # (2, B)
    q = reward + c.discount * mask * next_v.min(0).values
    adv = q - hb.values(h, h_goal, target=True).mean(0)
    q_each = reward + c.discount * mask * next_v
    v = hb.values(h, h_goal)
    weight = torch.where(adv >= 0, c.expectile, 1.0 - c.expectile)
    loss = (weight * (q_each - v).pow(2)).mean(1).sum()
    return loss, {"hilbert/value_loss": loss.item(), "hilbert/v_mean": v.mean().item()}


def _latents(nets: HILPNetworks, features: torch.Tensor, c: HILPConfig) -> torch.Tensor:
    """``(B, d)``: uniform on the sphere, a ``mix_ratio`` share replaced by the latents that
    regress the reward ``phi(s)^T w`` of one batch state, ``Sigma^-1 phi``."""
    n = len(features)
    z = sample_sphere(n, c.latent_dim).to(features)
    chosen = torch.rand(n) < c.mix_ratio
    if chosen.any():
        # in float32 even under bf16 autocast: linalg.pinv takes no bfloat16
        with torch.autocast(features.device.type, enabled=False):
            f = features.float()
            cov = f.T @ f / n
            picked = f[torch.randperm(n)[chosen]]
            z[chosen] = to_sphere(picked @ torch.linalg.pinv(cov)).to(z)
    return z


def _policy_step(
    nets: HILPNetworks,
    optimizer: torch.optim.Optimizer,
    h: torch.Tensor,
    h_next: torch.Tensor,
    batch: HILPBatch,
    c: HILPConfig,
) -> dict[str, float]:
    """One successor-feature and actor step on encoded features ``h``, ``h_next``
    ``(B, F)`` (detached) with fresh latents ``z`` ``(B, d)``."""
    with torch.no_grad():
        features = reward_features(nets, h, h_next, c.intrinsic_reward).float()
        z = _latents(nets, features, c)
        noise = (torch.randn_like(batch.action) * c.policy_noise).clamp(-c.noise_clip, c.noise_clip)
        x, x_next = nets.policy_input(h), nets.policy_input(h_next)
        next_action = (nets.actor(x_next, z) + noise).clamp(-1.0, 1.0)
        f1, f2 = nets.target_sf(x_next, z, next_action)
        q1, q2 = (f1 * z).sum(-1), (f2 * z).sum(-1)
        next_f = torch.where((q1 < q2)[:, None], f1, f2)
        discount = c.discount * (1.0 - batch.terminal.float())
        target_q = ((features + discount[:, None] * next_f) * z).sum(-1)
    f1, f2 = nets.sf(x, z, batch.action)
    sf_loss = F.mse_loss((f1 * z).sum(-1), target_q) + F.mse_loss((f2 * z).sum(-1), target_q)
    action = nets.actor(x, z)
    a1, a2 = nets.sf(x, z, action)
    q = torch.minimum((a1 * z).sum(-1), (a2 * z).sum(-1))
    if c.actor_loss == "awr":
        with torch.no_grad():
            d1, d2 = nets.sf(x, z, batch.action)
            adv = torch.minimum((d1 * z).sum(-1), (d2 * z).sum(-1)) - q
            weight = torch.exp(c.awr_temperature * adv / adv.std().clamp_min(1e-6))
            weight = weight.clamp_max(c.awr_max_weight)
        actor_loss = (weight * (action - batch.action).pow(2).sum(-1)).mean()
    elif c.bc_alpha is None:
        actor_loss = -q.mean()
    else:
        scale = c.bc_alpha / q.abs().mean().detach().clamp_min(1e-6)
        actor_loss = -scale * q.mean() + F.mse_loss(action, batch.action)
    optimizer.zero_grad(set_to_none=True)
    sf_loss.backward(inputs=list(nets.sf.parameters()))
    actor_loss.backward(inputs=list(nets.actor.parameters()))
    optimizer.step()
    with torch.no_grad():
        for p, t in zip(nets.sf.parameters(), nets.target_sf.parameters(), strict=True):
            t.lerp_(p, c.sf_tau)
    return {"sf/loss": sf_loss.item(), "actor/loss": actor_loss.item(), "actor/q": q.mean().item()}


def update(
    nets: HILPNetworks, optimizer: torch.optim.Optimizer, batch: HILPBatch, c: HILPConfig
) -> dict[str, float]:
    """One Hilbert step and ``policy_updates`` successor-feature and actor steps on
    ``batch``; returns the logged scalars."""
    hb = nets.hilbert
    h, h_goal = hb.encode(batch.obs), hb.encode(batch.goal)
    h_next = hb.encode(batch.next_obs).detach()
    hilbert_loss, logs = _hilbert_loss(nets, h, h_next, h_goal, batch, c)
    optimizer.zero_grad(set_to_none=True)
    hilbert_loss.backward()
    optimizer.step()
    hb.soft_update(c.phi_tau, c.mean_rate, h.detach())
    for _ in range(c.policy_updates):
        logs.update(_policy_step(nets, optimizer, h.detach(), h_next, batch, c))
    return logs


def _check_run(run: Path, payload: dict[str, Any], config: HILPConfig) -> HILPConfig:
    """Refuse a pretraining folder written for another dataset or another HILP; returns its
    config."""
    stored = read_run_config(run, "HILP pretraining")
    if stored.get("dataset_digest") != payload["dataset_digest"]:
        raise DatasetError(
            f"{run}: HILP pretraining of dataset {stored.get('dataset')!r}, not of "
            f"{payload['dataset']!r} (their digests differ); pass another --pretrain-dir"
        )
    old = config_from_dict(HILPConfig, stored.get("config"), run / "config.json")
    for field, value in asdict(config).items():
        if field not in RESUMABLE_FIELDS + SHARED_FIELDS and asdict(old)[field] != value:
            raise CheckpointError(
                f"{run}: pretrained with HILPConfig.{field}={asdict(old)[field]!r}, now "
                f"{value!r}; pass another --pretrain-dir"
            )
    return old


def pretrain(
    data: OfflineDataset,
    config: HILPConfig,
    run: str | Path,
    steps: int | None = None,
    progress: bool = True,
) -> tuple[HILPNetworks, int]:
    """Pretrain (or resume, or reuse) HILP on ``data`` in ``run``; returns the networks and
    the steps they were trained for.

    Raises:
        DatasetError: discrete actions, or ``run`` pretrained on another dataset.
        CheckpointError: ``run`` pretrained with other settings.
    """
    if data.discrete:
        raise DatasetError(
            f"{data.root}: HILP's latent policy needs continuous (Box) actions, the "
            "dataset's are discrete"
        )
    run, steps = Path(run), steps or config.steps
    payload = {
        "dataset": str(data.root),
        "dataset_digest": dataset_digest(data),
        "domain": data.domain,
        "image_size": data.image_size,
        "action_dim": data.action_dim,
        "config": asdict(config),
    }
    started = (run / CHECKPOINT_DIR).exists()
    if started:  # the pretraining keeps its own seed (SHARED_FIELDS)
        old = _check_run(run, payload, config)
        config = replace(config, **{f: getattr(old, f) for f in SHARED_FIELDS})
        payload["config"] = asdict(config)
    torch.manual_seed(config.seed)
    nets = HILPNetworks(config, data.image_size, data.action_dim)
    optimizer = nets.optimizer(config)
    done = 0
    if started:
        done = int(load_training_state(run, nets, optimizer)["step"])
    write_run_config(run, payload)
    if done >= steps:
        nets.eval()
        return nets, done
    from torch.utils.tensorboard import SummaryWriter

    sampler = TransitionSampler(
        data, config.frames, config.discount, config.p_trajectory_goal, seed=config.seed + done
    )
    choice = resolve_precision(config.precision, "cpu")
    announce("HILP pretraining", describe(choice.describe(), "cpu", str(config.batch_size)))
    nets.train()
    with SummaryWriter(str(run / "tb"), purge_step=done) as writer:
        for step in tqdm(
            range(done, steps),
            desc="HILP pretraining",
            initial=done,
            total=steps,
            disable=not progress,
        ):
            with autocast(choice, "cpu"):
                logs = update(nets, optimizer, sampler.sample(config.batch_size), config)
            if (step + 1) % config.log_every == 0:
                for key, value in logs.items():
                    writer.add_scalar(key, value, step + 1)
            if (step + 1) % config.checkpoint_every == 0 or step + 1 == steps:
                write_checkpoint(run, nets, optimizer, {"step": step + 1})
    nets.eval()
    return nets, steps
