"""Output distributions shared by the grounding and behaviour stages.

:class:`TwoHot` is DreamerV3's discrete regression head: a scalar target is spread over its
two neighbouring bins, the network predicts a softmax over bins, the loss is the cross
entropy and the prediction is the expected bin value. Bins may live in symlog space (the
critic) or be linear (the temporal distance in ``[0, 1]``).
"""

from __future__ import annotations

import torch


def symlog(x: torch.Tensor) -> torch.Tensor:
    return torch.sign(x) * torch.log1p(x.abs())


def symexp(x: torch.Tensor) -> torch.Tensor:
    return torch.sign(x) * (torch.exp(x.abs()) - 1)


class TwoHot:
    """Two-hot encoding over ``bins`` evenly spaced in ``[low, high]``.

    Args:
        bins: number of bins ``K``.
        low, high: range of the bins (in symlog space when ``symlog_space``).
        symlog_space: targets are symlog-transformed before encoding (DreamerV3's critic).
    """

    def __init__(self, bins: int, low: float, high: float, symlog_space: bool = False) -> None:
        if bins < 2 or not low < high:
            raise ValueError(f"two-hot needs >= 2 bins and low < high, got {bins}, {low}, {high}")
        self.bins = bins
        self.symlog_space = symlog_space
        self.values = torch.linspace(low, high, bins)

    def encode(self, target: torch.Tensor) -> torch.Tensor:
        """``(...)`` targets -> ``(..., K)`` two-hot weights (clipped to the bin range)."""
        values = self.values.to(target.device)
        x = symlog(target) if self.symlog_space else target
        x = x.clamp(values[0], values[-1])
        above = torch.searchsorted(values, x.detach().contiguous(), right=False).clamp(
            1, self.bins - 1
        )
        below = above - 1
        lo, hi = values[below], values[above]
        w_hi = (x - lo) / (hi - lo)
        out = torch.zeros(*x.shape, self.bins, device=x.device, dtype=x.dtype)
        out.scatter_(-1, below.unsqueeze(-1), (1 - w_hi).unsqueeze(-1))
        out.scatter_add_(-1, above.unsqueeze(-1), w_hi.unsqueeze(-1))
        return out

    def loss(self, logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Cross entropy of ``(..., K)`` logits against ``(...)`` targets, ``(...)``."""
        return -(self.encode(target.detach()) * logits.log_softmax(-1)).sum(-1)

    def mean(self, logits: torch.Tensor) -> torch.Tensor:
        """Expected value ``(...)`` of ``(..., K)`` logits (back in target space)."""
        x = (logits.softmax(-1) * self.values.to(logits.device)).sum(-1)
        return symexp(x) if self.symlog_space else x
