"""Typed configuration of goal-conditioned behaviour learning in imagination.

Where the defaults come from. The FOUNDER paper says only that it applies "Dreamer-style
actor-critic learning"; it writes the horizon ``H`` and discount ``gamma`` as symbols and
gives no value for them, for lambda or for the optimiser. So:

- ``horizon`` 16 and ``gamma`` 0.99: GenRL's configuration (``imag_horizon: 16`` and
  ``discount: 0.99`` in ``conf/defaults/genrl.yaml`` of mazpie/genrl), whose data, aligner
  and baseline code the paper reuses. DreamerV3 itself imagines 15 steps and discounts with
  ``gamma = 1 - 1/333``, about 0.997 (``imag_horizon: 15``, ``horizon: 333``).
- ``lam`` 0.95: DreamerV3's ``return_lambda``, which GenRL keeps (``discount_lambda: 0.95``).
- learning rates, Adam epsilon, gradient clipping, entropy bonus, critic bins, slow-critic
  EMA rate, return-normalisation decay, actor std range and unimix: DreamerV3's defaults
  (``configs.yaml`` of danijar/dreamerv3, first release, January 2023).
- from the FOUNDER paper: the goal is the mean of ``Q(z | e_g)`` in DMC and Kitchen and a
  sample in Minecraft, re-selected every 8 env steps at rollout (``goal_sample``,
  ``goal_every``; :func:`for_domain` samples for the Minecraft-like domains of
  :data:`SAMPLED_GOAL_DOMAINS` unless the setting is explicit), and the temporal-distance
  rewards are normalised (``reward_norm``), all in its appendix's implementation details; behaviour learning gets at most 50K gradient
  updates (100K in Minecraft), in its experiments section (the ``paper`` preset's
  ``steps``; :data:`DOMAIN_STEPS` gives the Minecraft-like ``crafter`` and ``minedojo``
  domains 100K).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from founder_gym.common.precision import check_precision
from founder_gym.common.presets import choose

REWARDS = ("temporal_distance", "cosine", "wm_clip")
# Domains whose goals are sampled from Q(z | e_g) by default: the paper's Minecraft setting
# (MineDojo) and Crafter, the Minecraft-like grid world.
SAMPLED_GOAL_DOMAINS = ("crafter", "minedojo")


@dataclass(frozen=True)
class BehaviorConfig:
    """Actor, critic and imagination settings.

    Attributes:
        units, layers: actor and critic MLPs over ``concat(z_t, z_g)``.
        horizon: imagined steps per start state.
        gamma, lam: discount and lambda of the lambda-returns.
        actor_lr, critic_lr, eps, grad_clip: Adam.
        entropy: actor entropy bonus.
        squash_entropy: the continuous actor's bonus is the entropy of its tanh-squashed
            action distribution (the one-sample estimate ``-log pi(a)``, as in SAC), which
            penalises actions pinned at the bounds; False (the default): the pre-tanh
            Gaussian's closed-form entropy, blind to saturation. On the cheetah-stand
            policy that collapses to one constant action, True did not change the outcome
            (results/issue19/README.md).
        critic_bins: two-hot bins of the critic (symlog space, ``[-20, 20]``).
        slow_critic_fraction: EMA rate of the slow (target) critic, updated every step.
        return_norm_decay: EMA decay of the 5-95 percentile return range.
        reward: ``temporal_distance`` (-D(z_t, z_g), FOUNDER), ``cosine`` (cosine between
            state and goal features: FOUNDER w/o TempD) or ``wm_clip`` (cosine in VLM space
            between a reverse map of the state and the prompt embedding).
        reward_norm: standardise rewards by running mean and std.
        min_std, max_std: std range of the continuous actor (tanh-squashed Gaussian).
        unimix: uniform mixture of the discrete actor.
        batch_size: start states (encoded dataset rows) per step.
        reset_fraction, reset_window: the share of each batch's start states drawn from
            the first ``reset_window`` steps of the dataset's episodes (the rest uniform
            over all rows). A rollout always begins at an env reset, a state that uniform
            rows hold once per episode. 0 (the default): uniform rows only (0.25 did not
            save the cheetah-stand collapse, results/issue19/README.md).
        goal_sample: sample the goal from Q(z | e_g) per rollout and re-select it every
            ``goal_every`` env steps (the paper's Minecraft choice); False: its mean; None
            (the default): the domain's choice, set by :func:`for_domain` (sampled for
            :data:`SAMPLED_GOAL_DOMAINS`, the mean elsewhere; None left as it is acts as
            the mean).
        goal_every: env steps between goal re-selections at rollout.
        steps, checkpoint_every, log_every, seed: training.
        precision: ``auto`` (bf16 autocast of the imagination and the actor/critic losses
            where this machine runs it faster), ``fp32`` or ``bf16``.
    """

    units: int = 512
    layers: int = 2
    horizon: int = 16
    gamma: float = 0.99
    lam: float = 0.95
    actor_lr: float = 3e-5
    critic_lr: float = 3e-5
    eps: float = 1e-5
    grad_clip: float = 100.0
    entropy: float = 3e-4
    squash_entropy: bool = False
    critic_bins: int = 255
    slow_critic_fraction: float = 0.02
    return_norm_decay: float = 0.99
    reward: str = "temporal_distance"
    reward_norm: bool = True
    min_std: float = 0.1
    max_std: float = 1.0
    unimix: float = 0.01
    batch_size: int = 256
    reset_fraction: float = 0.0
    reset_window: int = 32
    goal_sample: bool | None = None
    goal_every: int = 8
    steps: int = 2000
    checkpoint_every: int = 500
    log_every: int = 50
    seed: int = 0
    precision: str = "auto"

    def __post_init__(self) -> None:
        check_precision(self.precision, "BehaviorConfig.precision")
        for name in ("units", "layers", "horizon", "actor_lr", "critic_lr", "batch_size", "steps"):
            if getattr(self, name) <= 0:
                raise ValueError(f"BehaviorConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("gamma", "lam", "slow_critic_fraction", "return_norm_decay"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(
                    f"BehaviorConfig.{name} must be in (0, 1], got {getattr(self, name)!r}"
                )
        if self.reward not in REWARDS:
            raise ValueError(f"BehaviorConfig.reward must be one of {REWARDS}, got {self.reward!r}")
        if not 0 < self.min_std < self.max_std:
            raise ValueError(f"need 0 < min_std < max_std, got {self.min_std}, {self.max_std}")
        if self.goal_sample not in (None, True, False):
            raise ValueError(
                f"BehaviorConfig.goal_sample must be True, False or None, got {self.goal_sample!r}"
            )
        if not 0.0 <= self.reset_fraction <= 1.0 or self.reset_window < 1:
            raise ValueError(
                "BehaviorConfig.reset_fraction must be in [0, 1] and reset_window >= 1, got "
                f"{self.reset_fraction!r}, {self.reset_window!r}"
            )
        if self.goal_every < 1 or self.critic_bins < 2:
            raise ValueError("goal_every must be >= 1 and critic_bins >= 2")


PRESETS: dict[str, BehaviorConfig] = {
    "tiny": BehaviorConfig(
        units=64,
        layers=2,
        horizon=15,  # DreamerV3's; 8 imagined steps moved the reach point too little
        actor_lr=1e-3,
        critic_lr=1e-3,
        critic_bins=41,
        batch_size=64,
        steps=300,
        checkpoint_every=100,
        log_every=20,
        entropy=1e-3,
    ),
    # 64 start states x 16 imagined steps: about 1 s per step on one CPU core (a batch
    # of 256 takes 4 s); the higher learning rate suits the short CPU budgets.
    "small": BehaviorConfig(units=256, actor_lr=3e-4, critic_lr=3e-4, batch_size=64, steps=2000),
    "paper": BehaviorConfig(
        units=1024, layers=4, batch_size=1024, steps=50_000, checkpoint_every=5000
    ),
}


# Behaviour budgets that depend on the domain: the paper gives Minecraft 100K updates (50K
# elsewhere); Crafter and MineDojo are this library's Minecraft-like domains (the same that
# sample their goals, SAMPLED_GOAL_DOMAINS).
MINECRAFT_LIKE_DOMAINS = SAMPLED_GOAL_DOMAINS
DOMAIN_STEPS: dict[str, dict[str, int]] = {
    "paper": {domain: 100_000 for domain in MINECRAFT_LIKE_DOMAINS},
}


def for_domain(config: BehaviorConfig, domain: str) -> BehaviorConfig:
    """``config`` with the domain's goal sampling where ``goal_sample`` is None (an explicit
    True or False wins): sampled in :data:`SAMPLED_GOAL_DOMAINS`, the mean elsewhere."""
    if config.goal_sample is not None:
        return config
    return replace(config, goal_sample=domain in SAMPLED_GOAL_DOMAINS)


def preset(name: str, domain: str | None = None, **overrides: Any) -> BehaviorConfig:
    """The behaviour config of preset ``name`` with fields replaced; with ``domain``, the
    preset's budget for that domain (:data:`DOMAIN_STEPS`) unless ``steps`` is given.

    Raises:
        ValueError: unknown preset or field.
    """
    steps = DOMAIN_STEPS.get(name, {}).get(domain or "")
    if steps is not None and overrides.get("steps") is None:
        overrides = {**overrides, "steps": steps}
    return choose(PRESETS, name, "behaviour", **overrides)


@dataclass(frozen=True)
class UniversalConfig:
    """Goals of the universal policy: one actor-critic for every prompt.

    A start state's goal is drawn from the encoded dataset: a future state of its own
    episode (hindsight, ``1..max_future`` steps ahead, clipped at the episode's end), a state
    of another episode, or ``Q(e)`` of a random dataset clip's VLM embedding (so the policy
    also sees goals from the mapping's own distribution, which is where prompts land). The
    three fractions must sum to 1. The actor-critic's settings are the behaviour config's,
    trained for ``steps`` (it must cover every goal, so it gets more steps than one prompt).

    Attributes:
        hindsight, other, mapped: the goal mix.
        max_future: the farthest hindsight goal, in env steps.
        steps: gradient steps of the universal policy.
    """

    hindsight: float = 0.4
    other: float = 0.3
    mapped: float = 0.3
    max_future: int = 64
    steps: int = 6000

    def __post_init__(self) -> None:
        fractions = (self.hindsight, self.other, self.mapped)
        if any(f < 0 for f in fractions) or abs(sum(fractions) - 1.0) > 1e-6:
            raise ValueError(
                "UniversalConfig hindsight, other and mapped must be >= 0 and sum to 1, "
                f"got {fractions}"
            )
        for name in ("max_future", "steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"UniversalConfig.{name} must be a positive int, got {value!r}")


UNIVERSAL_PRESETS: dict[str, UniversalConfig] = {
    "tiny": UniversalConfig(max_future=32, steps=900),
    "small": UniversalConfig(steps=6000),
    # Twice the paper's per-prompt budget of 50K updates: one policy for every goal.
    "paper": UniversalConfig(steps=100_000),
}


def universal_preset(name: str, **overrides: Any) -> UniversalConfig:
    """The universal-policy config of preset ``name`` with fields replaced.

    Raises:
        ValueError: unknown preset or field.
    """
    return choose(UNIVERSAL_PRESETS, name, "universal behaviour", **overrides)
