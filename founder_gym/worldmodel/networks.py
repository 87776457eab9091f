"""The world model's networks: conv encoder, transposed-conv decoder, MLP.

Images enter as uint8 ``(..., S, S, 3)`` and leave the decoder as float ``(..., S, S, 3)``
in the model's pixel space (``[-0.5, 0.5]``). Leading dimensions (``B``, ``T``) are
flattened for the convolutions and restored after.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from founder_gym.worldmodel.config import WorldModelConfig


class ChannelNorm(nn.Module):
    """LayerNorm over the channels of ``(N, C, H, W)`` feature maps."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(channels, eps=1e-3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm(x.permute(0, 2, 3, 1)).permute(0, 3, 1, 2)


def mlp(inp: int, units: int, layers: int, out: int) -> nn.Sequential:
    """``layers`` hidden layers of ``units`` (Linear, LayerNorm, SiLU), then Linear to ``out``."""
    parts: list[nn.Module] = []
    size = inp
    for _ in range(layers):
        parts += [nn.Linear(size, units, bias=False), nn.LayerNorm(units, eps=1e-3), nn.SiLU()]
        size = units
    parts.append(nn.Linear(size, out))
    return nn.Sequential(*parts)


def rows_linear(x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """``x @ weight.T`` for ``x`` of any leading shape, as one 2-D matrix product (a strided
    3-D operand against a sliced weight would make ``matmul`` expand the weight per batch row
    and run a bmm: measured 10x slower)."""
    flat = x.reshape(-1, x.shape[-1])
    return F.linear(flat, weight).reshape(*x.shape[:-1], weight.shape[0])


def goal_projection(net: nn.Sequential, goal: torch.Tensor) -> torch.Tensor:
    """``goal @ W_goal.T``: the goal columns (the last ``G``) of ``net``'s first Linear."""
    weight = net[0].weight
    return rows_linear(goal, weight[:, weight.shape[1] - goal.shape[-1] :])


def split_forward(net: nn.Sequential, feat: torch.Tensor, goal_part: torch.Tensor) -> torch.Tensor:
    """``net(concat(feat, goal))`` given :func:`goal_projection` of the goal (broadcast
    against ``feat``'s leading dimensions): the goal's share of the first layer is computed
    once per goal instead of once per state."""
    weight = net[0].weight
    return net[1:](rows_linear(feat, weight[:, : feat.shape[-1]]) + goal_part)


def _padding(kernel: int) -> int:
    # Stride 2 halves the side exactly for even kernels with this padding.
    return (kernel - 1) // 2


class Encoder(nn.Module):
    """Stride-2 convolutions, each followed by ChannelNorm and SiLU.

    ``forward``: uint8 ``(..., S, S, 3)`` -> float ``(..., out_size)`` with
    ``out_size = cnn_depth * cnn_mults[-1] * (S / 2**L)**2``.
    """

    def __init__(self, config: WorldModelConfig) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = 3
        for mult in config.cnn_mults:
            depth = config.cnn_depth * mult
            layers += [
                nn.Conv2d(channels, depth, config.kernel, 2, _padding(config.kernel), bias=False),
                ChannelNorm(depth),
                nn.SiLU(),
            ]
            channels = depth
        self.layers = nn.Sequential(*layers)
        self.out_size = channels * config.min_side**2
        self.channels_last = False

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        lead = images.shape[:-3]
        x = to_model_pixels(images).reshape(-1, *images.shape[-3:]).permute(0, 3, 1, 2)
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        x = self.layers(x)
        return x.reshape(*lead, -1)


class Decoder(nn.Module):
    """Linear to a ``(cnn_depth * cnn_mults[-1], S / 2**L, S / 2**L)`` map, then transposed
    convolutions doubling the side (ChannelNorm, SiLU between them).

    ``forward``: features ``(..., feat_size)`` -> image mean ``(..., S, S, 3)``.
    """

    def __init__(self, config: WorldModelConfig) -> None:
        super().__init__()
        mults = config.cnn_mults
        self.side = config.min_side
        self.channels = config.cnn_depth * mults[-1]
        self.linear = nn.Linear(config.feat_size, self.channels * self.side**2)
        layers: list[nn.Module] = []
        channels = self.channels
        outs = [config.cnn_depth * m for m in reversed(mults[:-1])] + [3]
        for i, out in enumerate(outs):
            last = i == len(outs) - 1
            layers.append(
                nn.ConvTranspose2d(
                    channels, out, config.kernel, 2, _padding(config.kernel), bias=last
                )
            )
            if not last:
                layers += [ChannelNorm(out), nn.SiLU()]
            channels = out
        self.layers = nn.Sequential(*layers)
        self.channels_last = False

    def forward(self, feat: torch.Tensor) -> torch.Tensor:
        lead = feat.shape[:-1]
        x = self.linear(feat).reshape(-1, self.channels, self.side, self.side)
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        x = self.layers(x).permute(0, 2, 3, 1)
        return x.reshape(*lead, *x.shape[1:])


def to_model_pixels(images: torch.Tensor) -> torch.Tensor:
    """uint8 ``(..., S, S, 3)`` -> float32 in ``[-0.5, 0.5]``."""
    if images.dtype != torch.uint8:
        raise TypeError(f"images must be uint8, got {images.dtype}")
    return images.float() / 255.0 - 0.5


def to_uint8(pixels: torch.Tensor) -> torch.Tensor:
    """Model pixels ``[-0.5, 0.5]`` -> uint8 images (clipped)."""
    return ((pixels.float() + 0.5).clamp(0, 1) * 255).round().to(torch.uint8)
