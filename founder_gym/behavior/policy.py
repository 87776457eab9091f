"""Acting in a real environment with a policy learned in imagination.

The policy filters the world-model state from the observations (posterior step on each new
image, with the previous action) and acts toward a goal that is re-selected every
``goal_every`` steps (a fresh sample when goals are sampled, else the same mean goal).
The recurrent state travels as numpy arrays, in and out, the way stable-baselines3's
``predict(observation, state, episode_start, deterministic)`` carries an LSTM's state.

A universal policy is told each env's goal at every step (:class:`GoalRequest`: a key per
env and the goal function of each key); an env whose key changes gets its new goal at once.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import torch

from founder_gym.behavior.networks import Actor
from founder_gym.worldmodel.model import WorldModel
from founder_gym.worldmodel.rssm import State

PolicyState = tuple[np.ndarray, ...]  # deter, stoch, previous action, step, goal, goal key
GoalFn = Callable[[int, torch.Generator], torch.Tensor]


@dataclass(frozen=True)
class GoalRequest:
    """Per-env goals of a universal policy.

    Attributes:
        keys: int64 ``(N,)`` the goal (prompt) of each env, as a key.
        goal_fns: ``key -> (n, generator) -> (n, F)`` goals of each key in ``keys``.
    """

    keys: np.ndarray
    goal_fns: Mapping[int, GoalFn]


class GoalPolicy:
    """``act(images, state, episode_start)`` for ``N`` parallel episodes.

    Args:
        wm: the world model.
        actor: the goal-conditioned actor.
        goal_fn: ``(n, generator) -> (n, F)`` goals (mean or sampled); None for a universal
            policy, whose goals come with each :meth:`act` call.
        goal_every: steps between goal re-selections.
        seed: seed of the goal, latent and action samples: one ``torch.Generator`` draws
            them all, so a stochastic rollout depends on the seed and the inputs only,
            never on torch's global RNG.
    """

    def __init__(
        self,
        wm: WorldModel,
        actor: Actor,
        goal_fn: GoalFn | None,
        goal_every: int,
        seed: int = 0,
    ) -> None:
        if actor.action_dim != wm.action_dim:
            raise ValueError(
                f"the actor's actions ({actor.actions.describe()}) do not fit the world "
                f"model's action size {wm.action_dim}"
            )
        self.wm, self.actor, self.goal_fn = wm.eval(), actor.eval(), goal_fn
        self.goal_every = goal_every
        self.actions = actor.actions
        self.generator = torch.Generator().manual_seed(seed)

    def initial_state(self, n: int) -> PolicyState:
        c = self.wm.config
        if self.goal_fn is None:
            goal = np.zeros((n, self.actor_goal_size), np.float32)
        else:
            goal = self.goal_fn(n, self.generator).detach().numpy().astype(np.float32)
        return (
            np.zeros((n, c.deter), np.float32),
            np.zeros((n, c.stoch_size), np.float32),
            np.zeros((n, self.wm.action_dim), np.float32),
            np.zeros(n, np.int64),
            goal,
            np.zeros(n, np.int64),
        )

    @property
    def actor_goal_size(self) -> int:
        """``G``: the actor's input is ``concat(z_t (F), goal (G))``."""
        return self.actor.net[0].in_features - self.wm.config.feat_size

    def _new_goals(
        self, goal: np.ndarray, regoal: np.ndarray, request: GoalRequest | None
    ) -> np.ndarray:
        """``goal`` with fresh goals where ``regoal`` is set (grouped by key)."""
        if not regoal.any():
            return goal
        if request is None:
            if self.goal_fn is None:
                raise ValueError("a universal policy needs each env's goal (a GoalRequest)")
            goal[regoal] = self.goal_fn(int(regoal.sum()), self.generator).numpy()
            return goal
        for key in np.unique(request.keys[regoal]):
            rows = regoal & (request.keys == key)
            goal[rows] = request.goal_fns[int(key)](int(rows.sum()), self.generator).numpy()
        return goal

    @torch.no_grad()
    def act(
        self,
        images: np.ndarray,
        state: PolicyState | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
        goals: GoalRequest | None = None,
    ) -> tuple[np.ndarray, PolicyState]:
        """Actions for uint8 ``(N, S, S, 3)`` images; returns ``(actions, next state)``.

        Actions are the env's raw form: float32 ``(N, A)`` (``Box``), int64 ``(N,)``
        (``Discrete``) or int64 ``(N, K)`` (``MultiDiscrete``).

        ``deterministic``: the actor's mode and the posterior's mode (no sampling at all).
        ``goals``: each env's goal (a universal policy); an env whose key differs from the
        state's gets a new goal now, whatever its step."""
        images = np.asarray(images)
        if images.ndim == 3:
            images = images[None]
        n = len(images)
        if state is None:
            state = self.initial_state(n)
            episode_start = np.ones(n, bool)
        if len(state) != 6:
            raise ValueError(f"a policy state has 6 arrays, got {len(state)}")
        deter, stoch, prev_action, steps, goal, keys = (np.array(x) for x in state)
        first = np.ones(n, bool) if episode_start is None else np.asarray(episode_start, bool)
        steps = np.where(first, 0, steps)
        regoal = (steps % self.goal_every == 0) | first
        if goals is not None:
            regoal |= goals.keys != keys
            keys = np.asarray(goals.keys, np.int64).copy()
        goal = self._new_goals(goal, regoal, goals)
        prev = State(
            torch.from_numpy(deter),
            torch.from_numpy(stoch),
            torch.zeros(n, self.wm.config.stoch, self.wm.config.classes),
        )
        embed = self.wm.embed(torch.from_numpy(images)[:, None])[:, 0]
        post, _ = self.wm.rssm.obs_step(
            prev,
            torch.from_numpy(prev_action),
            embed,
            torch.from_numpy(first),
            sample=not deterministic,
            generator=self.generator,
        )
        goal_t = torch.from_numpy(goal)
        action, _, _ = self.actor(
            torch.cat([post.feat, goal_t], -1),
            deterministic=deterministic,
            generator=self.generator,
        )
        out = self.actions.from_model(action.detach().numpy())
        model_action = self.actions.to_model(out)  # exact one-hots (no straight-through residue)
        next_state = (
            post.deter.numpy(),
            post.stoch.detach().numpy(),
            model_action,
            steps + 1,
            goal,
            keys,
        )
        return out, next_state
