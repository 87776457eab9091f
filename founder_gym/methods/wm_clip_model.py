"""WM-CLIP's reverse map: from world-model states to the VLM embedding space.

The baseline of GenRL's paper that FOUNDER compares with: an MLP ``R(z) -> e`` trained with
MSE on the dataset's (state, clip embedding) pairs; its reward is the cosine between
``R(z_t)`` and the prompt's embedding.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from founder_gym.grounding.config import MappingConfig
from founder_gym.worldmodel.networks import mlp


class ReverseMap(nn.Module):
    """``(..., F)`` state features -> ``(..., E)`` predicted clip embeddings."""

    def __init__(self, feat_size: int, embed_dim: int, config: MappingConfig) -> None:
        super().__init__()
        self.feat_size, self.embed_dim, self.config = feat_size, embed_dim, config
        self.net = mlp(feat_size, config.units, config.layers, embed_dim)

    def forward(self, feat: torch.Tensor) -> torch.Tensor:
        if feat.shape[-1] != self.feat_size:
            raise ValueError(
                f"reverse map input must have {self.feat_size} features, got {feat.shape[-1]}"
            )
        return self.net(feat)

    def loss(
        self, feat: torch.Tensor, embed: torch.Tensor
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        pred = self(feat)
        loss = (pred - embed).pow(2).sum(-1).mean()
        cos = F.cosine_similarity(pred.detach(), embed, dim=-1).mean()
        return loss, {"loss": loss.detach(), "cosine": cos}


def wm_clip_reward(reverse: ReverseMap):
    """``r = cos(R(z_t), e_prompt)``: features ``(N, H, F)``, goals (embeddings) ``(N, E)``."""

    def reward(feat: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        pred = reverse(feat)
        return F.cosine_similarity(pred, goal[:, None].expand_as(pred), dim=-1)

    return reward
