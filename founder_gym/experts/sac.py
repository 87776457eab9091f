"""Soft actor-critic on a state vector (Haarnoja et al. 2018, with a learned temperature),
written to be read top to bottom.

Shapes: ``B`` batch, ``D`` state size, ``A`` action size, ``E`` critics in the ensemble.
Actions are in [-1, 1] (a tanh-squashed Gaussian).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from founder_gym.experts.config import ExpertConfig


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """``pi(a | s)``: a tanh-squashed diagonal Gaussian.

    Args:
        state_dim: ``D``.
        action_dim: ``A``.
        hidden: hidden layer sizes.
        log_std_bounds: range the log standard deviation is squashed into.
    """

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        hidden: tuple[int, ...],
        log_std_bounds: tuple[float, float],
    ) -> None:
        super().__init__()
        self.net = _mlp([state_dim, *hidden, 2 * action_dim])
        self.log_std_bounds = log_std_bounds

    def forward(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log standard deviation before squashing, each ``(B, A)``."""
        mean, log_std = self.net(state).chunk(2, dim=-1)
        low, high = self.log_std_bounds
        log_std = low + 0.5 * (high - low) * (torch.tanh(log_std) + 1.0)
        return mean, log_std

    def sample(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised action ``(B, A)`` and its log-probability ``(B,)``."""
        mean, log_std = self(state)
        noise = torch.randn_like(mean)
        raw = mean + log_std.exp() * noise
        action = torch.tanh(raw)
        gaussian = -0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)
        # log |d tanh(u) / du| = 2 (log 2 - u - softplus(-2u)), stable for large |u|.
        squash = 2.0 * (math.log(2.0) - raw - F.softplus(-2.0 * raw))
        return action, (gaussian - squash).sum(-1)

    @torch.no_grad()
    def act(self, state: torch.Tensor, deterministic: bool) -> torch.Tensor:
        """An action ``(B, A)``: the squashed mean, or a sample."""
        if deterministic:
            return torch.tanh(self(state)[0])
        return self.sample(state)[0]


class CriticEnsemble(nn.Module):
    """``E`` Q-networks evaluated together with batched matrix products.

    Layer ``l`` holds weights ``(E, in, out)`` and biases ``(E, 1, out)``, initialised like
    ``nn.Linear``.
    """

    def __init__(self, in_dim: int, hidden: tuple[int, ...], members: int) -> None:
        super().__init__()
        sizes = [in_dim, *hidden, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for a, b in itertools.pairwise(sizes):
            bound = 1.0 / math.sqrt(a)
            self.weights.append(nn.Parameter(torch.empty(members, a, b).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(members, 1, b).uniform_(-bound, bound)))
        self.members = members

    def forward(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q-values ``(E, B)`` of states ``(B, D)`` and actions ``(B, A)``."""
        x = torch.cat([state, action], -1).unsqueeze(0).expand(self.members, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(b, x, w)
            if i < last:
                x = F.relu(x)
        return x.squeeze(-1)


@dataclass
class Batch:
    """A minibatch of transitions: ``state``/``next_state`` ``(B, D)``, ``action``
    ``(B, A)``, ``reward`` ``(B,)`` and ``not_done`` ``(B,)`` (0 where the episode
    terminated; a time-limit truncation keeps bootstrapping)."""

    state: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    next_state: torch.Tensor
    not_done: torch.Tensor


class SAC(nn.Module):
    """Actor, critic ensemble, target critics and the log temperature, with their optimisers.

    ``state_dict()`` holds every network and ``log_alpha``; :meth:`optimizers` the three Adam
    optimisers, for checkpoints.
    """

    def __init__(self, state_dim: int, action_dim: int, config: ExpertConfig) -> None:
        super().__init__()
        self.config = config
        self.actor = Actor(state_dim, action_dim, config.hidden, config.log_std_bounds)
        self.critic = CriticEnsemble(state_dim + action_dim, config.hidden, config.critics)
        self.critic_target = CriticEnsemble(state_dim + action_dim, config.hidden, config.critics)
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic_target.requires_grad_(False)
        self.log_alpha = nn.Parameter(torch.tensor(math.log(config.init_alpha)))
        self.target_entropy = -config.target_entropy_scale * action_dim
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=config.alpha_lr)

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """The optimisers by name (``actor``, ``critic``, ``alpha``)."""
        return {"actor": self.actor_opt, "critic": self.critic_opt, "alpha": self.alpha_opt}

    def update(self, batch: Batch, actor: bool = True) -> dict[str, float]:
        """One gradient step of the critics, the actor and the temperature (with ``actor``
        False, of the critics only: a warm-started actor waits for critics that value it);
        Polyak-average the target critics. Returns the losses and statistics as floats."""
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            next_action, next_logp = self.actor.sample(batch.next_state)
            target_q = self.critic_target(batch.next_state, next_action).min(0).values
            soft = target_q - alpha * next_logp
            target = batch.reward + self.config.gamma * batch.not_done * soft  # (B,)
        q = self.critic(batch.state, batch.action)  # (E, B)
        critic_loss = (q - target.unsqueeze(0)).pow(2).mean(-1).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        stats = {"critic_loss": float(critic_loss.detach()), "q": float(q.detach().mean())}
        if actor:
            stats.update(self._actor_and_alpha_step(batch.state, alpha))
        with torch.no_grad():
            for p, tp in zip(
                self.critic.parameters(), self.critic_target.parameters(), strict=True
            ):
                tp.lerp_(p, self.config.tau)
        return stats

    def _actor_and_alpha_step(self, state: torch.Tensor, alpha: torch.Tensor) -> dict[str, float]:
        """One step of the actor on ``state`` (B, S) and of the temperature."""
        action, logp = self.actor.sample(state)
        self.critic.requires_grad_(False)
        q_pi = self.critic(state, action).min(0).values
        self.critic.requires_grad_(True)
        actor_loss = (alpha * logp - q_pi).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()

        alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()
        return {
            "actor_loss": float(actor_loss.detach()),
            "alpha": float(alpha),
            "entropy": float(-logp.detach().mean()),
        }
