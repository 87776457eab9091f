"""GenRL's connector: from a VLM embedding to a short sequence of world-model latents.

A small sequence model driven by the prompt embedding ``e``: ``g_t = GRU(g_{t-1}, [s_{t-1},
e])`` and ``p(s_t | g_t)`` over the world model's categorical stochastic state. It is trained
with the KL from the (detached) world-model posterior of ``L`` consecutive dataset steps to
its predictions, teacher-forced with the posterior samples, where ``e`` is the clip
embedding of those steps. GenRL's states are visual only, so the connector targets ``s``
(not ``h``), and its rewards compare stochastic parts.

Reward (GenRL): the cosine between imagined states and the target sequence at the best
cyclic alignment of the target, chosen per imagined trajectory.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from founder_gym.grounding.config import MappingConfig
from founder_gym.worldmodel.config import WorldModelConfig
from founder_gym.worldmodel.rssm import LayerNormGRU


class Connector(nn.Module):
    """``(N, E)`` embeddings -> ``(N, L, stoch, classes)`` target-state probabilities."""

    def __init__(
        self, embed_dim: int, wm: WorldModelConfig, config: MappingConfig, length: int = 8
    ) -> None:
        super().__init__()
        self.embed_dim, self.length = embed_dim, length
        self.stoch, self.classes, self.unimix = wm.stoch, wm.classes, wm.unimix
        self.inp = nn.Sequential(
            nn.Linear(wm.stoch_size + embed_dim, config.units),
            nn.LayerNorm(config.units),
            nn.SiLU(),
        )
        self.gru = LayerNormGRU(config.units, config.units)
        self.out = nn.Sequential(
            nn.Linear(config.units, config.units),
            nn.LayerNorm(config.units),
            nn.SiLU(),
            nn.Linear(config.units, wm.stoch_size),
        )
        self.units = config.units

    def _logp(self, g: torch.Tensor) -> torch.Tensor:
        probs = self.out(g).reshape(len(g), self.stoch, self.classes).softmax(-1)
        return ((1 - self.unimix) * probs + self.unimix / self.classes).log()

    def _step(
        self, g: torch.Tensor, prev: torch.Tensor, embed: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        g = self.gru(self.inp(torch.cat([prev, embed], -1)), g)
        return g, self._logp(g)

    def loss(
        self, embed: torch.Tensor, probs: torch.Tensor
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """KL(posterior || connector) over ``(N, L, stoch, classes)`` target probabilities,
        teacher-forced with one-hot samples of them."""
        probs = probs.detach().float()
        n, length = probs.shape[:2]
        flat = probs.reshape(-1, self.classes)
        samples = (
            F.one_hot(torch.multinomial(flat, 1)[:, 0], self.classes).float().reshape(n, length, -1)
        )
        g = embed.new_zeros(n, self.units)
        prev = embed.new_zeros(n, self.stoch * self.classes)
        kls = []
        for t in range(length):
            g, logp = self._step(g, prev, embed)
            target = probs[:, t].clamp_min(1e-8)
            kls.append((target * (target.log() - logp)).sum((-2, -1)))
            prev = samples[:, t]
        kl = torch.stack(kls, 1).mean()
        return kl, {"kl": kl.detach()}

    @torch.no_grad()
    def sequence(self, embed: torch.Tensor) -> torch.Tensor:
        """The target sequence ``(N, L, stoch * classes)`` (probabilities; each next step is
        driven by the previous step's mode)."""
        n = len(embed)
        g = embed.new_zeros(n, self.units)
        prev = embed.new_zeros(n, self.stoch * self.classes)
        out = []
        for _ in range(self.length):
            g, logp = self._step(g, prev, embed)
            probs = logp.exp()
            out.append(probs.flatten(1))
            prev = F.one_hot(probs.argmax(-1), self.classes).float().flatten(1)
        return torch.stack(out, 1)


def aligned_reward(scores: torch.Tensor) -> torch.Tensor:
    """Best cyclic alignment: ``scores`` ``(N, H, L)`` of each imagined step against each
    target step -> ``(N, H)`` rewards ``scores[n, t, (t + k*) mod L]`` with ``k*`` the shift
    maximising the trajectory's total."""
    n, h, length = scores.shape
    t = torch.arange(h)
    shifts = (t[None, :] + torch.arange(length)[:, None]) % length  # (L, H)
    per_shift = scores[:, t[None, :].expand(length, h), shifts]  # (N, L, H)
    best = per_shift.sum(-1).argmax(-1)  # (N,)
    return per_shift[torch.arange(n), best]


def genrl_reward(target: torch.Tensor, deter: int, distance: nn.Module | None = None):
    """GenRL's reward toward a ``(1, L, S)`` target sequence over the stochastic part of
    imagined features ``(N, H, F)`` (the first ``deter`` features are ``h``): cosine, or with
    ``distance`` (GenRL-TempD) minus the temporal distance of stochastic parts."""

    def reward(feat: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        stoch = feat[..., deter:]
        tgt = target.to(feat.dtype)
        if distance is None:
            scores = F.cosine_similarity(stoch[:, :, None], tgt[:, None], dim=-1)
        else:
            # (N, H, 1, S) states against (1, 1, L, S) targets: the distance's first layer
            # multiplies each state and each target once and broadcasts the sum to
            # (N, H, L); expanding both to (N, H, L, S) first cost 1.6x (bf16) to 2.3x
            # (fp32) in the reward's forward and backward.
            scores = -distance(stoch[:, :, None], tgt[None])
        return aligned_reward(scores)

    return reward
