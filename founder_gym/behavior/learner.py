"""Goal-conditioned actor-critic learned in the world model's imagination.

One step: start states ``(B,)`` from the encoded dataset, imagine ``H`` steps with the actor
``pi(a | z_t, z_g)``, reward each reached state (``-D(z_t, z_g)`` for FOUNDER, cosine to the
goal for the ablation), lambda-returns from the slow critic, return normalisation by the
5-95 percentile EMA. Continuous actors learn by backpropagating returns through the frozen
world model's dynamics; integer actors (``Discrete``, and ``MultiDiscrete`` with one
categorical per slot) by REINFORCE with the critic as baseline.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import nn

from founder_gym.behavior.config import BehaviorConfig
from founder_gym.behavior.networks import Actor, Critic, Moments, RunningStats, lambda_returns
from founder_gym.common import distributed
from founder_gym.common.actions import ActionSpec
from founder_gym.common.precision import autocast
from founder_gym.common.precision import resolve as resolve_precision
from founder_gym.worldmodel.model import WorldModel
from founder_gym.worldmodel.rssm import State

RewardFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def temporal_distance_reward(distance: nn.Module | None) -> RewardFn:
    """``r = -D(z_t, z_g)`` over features ``(N, H, F)`` and goals ``(N, F)`` -> ``(N, H)``.

    Raises:
        ValueError: no distance predictor.
    """
    if distance is None:
        raise ValueError("the temporal-distance reward needs a trained distance predictor")

    def reward(feat: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return -distance(feat, goal[:, None])

    return reward


def cosine_reward(feat: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """``r = cos(z_t, z_g)`` (FOUNDER w/o TempD), ``(N, H)``."""
    return F.cosine_similarity(feat, goal[:, None].expand_as(feat), dim=-1)


def freeze(module: nn.Module) -> nn.Module:
    """Stop training ``module`` (gradients still flow through it to its inputs)."""
    for p in module.parameters():
        p.requires_grad_(False)
    return module.eval()


class ImaginationLearner(nn.Module):
    """Actor, critic, slow critic and normalisers of one goal-conditioned policy.

    Args:
        feat_size: world-model feature size ``F``.
        actions: the action space (a plain int ``A`` is a box of that size); the actor's
            actions are its model form, ``(N, A)``.
        config: behaviour settings.
        goal_size: size ``G`` of the goal vector (default ``F``: a goal state; WM-CLIP's
            goal is the prompt's VLM embedding).
    """

    def __init__(
        self,
        feat_size: int,
        actions: ActionSpec | int,
        config: BehaviorConfig,
        goal_size: int | None = None,
    ) -> None:
        super().__init__()
        self.config = config
        self.precision = resolve_precision(config.precision)
        self.goal_size = goal_size or feat_size
        self.actor = Actor(feat_size + self.goal_size, actions, config)
        self.critic = Critic(feat_size + self.goal_size, config)
        self.slow_critic = copy.deepcopy(self.critic)
        freeze(self.slow_critic)
        self.moments = Moments(config.return_norm_decay)
        self.reward_stats = RunningStats()
        self.actor_opt = torch.optim.Adam(
            self.actor.parameters(), lr=config.actor_lr, eps=config.eps
        )
        self.critic_opt = torch.optim.Adam(
            self.critic.parameters(), lr=config.critic_lr, eps=config.eps
        )

    def imagine(self, wm: WorldModel, start: State, goal: torch.Tensor) -> dict[str, torch.Tensor]:
        """Roll out ``H`` steps from ``(N,)`` start states toward ``(N, G)`` goals.

        Returns ``feat`` ``(N, H + 1, F)``, ``logp`` and ``entropy`` ``(N, H)``."""
        state, feats, logps, ents = start, [start.feat], [], []
        goal_part = self.actor.goal_part(goal)  # the goal's share of the first layer, once
        for _ in range(self.config.horizon):
            action, logp, ent = self.actor.act_split(state.feat, goal_part)
            state = wm.rssm.img_step(state, action)
            feats.append(state.feat)
            logps.append(logp)
            ents.append(ent)
        return {
            "feat": torch.stack(feats, 1),
            "logp": torch.stack(logps, 1),
            "entropy": torch.stack(ents, 1),
        }

    def train_step(
        self, wm: WorldModel, start: State, goal: torch.Tensor, reward_fn: RewardFn
    ) -> dict[str, float]:
        """One actor and one critic update. ``wm`` and the reward's modules must be frozen."""
        c = self.config
        mixed = autocast(self.precision.precision, goal.device)  # a reusable context
        with mixed:
            traj = self.imagine(wm, start, goal)
            traj = {k: v.float() for k, v in traj.items()}
            feat = traj["feat"]
            reached = feat[:, 1:].contiguous()  # (N, H, F); a strided view slows the heads
            raw_reward = reward_fn(reached, goal).float()
            cont_logits = wm.cont(reached).squeeze(-1).float()
        if c.reward_norm:
            self.reward_stats.update(raw_reward)
            reward = self.reward_stats.normalize(raw_reward)
        else:
            reward = raw_reward
        cont = torch.sigmoid(cont_logits)
        discount = c.gamma * cont
        with mixed:  # critics over concat(z_t, z_g), the goal's first-layer share once per row
            slow = self.slow_critic
            values = slow.twohot.mean(slow.logits_split(feat, slow.goal_part(goal)).float())
        returns = lambda_returns(reward, values, discount, c.lam)
        weight = (
            torch.cumprod(
                torch.cat([torch.ones_like(discount[:, :1]), discount[:, :-1]], 1), 1
            ).detach()
            / c.gamma
        )
        self.moments.update(returns)
        scale = self.moments.scale()
        if self.actor.discrete:
            advantage = ((returns - values[:, :-1]) / scale).detach()
            objective = traj["logp"] * advantage
        else:
            objective = returns / scale
        actor_loss = -(weight * (objective + c.entropy * traj["entropy"])).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        distributed.average_gradients(list(self.actor.parameters()))
        actor_norm = nn.utils.clip_grad_norm_(self.actor.parameters(), c.grad_clip)
        self.actor_opt.step()

        with mixed:
            goal_part = self.critic.goal_part(goal.detach())
            logits = self.critic.logits_split(feat[:, :-1].detach(), goal_part).float()
        critic_loss = (weight * self.critic.twohot.loss(logits, returns.detach())).mean()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        distributed.average_gradients(list(self.critic.parameters()))
        nn.utils.clip_grad_norm_(self.critic.parameters(), c.grad_clip)
        self.critic_opt.step()
        with torch.no_grad():
            for slow, fast in zip(
                self.slow_critic.parameters(), self.critic.parameters(), strict=True
            ):
                slow.lerp_(fast, c.slow_critic_fraction)
        return {
            "actor_loss": float(actor_loss.detach()),
            "critic_loss": float(critic_loss.detach()),
            "reward": float(raw_reward.detach().mean()),
            "return": float(returns.detach().mean()),
            "return_scale": float(scale),
            "entropy": float(traj["entropy"].detach().mean()),
            "actor_grad_norm": float(actor_norm),
        }

    def optimizer_state(self) -> dict:
        return {"actor": self.actor_opt.state_dict(), "critic": self.critic_opt.state_dict()}

    def load_optimizer_state(self, state: dict) -> None:
        self.actor_opt.load_state_dict(state["actor"])
        self.critic_opt.load_state_dict(state["critic"])


def start_states(
    deter: torch.Tensor, probs: torch.Tensor, generator: torch.Generator | None = None
) -> State:
    """RSSM states ``(N,)`` from encoded rows: ``h`` and a one-hot sample of ``s``."""
    flat = probs.float().reshape(-1, probs.shape[-1])
    index = torch.multinomial(flat, 1, generator=generator).reshape(probs.shape[:-1])
    stoch = F.one_hot(index, probs.shape[-1]).float().flatten(1)
    return State(deter.float(), stoch, probs.float().clamp_min(1e-8).log())
