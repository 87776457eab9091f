"""CrossQ (Bhatt et al., ICLR 2024): soft actor-critic without target networks, its critics
batch-renormalised over the current and the next state-action pairs together.

The differences from :class:`.sac.SAC`, each a field of :class:`.config.ExpertConfig`:

- the critics normalise their input and every hidden layer with batch renormalisation
  (:class:`BatchRenorm`), and are wider (``critic_hidden``);
- one critic forward pass takes ``(s, a)`` and ``(s', a' ~ pi(s'))`` concatenated, so both
  halves share the batch statistics; the bootstrap target is the detached second half (no
  target critics, no Polyak averaging);
- the actor and temperature step once every ``policy_delay`` critic steps, on the critics in
  evaluation mode (running statistics);
- Adam's first-moment rate is ``adam_beta1`` (0.5 in the paper).

The actor is :class:`.sac.Actor`, so a CrossQ expert is saved, loaded and rolled out like a
SAC one. Shapes: ``B`` batch, ``D`` state size, ``A`` action size, ``E`` critics, ``H``
hidden units.
"""

from __future__ import annotations

import itertools
import math

import torch
from torch import nn
from torch.nn import functional as F

from founder_gym.experts.config import ExpertConfig
from founder_gym.experts.sac import SAC, Actor, Batch


class BatchRenorm(nn.Module):
    """Batch renormalisation (Ioffe 2017) of ensemble activations ``(E, B, H)``, per member
    and feature.

    In training mode a batch is normalised by its own mean and standard deviation, corrected
    towards the running ones by ``r = clip(std_batch / std_run, 1 / r_max, r_max)`` and
    ``d = clip((mean_batch - mean_run) / std_run, -d_max, d_max)`` (no gradient through
    either); for the first ``warmup`` training calls ``r = 1`` and ``d = 0`` (plain batch
    normalisation) while the running statistics settle. In evaluation mode the running
    statistics alone are used. The running statistics move ``rate`` of the way to each
    batch's.
    """

    def __init__(
        self, members: int, features: int, rate: float, r_max: float, d_max: float, warmup: int
    ) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.ones(members, 1, features))
        self.bias = nn.Parameter(torch.zeros(members, 1, features))
        self.register_buffer("running_mean", torch.zeros(members, 1, features))
        self.register_buffer("running_var", torch.ones(members, 1, features))
        self.register_buffer("calls", torch.zeros((), dtype=torch.long))
        self.rate, self.r_max, self.d_max, self.warmup = rate, r_max, d_max, warmup
        self.eps = 1e-3

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised ``x`` ``(E, B, H)``, scaled and shifted per member and feature."""
        if not self.training:
            y = (x - self.running_mean) / (self.running_var + self.eps).sqrt()
            return y * self.weight + self.bias
        mean = x.mean(1, keepdim=True)
        var = x.var(1, unbiased=False, keepdim=True)
        std = (var + self.eps).sqrt()
        y = (x - mean) / std
        if int(self.calls) >= self.warmup:
            with torch.no_grad():
                run_std = (self.running_var + self.eps).sqrt()
                r = (std / run_std).clamp(1.0 / self.r_max, self.r_max)
                d = ((mean - self.running_mean) / run_std).clamp(-self.d_max, self.d_max)
            y = y * r + d
        with torch.no_grad():
            self.running_mean.lerp_(mean, self.rate)
            self.running_var.lerp_(var, self.rate)
            self.calls += 1
        return y * self.weight + self.bias


class RenormCriticEnsemble(nn.Module):
    """``E`` Q-networks ``x -> BRN -> [Linear -> BRN -> ReLU] * L -> Linear`` (BRN:
    :class:`BatchRenorm`), evaluated together with batched matrix products (weights
    ``(E, in, out)``, biases ``(E, 1, out)``).
    """

    def __init__(self, in_dim: int, hidden: tuple[int, ...], members: int, config: ExpertConfig):
        super().__init__()
        sizes = [in_dim, *hidden, 1]
        renorm = {
            "rate": config.renorm_rate,
            "r_max": config.renorm_r_max,
            "d_max": config.renorm_d_max,
            "warmup": config.renorm_warmup,
        }
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        self.norms = nn.ModuleList([BatchRenorm(members, in_dim, **renorm)])
        for a, b in itertools.pairwise(sizes):
            bound = 1.0 / math.sqrt(a)
            self.weights.append(nn.Parameter(torch.empty(members, a, b).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(members, 1, b).uniform_(-bound, bound)))
        self.norms.extend(BatchRenorm(members, h, **renorm) for h in hidden)
        self.members = members

    def forward(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q-values ``(E, B)`` of states ``(B, D)`` and actions ``(B, A)``."""
        x = torch.cat([state, action], -1).unsqueeze(0).expand(self.members, -1, -1)
        x = self.norms[0](x)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(b, x, w)
            if i < last:
                x = F.relu(self.norms[i + 1](x))
        return x.squeeze(-1)


class CrossQ(nn.Module):
    """Actor, batch-renormalised critic ensemble and the log temperature, with their
    optimisers; the interface of :class:`.sac.SAC` (``actor``, ``log_alpha``,
    :meth:`optimizers`, :meth:`update`).

    ``state_dict()`` holds every network, the renormalisation statistics, ``log_alpha`` and
    the count of critic updates (which sets the actor's delay across a resume).
    """

    def __init__(self, state_dim: int, action_dim: int, config: ExpertConfig) -> None:
        super().__init__()
        self.config = config
        self.actor = Actor(state_dim, action_dim, config.hidden, config.log_std_bounds)
        critic_hidden = config.critic_hidden or config.hidden
        self.critic = RenormCriticEnsemble(
            state_dim + action_dim, critic_hidden, config.critics, config
        )
        self.log_alpha = nn.Parameter(torch.tensor(math.log(config.init_alpha)))
        self.register_buffer("critic_updates", torch.zeros((), dtype=torch.long))
        self.target_entropy = -config.target_entropy_scale * action_dim
        betas = (config.adam_beta1, 0.999)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr, betas=betas)
        self.critic_opt = torch.optim.Adam(
            self.critic.parameters(), lr=config.critic_lr, betas=betas
        )
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=config.alpha_lr, betas=betas)

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """The optimisers by name (``actor``, ``critic``, ``alpha``)."""
        return {"actor": self.actor_opt, "critic": self.critic_opt, "alpha": self.alpha_opt}

    def update(self, batch: Batch, actor: bool = True) -> dict[str, float]:
        """One gradient step of the critics; every ``policy_delay``-th call (and with
        ``actor``) also one of the actor and the temperature. Returns the losses and
        statistics as floats."""
        alpha = self.log_alpha.exp().detach()
        size = batch.state.shape[0]
        with torch.no_grad():
            next_action, next_logp = self.actor.sample(batch.next_state)
        self.critic.train()
        both = self.critic(
            torch.cat([batch.state, batch.next_state]), torch.cat([batch.action, next_action])
        )  # (E, 2B): the batch's pairs, then the next states' with the actor's actions
        q, q_next = both[:, :size], both[:, size:].detach()
        soft = q_next.min(0).values - alpha * next_logp
        target = batch.reward + self.config.gamma * batch.not_done * soft  # (B,)
        critic_loss = (q - target.unsqueeze(0)).pow(2).mean(-1).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self.critic_updates += 1

        stats = {"critic_loss": float(critic_loss.detach()), "q": float(q.detach().mean())}
        if actor and int(self.critic_updates) % self.config.policy_delay == 0:
            stats.update(self._actor_and_alpha_step(batch.state, alpha))
        return stats

    def _actor_and_alpha_step(self, state: torch.Tensor, alpha: torch.Tensor) -> dict[str, float]:
        """SAC's step of the actor on ``state`` (B, D) and of the temperature
        (:meth:`.sac.SAC._actor_and_alpha_step`: the same attributes), against the critics'
        running statistics (evaluation mode)."""
        self.critic.eval()
        try:
            return SAC._actor_and_alpha_step(self, state, alpha)  # type: ignore[arg-type]
        finally:
            self.critic.train()
