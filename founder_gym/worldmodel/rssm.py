"""DreamerV3's recurrent state-space model (RSSM).

A state ``z_t = (h_t, s_t)``: ``h_t`` the deterministic GRU state ``(..., deter)``, ``s_t``
``stoch`` one-hot categorical variables of ``classes`` classes, flat ``(..., stoch * classes)``.

- prior (dynamics) ``p(s_t | h_t)``, ``h_t = GRU(h_{t-1}, s_{t-1}, a_{t-1})``;
- posterior (representation) ``q(s_t | h_t, embed(o_t))``: it sees ``h_t``, as in DreamerV3
  and FOUNDER, so ``s_t`` carries history; with ``config.posterior == "observation"`` it is
  GenRL's ``q(s_t | embed(o_t))``, so ``s_t`` holds the current frame only.

Probabilities mix in ``unimix`` of the uniform distribution; samples are one-hot with
straight-through gradients. The sampling steps take an optional ``torch.Generator`` (on the
tensors' device); without one they draw from torch's global RNG.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from founder_gym.worldmodel.config import WorldModelConfig


@dataclass
class State:
    """RSSM state tensors, any leading shape ``L``.

    Attributes:
        deter: ``(*L, deter)``.
        stoch: ``(*L, stoch * classes)`` one-hot sample (flat).
        logits: ``(*L, stoch, classes)`` log-probabilities the sample came from.
    """

    deter: torch.Tensor
    stoch: torch.Tensor
    logits: torch.Tensor

    @property
    def feat(self) -> torch.Tensor:
        """``concat(h, s)``, ``(*L, deter + stoch * classes)``."""
        return torch.cat([self.deter, self.stoch], -1)

    @property
    def probs(self) -> torch.Tensor:
        """Class probabilities ``(*L, stoch, classes)``."""
        return self.logits.exp()

    def index(self, *idx: object) -> State:
        """The state at ``idx`` of the leading dimensions."""
        return State(self.deter[idx], self.stoch[idx], self.logits[idx])

    def detach(self) -> State:
        return State(self.deter.detach(), self.stoch.detach(), self.logits.detach())

    def reshape(self, *lead: int) -> State:
        """The same states with leading shape ``lead``."""
        return State(
            self.deter.reshape(*lead, self.deter.shape[-1]),
            self.stoch.reshape(*lead, self.stoch.shape[-1]),
            self.logits.reshape(*lead, *self.logits.shape[-2:]),
        )

    @staticmethod
    def stack(states: list[State], dim: int = 1) -> State:
        return State(
            torch.stack([s.deter for s in states], dim),
            torch.stack([s.stoch for s in states], dim),
            torch.stack([s.logits for s in states], dim),
        )


class LayerNormGRU(nn.Module):
    """DreamerV3's GRU cell: one Linear over ``concat(x, h)``, LayerNorm, update bias -1."""

    def __init__(self, inp: int, size: int) -> None:
        super().__init__()
        self.linear = nn.Linear(inp + size, 3 * size, bias=False)
        self.norm = nn.LayerNorm(3 * size, eps=1e-3)

    def forward(self, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        parts = self.norm(self.linear(torch.cat([x, h], -1)))
        reset, cand, update = parts.chunk(3, -1)
        reset = torch.sigmoid(reset)
        cand = torch.tanh(reset * cand)
        update = torch.sigmoid(update - 1.0)
        return update * cand + (1 - update) * h


class RSSM(nn.Module):
    """Prior and posterior steps and their scans over time."""

    def __init__(self, config: WorldModelConfig, action_dim: int, embed_size: int) -> None:
        super().__init__()
        c = config
        self.config = c
        self.action_dim = action_dim
        self.img_in = nn.Sequential(
            nn.Linear(c.stoch_size + action_dim, c.hidden, bias=False),
            nn.LayerNorm(c.hidden, eps=1e-3),
            nn.SiLU(),
        )
        self.gru = LayerNormGRU(c.hidden, c.deter)
        self.prior_out = nn.Sequential(
            nn.Linear(c.deter, c.hidden, bias=False),
            nn.LayerNorm(c.hidden, eps=1e-3),
            nn.SiLU(),
            nn.Linear(c.hidden, c.stoch_size),
        )
        self.history = c.posterior == "history"
        post_in = c.deter + embed_size if self.history else embed_size
        self.post_out = nn.Sequential(
            nn.Linear(post_in, c.hidden, bias=False),
            nn.LayerNorm(c.hidden, eps=1e-3),
            nn.SiLU(),
            nn.Linear(c.hidden, c.stoch_size),
        )

    def initial(self, batch: int, device: torch.device | None = None) -> State:
        """The zero state of ``batch`` sequences (what ``is_first`` resets to)."""
        c = self.config
        deter = torch.zeros(batch, c.deter, device=device)
        stoch = torch.zeros(batch, c.stoch_size, device=device)
        logits = torch.full((batch, c.stoch, c.classes), -float(c.classes), device=device)
        return State(deter, stoch, logits.log_softmax(-1))

    def _logits(self, raw: torch.Tensor) -> torch.Tensor:
        c = self.config
        probs = raw.reshape(*raw.shape[:-1], c.stoch, c.classes).float().softmax(-1)
        if c.unimix > 0:
            probs = (1 - c.unimix) * probs + c.unimix / c.classes
        return probs.log()

    def _sample(
        self, logits: torch.Tensor, sample: bool, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """Flat one-hot ``(..., stoch * classes)`` of ``(..., stoch, classes)`` log-probabilities:
        a sample drawn with ``generator`` (the global RNG when None) or, without ``sample``,
        the mode; straight-through gradients either way."""
        probs = logits.exp()
        if sample:  # inverse CDF: one uniform per variable (multinomial draws one per class)
            u = torch.rand(
                probs.shape[:-1], device=probs.device, dtype=probs.dtype, generator=generator
            )
            below = probs.detach().cumsum(-1) < u.unsqueeze(-1)
            index = below.sum(-1).clamp(max=probs.shape[-1] - 1)
        else:
            index = probs.argmax(-1)
        onehot = F.one_hot(index, probs.shape[-1]).to(probs.dtype)
        onehot = onehot + probs - probs.detach()  # straight-through
        return onehot.reshape(*onehot.shape[:-2], -1)

    def img_step(
        self,
        prev: State,
        action: torch.Tensor,
        sample: bool = True,
        generator: torch.Generator | None = None,
    ) -> State:
        """Prior step: ``(B,)`` state and ``(B, A)`` action -> the next ``(B,)`` prior state,
        its sample drawn with ``generator`` (the global RNG when None)."""
        x = self.img_in(torch.cat([prev.stoch, action], -1))
        deter = self.gru(x, prev.deter)
        logits = self._logits(self.prior_out(deter))
        return State(deter, self._sample(logits, sample, generator), logits)

    def obs_step(
        self,
        prev: State,
        action: torch.Tensor,
        embed: torch.Tensor,
        is_first: torch.Tensor,
        sample: bool = True,
        generator: torch.Generator | None = None,
    ) -> tuple[State, State]:
        """Posterior step. ``action`` ``(B, A)`` is ``a_{t-1}``, ``embed`` ``(B, E)``,
        ``is_first`` bool ``(B,)`` resets the state and action first; the prior's and then
        the posterior's samples are drawn with ``generator`` (the global RNG when None).
        Returns (posterior, prior) at ``t``."""
        keep = (~is_first).float().unsqueeze(-1)
        init = self.initial(len(is_first), embed.device)
        prev = State(
            prev.deter * keep + init.deter * (1 - keep),
            prev.stoch * keep + init.stoch * (1 - keep),
            prev.logits,
        )
        prior = self.img_step(prev, action * keep, sample, generator)
        post_in = torch.cat([prior.deter, embed], -1) if self.history else embed
        logits = self._logits(self.post_out(post_in))
        post = State(prior.deter, self._sample(logits, sample, generator), logits)
        return post, prior

    def observe(
        self,
        embed: torch.Tensor,
        actions: torch.Tensor,
        is_first: torch.Tensor,
        start: State | None = None,
        sample: bool = True,
        generator: torch.Generator | None = None,
    ) -> tuple[State, State]:
        """Scan the posterior over ``(B, T, E)`` embeddings, ``(B, T, A)`` actions (``a_{t-1}``
        at ``t``) and ``(B, T)`` ``is_first``, sampling with ``generator`` (the global RNG when
        None). Returns (posterior, prior) states ``(B, T)``.

        The same computation as :meth:`obs_step` at every ``t``, with what does not depend on
        the recurrence taken out of the loop and batched over ``B * T``: the action and
        embedding halves of the first layers (``img_in``, ``post_out``; a Linear over a
        concatenation is the sum of Linears over its parts) and the whole prior head, whose
        logits only the KL needs (its samples are drawn after the scan, in one call). GenRL's
        observation-only posterior is batched whole.
        """
        c = self.config
        batch, steps = embed.shape[:2]
        state = start if start is not None else self.initial(batch, embed.device)
        keep = (~is_first).float().unsqueeze(-1)  # (B, T, 1); the initial state is zeros
        img_w = self.img_in[0].weight  # (hidden, stoch_size + A)
        act_part = F.linear(actions * keep, img_w[:, c.stoch_size :])  # (B, T, hidden)
        img_stoch_w = img_w[:, : c.stoch_size].contiguous()  # sliced once, not every step
        img_rest, post_rest = self.img_in[1:], self.post_out[1:]
        if self.history:
            post_w = self.post_out[0].weight  # (hidden, deter + E)
            embed_part = F.linear(embed, post_w[:, c.deter :])  # (B, T, hidden)
            post_deter_w = post_w[:, : c.deter].contiguous()
        else:  # GenRL: the whole posterior is recurrence-free, one batched call
            post_logits = self._logits(self.post_out(embed))  # (B, T, stoch, classes)
            post_stoch = self._sample(post_logits, sample, generator)  # (B, T, stoch_size)
        deter, stoch = state.deter, state.stoch
        deters, stochs, logits_list = [], [], []
        for t in range(steps):
            k = keep[:, t]
            deter, stoch = deter * k, stoch * k
            x = img_rest(F.linear(stoch, img_stoch_w) + act_part[:, t])
            deter = self.gru(x, deter)
            if self.history:
                logits = self._logits(post_rest(F.linear(deter, post_deter_w) + embed_part[:, t]))
                stoch = self._sample(logits, sample, generator)
                stochs.append(stoch)
                logits_list.append(logits)
            else:
                stoch = post_stoch[:, t]
            deters.append(deter)
        deter_all = torch.stack(deters, 1)
        if self.history:
            post = State(deter_all, torch.stack(stochs, 1), torch.stack(logits_list, 1))
        else:
            post = State(deter_all, post_stoch, post_logits)
        prior_logits = self._logits(self.prior_out(deter_all))
        prior = State(deter_all, self._sample(prior_logits, sample, generator), prior_logits)
        return post, prior

    def imagine_actions(
        self,
        start: State,
        actions: torch.Tensor,
        sample: bool = True,
        generator: torch.Generator | None = None,
    ) -> State:
        """Prior states ``(B, H)`` after taking ``(B, H, A)`` actions from ``(B,)`` ``start``,
        sampling with ``generator`` (the global RNG when None)."""
        state, states = start, []
        for t in range(actions.shape[1]):
            state = self.img_step(state, actions[:, t], sample, generator)
            states.append(state)
        return State.stack(states)

    def kl_loss(self, post: State, prior: State) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """DreamerV3's balanced KL with free bits. Returns the ``(B, T)`` loss and metrics."""
        c = self.config
        dyn = _kl(post.logits.detach(), prior.logits)
        rep = _kl(post.logits, prior.logits.detach())
        loss = c.kl_dyn * dyn.clamp(min=c.free_bits) + c.kl_rep * rep.clamp(min=c.free_bits)
        metrics = {
            "kl": dyn.mean().detach(),
            "post_entropy": _entropy(post.logits).mean().detach(),
            "prior_entropy": _entropy(prior.logits).mean().detach(),
        }
        return loss, metrics


def _kl(logits_p: torch.Tensor, logits_q: torch.Tensor) -> torch.Tensor:
    """KL(p || q) of categoricals ``(..., stoch, classes)``, summed over variables."""
    return (logits_p.exp() * (logits_p - logits_q)).sum((-2, -1))


def _entropy(logits: torch.Tensor) -> torch.Tensor:
    return -(logits.exp() * logits).sum((-2, -1))
