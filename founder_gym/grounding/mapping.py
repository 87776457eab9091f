"""The mapping function Q(z | e): from a VLM clip embedding to a world-model state.

``Q`` outputs a diagonal Gaussian over the deterministic part ``h`` and, from each of an
ensemble of heads, categorical probabilities over the stochastic part ``s``. An autoencoder
decoder ``P(e | z)`` reconstructs the embedding from a sampled ``z``. Loss per pair
``(e_t, z_t)``:

- ``h``: the world model's ``h_t`` is a point, so ``KL[Q(h | e) || posterior]`` reduces (up
  to a constant) to the negative log-likelihood of ``h_t`` under ``Q``'s Gaussian;
- ``s``: ``KL[Q_k(s | e) || posterior(s_t)]`` for every head ``k`` (summed over variables);
- reconstruction: ``|| P(z_hat) - e ||^2`` with ``z_hat ~ Q`` (reparameterised ``h``,
  straight-through one-hot ``s`` of a random head).

The goal state of a prompt is the mean of ``Q``: ``h = mu`` and ``s`` = the heads' mean
probabilities (or, with ``sample``, a draw).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from founder_gym.grounding.config import MappingConfig
from founder_gym.worldmodel.config import WorldModelConfig


def _trunk(inp: int, units: int, layers: int) -> nn.Sequential:
    parts: list[nn.Module] = []
    for i in range(layers):
        parts += [nn.Linear(inp if i == 0 else units, units), nn.LayerNorm(units), nn.SiLU()]
    return nn.Sequential(*parts)


class MappingFunction(nn.Module):
    """Q(z | e) with an ensemble of stochastic heads, and the decoder P(e | z).

    Args:
        embed_dim: VLM embedding size ``E``.
        wm: the world model's config (state sizes, unimix).
        config: sizes and loss weights.
    """

    def __init__(self, embed_dim: int, wm: WorldModelConfig, config: MappingConfig) -> None:
        super().__init__()
        self.embed_dim = embed_dim
        self.deter, self.stoch, self.classes = wm.deter, wm.stoch, wm.classes
        self.unimix = wm.unimix
        self.config = config
        self.trunk = _trunk(embed_dim, config.units, config.layers)
        self.deter_head = nn.Linear(config.units, 2 * wm.deter)
        self.stoch_heads = nn.ModuleList(
            nn.Linear(config.units, wm.stoch * wm.classes) for _ in range(config.ensemble)
        )
        self.decoder = nn.Sequential(
            _trunk(wm.feat_size, config.units, config.layers), nn.Linear(config.units, embed_dim)
        )

    def forward(self, embed: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(N, E)`` embeddings -> ``h`` mean and std ``(N, deter)`` and per-head log-probs
        ``(N, K, stoch, classes)``."""
        if embed.ndim != 2 or embed.shape[1] != self.embed_dim:
            raise ValueError(
                f"mapping input must be (N, {self.embed_dim}) embeddings, got {tuple(embed.shape)}"
            )
        x = self.trunk(embed)
        mean, raw_std = self.deter_head(x).chunk(2, -1)
        std = F.softplus(raw_std) + self.config.min_std
        logits = torch.stack([head(x) for head in self.stoch_heads], 1)
        probs = logits.reshape(*logits.shape[:2], self.stoch, self.classes).softmax(-1)
        probs = (1 - self.unimix) * probs + self.unimix / self.classes
        return mean, std, probs.log()

    def goal(
        self,
        embed: torch.Tensor,
        sample: bool = False,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Goal features ``(N, deter + stoch * classes)``: the mean of Q, or a sample (one
        ensemble head per row) drawn with ``generator`` (default the global RNG)."""
        mean, std, logp = self(embed)
        if not sample:
            return torch.cat([mean, logp.exp().mean(1).flatten(1)], -1)
        noise = torch.randn(std.shape, generator=generator, dtype=std.dtype, device=std.device)
        h = mean + std * noise
        head = torch.randint(
            0, logp.shape[1], (len(embed),), generator=generator, device=embed.device
        )
        probs = logp.exp()[torch.arange(len(embed)), head]
        index = torch.multinomial(probs.reshape(-1, self.classes), 1, generator=generator).reshape(
            probs.shape[:-1]
        )
        return torch.cat([h, F.one_hot(index, self.classes).float().flatten(1)], -1)

    def loss(
        self, embed: torch.Tensor, deter: torch.Tensor, probs: torch.Tensor
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Loss of ``(N, E)`` embeddings paired with posterior ``h`` ``(N, deter)`` and class
        probabilities ``(N, stoch, classes)``."""
        deter, probs = deter.detach(), probs.detach()  # targets: the frozen world model's
        mean, std, logp = self(embed)
        nll_h = (0.5 * ((deter - mean) / std).pow(2) + std.log()).sum(-1)
        target = probs.clamp_min(1e-8).log().unsqueeze(1)
        kl_s = kl_categorical(logp, target).mean(1)
        h_hat = mean + std * torch.randn_like(std)
        head = torch.randint(0, logp.shape[1], (len(embed),), device=embed.device)
        q = logp.exp()[torch.arange(len(embed)), head]
        index = torch.multinomial(q.reshape(-1, self.classes), 1).reshape(q.shape[:-1])
        s_hat = F.one_hot(index, self.classes).float() + q - q.detach()
        recon = self.decoder(torch.cat([h_hat, s_hat.flatten(1)], -1))
        recon_loss = (recon - embed).pow(2).sum(-1)
        c = self.config
        total = (c.kl_scale * (nll_h + kl_s) + c.recon_scale * recon_loss).mean()
        return total, {
            "deter_nll": nll_h.mean().detach(),
            "stoch_kl": kl_s.mean().detach(),
            "recon": recon_loss.mean().detach(),
            "deter_mse": (mean - deter).pow(2).mean().detach(),
            "total": total.detach(),
        }


def kl_categorical(logp: torch.Tensor, logq: torch.Tensor) -> torch.Tensor:
    """KL(p || q) of ``(..., stoch, classes)`` log-probabilities, summed over variables."""
    return (logp.exp() * (logp - logq)).sum((-2, -1))
