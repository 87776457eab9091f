"""Settings of privileged expert training (:mod:`founder_gym.experts.train`).

``ExpertConfig`` holds soft actor-critic's hyper-parameters and the run's bookkeeping;
:data:`TASK_STEPS` is the env-step budget each shipped expert was trained with.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from founder_gym.common.presets import choose

ALGORITHMS = ("sac", "crossq")


def _number_above(value: object, low: float, strict: bool) -> bool:
    """Whether ``value`` is a real number (not a bool) above ``low`` (or at it, when not
    ``strict``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    return value > low if strict else value >= low


@dataclass(frozen=True)
class ExpertConfig:
    """Soft actor-critic on the privileged state.

    Attributes:
        algorithm: ``"sac"`` (:mod:`.sac`) or ``"crossq"`` (:mod:`.crossq`: no target
            critics, batch-renormalised critics; :data:`ALGORITHM_DEFAULTS` holds its
            paper's settings).
        steps: env (agent) steps of the run.
        hidden: hidden layer sizes of the actor and of each critic.
        critics: critics in the ensemble (the target is their minimum).
        batch_size: minibatch size of an update.
        actor_lr, critic_lr, alpha_lr: Adam learning rates.
        gamma: discount.
        tau: Polyak rate of the target critics.
        init_alpha: initial entropy temperature.
        target_entropy_scale: target entropy is ``-scale * action_dim``.
        learning_starts: uniform-random steps before the first update.
        updates_per_step: gradient updates per env step.
        log_std_bounds: range of the actor's log standard deviation.
        checkpoint_every: env steps between resumable checkpoints (replay chunk size).
        snapshots: fractions of ``steps`` at which a permanent expert snapshot is kept
            (policies of increasing competence, for recording a training buffer's spread).
        eval_episodes: episodes of the deterministic policy scored at each snapshot.
        torch_threads: intra-op threads (1: two runs share two cores without contention).
        stop_at: with a value, the policy is also evaluated (and kept) at every checkpoint,
            and the run stops early once two consecutive evaluations reach this normalised
            score; None runs the whole budget.
        train_episode_steps: with a value, training episodes are cut (truncated, so the
            critic bootstraps) after this many steps and the env is reset; evaluations
            always run whole episodes. More resets per sample for tasks whose outcome is
            decided right after the reset. None: the env's episode length.
        tilt_curriculum: the quadruped's training resets start near upright and tilt ever
            more, up to upside down at this fraction of ``steps``; the task's own random
            orientation after it (:mod:`founder_gym.experts.curriculum`). 0: none.
        init_critic_updates: for a run warm-started from another expert's actor
            (``train_expert(init_from=...)``), the first updates train the critics only, so
            that the actor is not pulled by critics that have not yet valued it. The
            ``learning_starts`` steps before them are then acted by that actor, not at random.
        train_move_speed: with a value, training episodes are scored with the task's
            reward at this target speed (m/s) in place of its own (``DMCEnv.set_target_speed``;
            walk and run of walker, stickman and quadruped): a shaped reward whose speed term
            saturates sooner. Evaluations (checkpoints, snapshots, ``expert eval``) always use
            the task's own reward; training returns in the log and TensorBoard are shaped.
        train_low_foot: with a value (``bfoot`` or ``ffoot``), cheetah stand's training
            episodes are scored as a stand on that foot only (``DMCEnv.set_low_foot``; the
            task's own reward takes either foot). Evaluations use the task's own reward.
        train_still_speed: with a value (m/s), cheetah stand's training episodes pay a
            stand that stays within this forward speed more (``DMCEnv.set_still_speed``;
            the task's own reward takes any speed). Evaluations use the task's own reward.
        train_stand_power: with a value, the stickman's training episodes are scored with
            the stand term of its reward raised to this power (``DMCEnv.set_stand_power``):
            a shaped reward that pays an upright gait more than a hunched one at the same
            speed. Evaluations use the task's own reward (power 1).
        init_alpha_warm: the entropy temperature a warm-started run begins with, in place of
            ``init_alpha``: the actor it starts from is near-deterministic, and a cold
            temperature's entropy bonus first makes it random (stickman-run started from
            stickman-walk fell from 0.20 to 0.03 normalized within 10k actor updates at
            0.1); the temperature then adapts to the target entropy as usual.
    """

    algorithm: str = "sac"
    steps: int = 500_000
    hidden: tuple[int, ...] = (256, 256)
    critics: int = 2
    batch_size: int = 256
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    alpha_lr: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005
    init_alpha: float = 0.1
    target_entropy_scale: float = 1.0
    learning_starts: int = 5_000
    updates_per_step: int = 1
    log_std_bounds: tuple[float, float] = (-5.0, 2.0)
    checkpoint_every: int = 25_000
    snapshots: tuple[float, ...] = (0.1, 0.25, 0.5, 1.0)
    eval_episodes: int = 5
    torch_threads: int = 1
    stop_at: float | None = None
    train_episode_steps: int | None = None
    tilt_curriculum: float = 0.0
    init_critic_updates: int = 10_000
    init_alpha_warm: float = 1e-3
    train_move_speed: float | None = None
    train_low_foot: str | None = None
    train_still_speed: float | None = None
    train_stand_power: float | None = None
    critic_hidden: tuple[int, ...] | None = None
    policy_delay: int = 1
    adam_beta1: float = 0.9
    renorm_rate: float = 0.01
    renorm_r_max: float = 3.0
    renorm_d_max: float = 5.0
    renorm_warmup: int = 100_000

    def __post_init__(self) -> None:
        cut = self.train_episode_steps
        if cut is not None and (isinstance(cut, bool) or not isinstance(cut, int) or cut < 1):
            raise ValueError(f"train_episode_steps must be a positive int or None, got {cut!r}")
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"unknown expert algorithm {self.algorithm!r}; known: {ALGORITHMS}")
        for name in (
            "steps",
            "batch_size",
            "critics",
            "checkpoint_every",
            "torch_threads",
            "policy_delay",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        if (
            isinstance(self.init_critic_updates, bool)
            or not isinstance(self.init_critic_updates, int)
            or self.init_critic_updates < 0
        ):
            raise ValueError(
                f"init_critic_updates must be an int >= 0, got {self.init_critic_updates!r}"
            )
        if not 0.0 <= self.tilt_curriculum <= 1.0:
            raise ValueError(f"tilt_curriculum must be in [0, 1], got {self.tilt_curriculum}")
        if not (self.init_alpha > 0 and self.init_alpha_warm > 0):
            raise ValueError(
                f"init_alpha and init_alpha_warm must be > 0, got {self.init_alpha}, "
                f"{self.init_alpha_warm}"
            )
        for name, value, low, what in (
            ("train_move_speed", self.train_move_speed, 0.0, "a positive number"),
            ("stop_at", self.stop_at, 0.0, "a positive normalized score"),
            ("train_stand_power", self.train_stand_power, 1.0, "a number >= 1"),
            ("train_still_speed", self.train_still_speed, 0.0, "a positive number"),
        ):
            if value is not None and not _number_above(value, low, strict=low == 0.0):
                raise ValueError(f"{name} must be {what} or None, got {value!r}")
        if self.train_low_foot not in (None, "bfoot", "ffoot"):
            raise ValueError(
                f"train_low_foot must be 'bfoot', 'ffoot' or None, got {self.train_low_foot!r}"
            )
        if self.learning_starts < 0 or self.updates_per_step < 1:
            raise ValueError(
                f"learning_starts must be >= 0 and updates_per_step >= 1, got "
                f"{self.learning_starts} and {self.updates_per_step}"
            )
        if not self.hidden or any(n < 1 for n in self.hidden):
            raise ValueError(f"hidden must be positive layer sizes, got {self.hidden}")
        if self.critic_hidden is not None and (
            not self.critic_hidden or any(n < 1 for n in self.critic_hidden)
        ):
            raise ValueError(
                f"critic_hidden must be positive layer sizes or None, got {self.critic_hidden}"
            )
        if not (
            0.0 <= self.adam_beta1 < 1.0
            and 0.0 < self.renorm_rate <= 1.0
            and self.renorm_r_max >= 1.0
            and self.renorm_d_max >= 0.0
            and self.renorm_warmup >= 0
        ):
            raise ValueError(
                f"adam_beta1 must be in [0, 1), renorm_rate in (0, 1], renorm_r_max >= 1, "
                f"renorm_d_max >= 0 and renorm_warmup >= 0, got {self.adam_beta1}, "
                f"{self.renorm_rate}, {self.renorm_r_max}, {self.renorm_d_max}, "
                f"{self.renorm_warmup}"
            )
        if not all(0.0 < f <= 1.0 for f in self.snapshots) or list(self.snapshots) != sorted(
            set(self.snapshots)
        ):
            raise ValueError(
                f"snapshots must be increasing fractions in (0, 1], got {self.snapshots}"
            )
        if not 0.0 < self.tau <= 1.0 or not 0.0 <= self.gamma < 1.0:
            raise ValueError(
                f"tau must be in (0, 1] and gamma in [0, 1), got {self.tau}, {self.gamma}"
            )

    def to_json(self) -> dict:
        """The config as plain JSON values."""
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> ExpertConfig:
        """Inverse of :meth:`to_json` (lists back to tuples); unknown keys raise."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown expert config keys {unknown}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**values)


PRESETS: dict[str, ExpertConfig] = {
    # Seconds: the toy reach task in tests.
    "tiny": ExpertConfig(
        steps=3_000,
        hidden=(64, 64),
        batch_size=64,
        learning_starts=500,
        checkpoint_every=1_000,
        eval_episodes=3,
        actor_lr=1e-3,
        critic_lr=1e-3,
    ),
    # 2 CPU cores: the shipped DMC experts (steps per task in TASK_STEPS).
    "small": ExpertConfig(),
    # The usual large-scale SAC on DMC (a GPU).
    "paper": ExpertConfig(steps=1_000_000, hidden=(1024, 1024), batch_size=1024),
}

# Settings an algorithm brings with it (``task_config(..., algorithm=...)``), under the
# task's and the caller's own. CrossQ's are its paper's (Bhatt et al. 2024: learning rate
# 1e-3, Adam beta1 0.5, an actor step every 3 critic steps), except the critic width: 2048
# units there, 256 here. On one core of the 2-core AMD EPYC, beside two one-thread training
# runs, an update (batch 256, the stickman's sizes) took 34 ms at 256 units, 86 ms at 512 and
# 313 ms at 1024, against SAC's 29 ms (benchmarks/expert_updates.py,
# results/issue15/expert_updates_session19.txt).
ALGORITHM_DEFAULTS: dict[str, dict[str, object]] = {
    "sac": {},
    "crossq": {
        "actor_lr": 1e-3,
        "critic_lr": 1e-3,
        "alpha_lr": 1e-3,
        "adam_beta1": 0.5,
        "policy_delay": 3,
        "critic_hidden": (256, 256),
    },
}

# Env steps (500 per episode, action repeat 2) each shipped RL expert was trained for.
TASK_STEPS: dict[str, int] = {
    "cheetah-stand": 100_000,
    "cheetah-run": 500_000,
    "walker-stand": 100_000,
    "walker-walk": 300_000,
    "walker-run": 500_000,
    "quadruped-stand": 200_000,
    "quadruped-walk": 500_000,
    "quadruped-run": 500_000,
    "stickman-stand": 300_000,
    "stickman-walk": 500_000,
    "stickman-run": 500_000,
    "reach-center": 20_000,
    "reach-top-left": 20_000,
    "reach-top-right": 20_000,
    "reach-bottom-left": 20_000,
    "reach-bottom-right": 20_000,
}


# Issue 15's target normalised score of each trained expert (`expert eval`, 10 episodes): a
# shipped expert below it is a partial one, continued by the next run of its task.
TASK_TARGET: dict[str, float] = {
    "cheetah-stand": 0.8,
    "cheetah-run": 0.6,
    "walker-stand": 0.8,
    "walker-walk": 0.8,
    "walker-run": 0.6,
    "quadruped-stand": 0.8,
    "quadruped-walk": 0.8,
    "quadruped-run": 0.6,
    "stickman-stand": 0.6,
    "stickman-walk": 0.4,
    "stickman-run": 0.4,
}

# Normalised score at which a shipped expert's run stopped early (see ExpertConfig.stop_at):
# 0.1 above the targets (0.8 stand/walk, 0.6 run; stickman 0.6/0.4/0.4), so that a
# run ends as soon as it reliably clears its target.
TASK_STOP: dict[str, float] = {
    "cheetah-stand": 0.9,
    "cheetah-run": 0.8,  # trained before the stops were lowered to target + 0.1
    "walker-stand": 0.9,
    "walker-walk": 0.9,
    "walker-run": 0.7,
    "quadruped-stand": 0.9,
    "quadruped-walk": 0.9,
    "quadruped-run": 0.7,
    "stickman-stand": 0.9,  # the bow scored 0.72: a stop at 0.7 ended runs in it
    "stickman-walk": 0.9,  # CrossQ's upright walk: 0.95, 0.98 at 50k, 75k
    "stickman-run": 0.5,
}


# Training-episode cut (ExpertConfig.train_episode_steps) per task. The quadruped is dropped
# at a random orientation at each reset, and whether it ends upright is decided in its first
# ~40 steps: once it lies on its back, no motion we searched rolls it over (results/issue15).
# 150-step training episodes give SAC 3.3x more of those landings per env step than 500.
# Initial-state curriculum (ExpertConfig.tilt_curriculum) per task: the quadruped starts
# near upright and is tilted ever more over the first part of its run. quadruped-stand's
# evaluations (200k budget, half of it the curriculum) jumped from 0.2 to 0.94 within 75k
# steps after the curriculum ended (results/issue15); walk and run (500k budgets) take the
# same 100k-step curriculum, a fifth of their runs.
TASK_TILT_CURRICULUM: dict[str, float] = {
    "quadruped-stand": 0.5,
    "quadruped-walk": 0.2,
    "quadruped-run": 0.2,
}

# Shaped training reward (ExpertConfig.train_move_speed) per task: the target speed (m/s)
# that training episodes are scored at in place of the task's own. quadruped-run at its
# own 5 m/s had settled at 1.1 m/s (0.62 normalized, no faster than the walk expert); at a
# 3 m/s target (a steeper speed term) it went from 0.55 to 0.75 in 125k steps, at 2.25 m/s.
# stickman-run at 4 m/s stayed at 0.31 under SAC; CrossQ with it (and the stand power
# below) reached 0.38 upright in 300k steps from scratch (results/issue15).
TASK_TRAIN_MOVE_SPEED: dict[str, float] = {"quadruped-run": 3.0, "stickman-run": 4.0}

# Shaped training reward (ExpertConfig.train_low_foot) per task: the foot cheetah stand's
# training episodes must stand on. The task's reward takes either foot, and SAC found the
# handstand on the front foot (the expert shipped before 2026-12-18): a pose unlike the
# prompt's "standing on the floor like a human", so the dataset's stand clips did not show
# what the prompt says (results/issue19: the stand goal Q(e_g) decodes to a tipped body).
TASK_TRAIN_LOW_FOOT: dict[str, str] = {"cheetah-stand": "bfoot"}

# Shaped training reward (ExpertConfig.train_still_speed) per task: the forward speed
# (m/s) within which cheetah stand's training episodes count as staying in place. The
# stand expert shipped before 2026-12-21 was trained without it and hopped forward on its
# back foot (a median 1.2 m/s in its dataset, 32% of its clips captioned "running"); the
# one trained from scratch with it stands in place (-0.01 m/s) at 1.02 (results/issue15).
TASK_TRAIN_STILL_SPEED: dict[str, float] = {"cheetah-stand": 0.2}

# Shaped training reward (ExpertConfig.train_stand_power) per task: the power the stickman's
# stand term is raised to in training episodes. SAC kept its bow (stand) and its lean
# (run) under this shaping; CrossQ under it stood upright (results/issue15).
TASK_TRAIN_STAND_POWER: dict[str, float] = {
    "stickman-stand": 3.0,
    "stickman-walk": 3.0,
    "stickman-run": 3.0,
}

# The learner (ExpertConfig.algorithm) each shipped expert was trained with, where not SAC.
# The stickman's three: CrossQ stood (0.99 in 75k steps from scratch) and ran (0.43 at
# 500k) upright, where SAC's best were a bow (0.72 in 275k) and a 46-degree lean (0.31).
TASK_ALGORITHM: dict[str, str] = {
    "stickman-stand": "crossq",
    "stickman-walk": "crossq",
    "stickman-run": "crossq",
}

TASK_TRAIN_EPISODE: dict[str, int] = {
    "quadruped-stand": 150,
    "quadruped-walk": 150,
    "quadruped-run": 150,
}


# Curriculum: the shipped expert whose actor starts a task's run (ExpertConfig's
# init_critic_updates) when the task has no shipped expert of its own yet (a task's own
# shipped, partial expert starts its next run: runs/ does not outlive a session). The
# stickman's run was trained from scratch (`--init-from none`) and its walk started from
# the upright runner (its 225k snapshot): 0.95 normalized within 50k steps (results/issue15).
TASK_INIT: dict[str, str] = {
    "stickman-walk": "stickman-run",
    # the stand run's actor keeps the torso up from the tilts of its curriculum
    "quadruped-walk": "quadruped-stand",
    "quadruped-run": "quadruped-stand",
}


def task_config(task: str, name: str = "small", **overrides: object) -> ExpertConfig:
    """Preset ``name`` with, for the ``small`` preset (the shipped experts'), the task's step
    budget, early-stop score, training-episode cut, tilt curriculum and shaped training
    rewards where it has them, and its learner (:data:`TASK_ALGORITHM`, else SAC). The
    algorithm (the task's or an ``algorithm`` override) brings its
    :data:`ALGORITHM_DEFAULTS`, under the task's settings and the other overrides."""
    given = (
        {
            "steps": TASK_STEPS.get(task),
            "stop_at": TASK_STOP.get(task),
            "train_episode_steps": TASK_TRAIN_EPISODE.get(task),
            "tilt_curriculum": TASK_TILT_CURRICULUM.get(task),
            "train_move_speed": TASK_TRAIN_MOVE_SPEED.get(task),
            "train_low_foot": TASK_TRAIN_LOW_FOOT.get(task),
            "train_still_speed": TASK_TRAIN_STILL_SPEED.get(task),
            "train_stand_power": TASK_TRAIN_STAND_POWER.get(task),
        }
        if name == "small"
        else {}
    )
    algorithm = overrides.get("algorithm") or (
        TASK_ALGORITHM.get(task, "sac") if name == "small" else "sac"
    )
    if algorithm not in ALGORITHM_DEFAULTS:
        raise ValueError(f"unknown expert algorithm {algorithm!r}; known: {ALGORITHMS}")
    chosen = {k: v for k, v in overrides.items() if v is not None}
    given["algorithm"] = algorithm
    return preset(name, **{**ALGORITHM_DEFAULTS[algorithm], **given, **chosen})


def preset(name: str, **overrides: object) -> ExpertConfig:
    """A named preset (``tiny``, ``small``, ``paper``) with fields replaced."""
    return choose(PRESETS, name, "expert", **overrides)
