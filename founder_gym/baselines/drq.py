"""DrQ-v2's image encoder with random-shift augmentation, as an SB3 features extractor.

Input: uint8 frame stacks ``(N, 3 * K, S, S)`` (SB3 scales them to ``[0, 1]``). While the
policy is in training mode each image is padded by ``pad`` pixels (edge replication) and
cropped back at a random offset; in eval mode it passes unchanged.
"""

from __future__ import annotations

import gymnasium as gym
import torch
import torch.nn.functional as F
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn


def random_shift(x: torch.Tensor, pad: int) -> torch.Tensor:
    """Random translation by up to ``pad`` pixels of ``(N, C, S, S)`` images."""
    n, _, h, w = x.shape
    padded = F.pad(x, (pad, pad, pad, pad), mode="replicate")
    dx = torch.randint(0, 2 * pad + 1, (n,), device=x.device)
    dy = torch.randint(0, 2 * pad + 1, (n,), device=x.device)
    rows = (dy[:, None] + torch.arange(h, device=x.device)[None]).clamp_max(h + 2 * pad - 1)
    cols = (dx[:, None] + torch.arange(w, device=x.device)[None]).clamp_max(w + 2 * pad - 1)
    idx_n = torch.arange(n, device=x.device)[:, None, None]
    out = padded.permute(0, 2, 3, 1)[idx_n, rows[:, :, None], cols[:, None, :]]
    return out.permute(0, 3, 1, 2)


class DrQEncoder(BaseFeaturesExtractor):
    """Four 3x3 convolutions (``channels`` each, 32 in DrQ-v2; the first with stride 2),
    then Linear, LayerNorm and tanh to ``features_dim``."""

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        features_dim: int = 50,
        pad: int = 4,
        channels: int = 32,
    ) -> None:
        super().__init__(observation_space, features_dim)
        inputs = observation_space.shape[0]
        self.pad = pad
        self.convs = nn.Sequential(
            nn.Conv2d(inputs, channels, 3, stride=2),
            nn.ReLU(),
            nn.Conv2d(channels, channels, 3),
            nn.ReLU(),
            nn.Conv2d(channels, channels, 3),
            nn.ReLU(),
            nn.Conv2d(channels, channels, 3),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            size = self.convs(torch.zeros(1, *observation_space.shape)).shape[1]
        self.head = nn.Sequential(
            nn.Linear(size, features_dim), nn.LayerNorm(features_dim), nn.Tanh()
        )

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        x = observations.float()
        if self.training and self.pad > 0:
            x = random_shift(x, self.pad)
        return self.head(self.convs(x))
