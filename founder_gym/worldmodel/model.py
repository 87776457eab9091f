"""The FOUNDER world model: conv encoder, RSSM, image decoder and continue head.

No reward head: the offline datasets carry no reward. Batches come from
:class:`founder_gym.data.sampler.SequenceSampler`: ``image`` uint8 ``(B, T, S, S, 3)``,
``action`` ``(B, T, A)`` (``a_{t-1}`` at ``t``), ``is_first`` / ``is_terminal`` ``(B, T)``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import nn
from torch.utils.checkpoint import checkpoint

from founder_gym.common.actions import ActionSpec
from founder_gym.common.distributions import symlog
from founder_gym.common.precision import autocast, check_precision
from founder_gym.worldmodel.config import WorldModelConfig
from founder_gym.worldmodel.networks import Decoder, Encoder, mlp, to_model_pixels
from founder_gym.worldmodel.rssm import RSSM, State

Policy = Callable[[State], torch.Tensor]
LOSS_TERMS = ("image", "kl_loss", "cont")
RECOMPUTE_PIECES = 4  # batch pieces of the recomputed encoder and decoder (TrainConfig.recompute)


class WorldModel(nn.Module):
    """DreamerV3-style RSSM world model over 64x64 pixels.

    Args:
        config: sizes and loss constants.
        action_dim: ``A``, the model-form action size (one-hot per slot for integer
            actions: ``sum(nvec)``).
        precision: ``auto``, ``fp32`` or ``bf16`` (autocast of encoder and decoder; ``auto``
            is resolved for the device the model runs on, :mod:`founder_gym.common.precision`).
        actions: the action space it was trained on (default: a box of ``action_dim``).

    Raises:
        ValueError: ``action_dim`` below 1 or not the size of ``actions``.
    """

    def __init__(
        self,
        config: WorldModelConfig,
        action_dim: int,
        precision: str = "auto",
        actions: ActionSpec | None = None,
    ) -> None:
        super().__init__()
        if action_dim < 1:
            raise ValueError(f"action_dim must be >= 1, got {action_dim}")
        if actions is not None and actions.dim != action_dim:
            raise ValueError(
                f"action_dim {action_dim} is not the size {actions.dim} of {actions.describe()}"
            )
        self.config = config
        self.action_dim = action_dim
        self.actions = actions or ActionSpec("box", (action_dim,))
        self.actions_recorded = actions is not None
        self.precision = check_precision(precision)
        self.recompute = False  # see TrainConfig.recompute
        self.encoder = Encoder(config)
        self.rssm = RSSM(config, action_dim, self.encoder.out_size)
        self.decoder = Decoder(config)
        self.cont = mlp(config.feat_size, config.units, config.mlp_layers, 1)

    def _autocast(self) -> contextlib.AbstractContextManager:
        return autocast(self.precision, next(self.parameters()).device)

    def set_channels_last(self, enabled: bool) -> None:
        """Run the convolutions in channels-last memory format."""
        self.encoder.channels_last = self.decoder.channels_last = enabled
        fmt = torch.channels_last if enabled else torch.contiguous_format
        self.encoder.to(memory_format=fmt)
        self.decoder.to(memory_format=fmt)

    def embed(self, images: torch.Tensor) -> torch.Tensor:
        """uint8 ``(B, T, S, S, 3)`` -> float32 ``(B, T, E)``."""
        self._check_images(images)
        with self._autocast():
            return self._maybe_recompute(self.encoder, images).float()

    def _maybe_recompute(self, module: nn.Module, x: torch.Tensor) -> torch.Tensor:
        """``module(x)``; in training with :attr:`recompute`, without keeping its activations
        (they are recomputed in the backward pass)."""
        if self.recompute and self.training and torch.is_grad_enabled():
            # In pieces along the batch: the backward pass recomputes and frees one piece's
            # activations (and conv workspace) at a time.
            pieces = x.tensor_split(min(RECOMPUTE_PIECES, len(x)))
            return torch.cat([checkpoint(module, p, use_reentrant=False) for p in pieces], 0)
        return module(x)

    def observe(
        self,
        images: torch.Tensor,
        actions: torch.Tensor,
        is_first: torch.Tensor,
        start: State | None = None,
        sample: bool = True,
    ) -> tuple[State, State]:
        """Posterior and prior states ``(B, T)`` of a batch of sequences.

        Args:
            images: uint8 ``(B, T, S, S, 3)``.
            actions: ``(B, T, A)``, the action that led to each step.
            is_first: bool ``(B, T)``; resets the state.
            start: state ``(B,)`` before the first step (zeros when ``None``).
            sample: sample the stochastic state (else its mode).
        """
        if actions.shape[:2] != images.shape[:2] or actions.shape[-1] != self.action_dim:
            raise ValueError(
                f"actions {tuple(actions.shape)} do not match images {tuple(images.shape)} "
                f"and action_dim {self.action_dim}"
            )
        return self.rssm.observe(
            self.embed(images), actions.float(), is_first.bool(), start, sample
        )

    def imagine(self, policy: Policy, start: State, horizon: int) -> tuple[State, torch.Tensor]:
        """Roll the prior forward under ``policy`` from ``start`` ``(N,)``.

        Returns:
            states ``(N, horizon + 1)`` (``start`` first) and the actions ``(N, horizon, A)``
            taken (``policy(state)`` gives ``(N, A)``).
        """
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        state, states, actions = start, [start], []
        for _ in range(horizon):
            action = policy(state)
            state = self.rssm.img_step(state, action)
            states.append(state)
            actions.append(action)
        return State.stack(states), torch.stack(actions, 1)

    def decode(self, states: State) -> torch.Tensor:
        """Image means in model pixels ``[-0.5, 0.5]``, ``(*L, S, S, 3)``, of states ``(*L)``."""
        with self._autocast():
            return self._maybe_recompute(self.decoder, states.feat).float()

    def loss(
        self, batch: dict[str, torch.Tensor]
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor], State]:
        """World-model loss of a batch.

        Returns:
            the scalar loss, per-term metrics (``image``, ``kl``, ``cont`` losses and more)
            and the posterior states ``(B, T)``.
        """
        images = batch["image"]
        post, prior = self.observe(images, batch["action"], batch["is_first"])
        target = to_model_pixels(images)
        recon = self.decode(post)
        image_mse = (recon - target).pow(2).mean().detach()
        if self.config.image_loss == "symlog":
            recon, target = symlog(recon), symlog(target)
        image_loss = (recon - target).pow(2).sum((-3, -2, -1))  # (B, T)
        kl_loss, metrics = self.rssm.kl_loss(post, prior)
        cont_target = (~batch["is_terminal"].bool()).float()
        cont_logits = self.cont(post.feat).squeeze(-1)
        cont_loss = F.binary_cross_entropy_with_logits(cont_logits, cont_target, reduction="none")
        total = (image_loss + kl_loss + self.config.cont_scale * cont_loss).mean()
        metrics.update(
            image=image_loss.mean().detach(),
            kl_loss=kl_loss.mean().detach(),
            cont=cont_loss.mean().detach(),
            image_mse=image_mse,
        )
        return total, metrics, post

    @torch.no_grad()
    def open_loop(
        self, batch: dict[str, torch.Tensor], context: int, horizon: int
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Observe ``context`` frames, then imagine ``horizon`` steps with the true actions.

        Returns:
            predicted and true images, model pixels ``(B, context + horizon, S, S, 3)``
            (the first ``context`` predictions are reconstructions).
        """
        steps = context + horizon
        if batch["image"].shape[1] < steps:
            raise ValueError(
                f"open loop needs {steps} steps per sequence, got {batch['image'].shape[1]}"
            )
        images = batch["image"][:, :steps]
        post, _ = self.observe(
            images[:, :context], batch["action"][:, :context], batch["is_first"][:, :context]
        )
        last = post.index(slice(None), -1)
        future = self.rssm.imagine_actions(last, batch["action"][:, context:steps].float())
        recon = self.decode(post)
        pred = self.decode(future)
        return torch.cat([recon, pred], 1), to_model_pixels(images)

    def _check_images(self, images: torch.Tensor) -> None:
        size = self.config.image_size
        if images.dtype != torch.uint8 or images.ndim != 5 or images.shape[-3:] != (size, size, 3):
            raise ValueError(
                f"images must be uint8 (B, T, {size}, {size}, 3), got {images.dtype} "
                f"{tuple(images.shape)}"
            )
