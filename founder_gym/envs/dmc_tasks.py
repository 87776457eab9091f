"""The paper's DMC locomotion tasks as dm_control environments.

dm_control provides walker stand/walk/run, cheetah run and quadruped walk/run. The other
tasks of the FOUNDER paper are defined here on dm_control's own models:

- cheetah stand (on one foot, the other high: on the back foot like a human, or a
  handstand on the front foot):
  ``tol(highest foot z, [1.0, inf), margin 0.5) * tol(lowest foot z, (-inf, 0.15], margin 0.225)``
  with the default gaussian sigmoid, feet = ``bfoot`` and ``ffoot`` bodies.
- cheetah flip: ``tol(L_y, [5, inf), margin 5, value_at_margin 0, linear)``, ``L_y`` the
  angular momentum of the torso subtree about y.
- walker flip: ``standing * (5 * tol(L_y, [5, inf), margin 5, 0, linear) + 1) / 6`` with
  walker's own ``standing`` term.
- quadruped stand: ``(1 + torso_upright) / 2``.
- stickman stand/walk/run/flip: :mod:`founder_gym.envs.stickman`.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from dm_control.rl import control
from dm_control.suite import cheetah, quadruped, walker
from dm_control.utils import rewards

from founder_gym.envs import stickman

SPIN_SPEED = 5.0
CHEETAH_STAND_HIGH_FOOT = 1.0
CHEETAH_STAND_LOW_FOOT = 0.15
CHEETAH_FEET = ("bfoot", "ffoot")
# Shaped training reward of a still stand (CheetahStand.still_speed): beyond the bound the
# stillness term falls off over this margin (m/s; gaussian, 0.1 at the margin), and a
# stand at any speed keeps this share of its reward.
CHEETAH_STILL_MARGIN = 1.0
CHEETAH_MOVING_SHARE = 0.5


def _spin(angular_momentum_y: float) -> float:
    return rewards.tolerance(
        angular_momentum_y,
        bounds=(SPIN_SPEED, float("inf")),
        margin=SPIN_SPEED,
        value_at_margin=0,
        sigmoid="linear",
    )


class CheetahStand(cheetah.Cheetah):
    """Cheetah balancing upright on one foot, the other high.

    The task's reward takes the higher and the lower of the two feet, so a stand on the back
    foot (nose up, like a human) and a handstand on the front foot score alike. ``low_foot``
    (``bfoot`` or ``ffoot``; :meth:`DMCEnv.set_low_foot`) makes it that foot's stand only:
    a shaped training reward for the experts, whose stand should show what the prompt says.
    ``still_speed`` (m/s; :meth:`DMCEnv.set_still_speed`) pays a stand that stays in place
    more: the reward is multiplied by ``s + (1 - s) * tol(v_x, [-still_speed, still_speed],
    margin CHEETAH_STILL_MARGIN)`` with ``s = CHEETAH_MOVING_SHARE`` (a shaped training
    reward too; the task's own reward does not read the speed).
    """

    low_foot: str | None = None
    still_speed: float | None = None

    def get_reward(self, physics: cheetah.Physics) -> float:
        feet_z = physics.named.data.xpos[["bfoot", "ffoot"], "z"]
        if self.low_foot is None:
            top, bottom = float(feet_z.max()), float(feet_z.min())
        else:
            low = CHEETAH_FEET.index(self.low_foot)
            top, bottom = float(feet_z[1 - low]), float(feet_z[low])
        high = rewards.tolerance(
            top,
            bounds=(CHEETAH_STAND_HIGH_FOOT, float("inf")),
            margin=CHEETAH_STAND_HIGH_FOOT / 2,
        )
        low = rewards.tolerance(
            bottom,
            bounds=(-float("inf"), CHEETAH_STAND_LOW_FOOT),
            margin=1.5 * CHEETAH_STAND_LOW_FOOT,
        )
        if self.still_speed is None:
            return float(high * low)
        still = rewards.tolerance(
            physics.speed(),
            bounds=(-self.still_speed, self.still_speed),
            margin=CHEETAH_STILL_MARGIN,
        )
        return float(high * low * (CHEETAH_MOVING_SHARE + (1 - CHEETAH_MOVING_SHARE) * still))


class CheetahFlip(cheetah.Cheetah):
    """Cheetah spinning about the y axis."""

    def get_reward(self, physics: cheetah.Physics) -> float:
        return float(_spin(physics.named.data.subtree_angmom["torso"][1]))


class WalkerFlip(walker.PlanarWalker):
    """Walker spinning about the y axis while keeping height."""

    def __init__(self, random=None) -> None:
        super().__init__(move_speed=0, random=random)

    def get_reward(self, physics: walker.Physics) -> float:
        stand_reward = super().get_reward(physics)  # move_speed 0: the standing term alone
        spin = _spin(physics.named.data.subtree_angmom["torso"][1])
        return float(stand_reward * (5 * spin + 1) / 6)


class QuadrupedStand(quadruped.Move):
    """Quadruped keeping its torso upright."""

    def __init__(self, random=None) -> None:
        super().__init__(desired_speed=0, random=random)

    def get_reward(self, physics: quadruped.Physics) -> float:
        return float((1 + physics.torso_upright()) / 2)


def _cheetah(task_cls: type[cheetah.Cheetah]) -> Callable[..., control.Environment]:
    def build(random=None) -> control.Environment:
        physics = cheetah.Physics.from_xml_string(*cheetah.get_model_and_assets())
        return control.Environment(
            physics, task_cls(random=random), time_limit=cheetah._DEFAULT_TIME_LIMIT
        )

    return build


def _walker_flip(random=None) -> control.Environment:
    physics = walker.Physics.from_xml_string(*walker.get_model_and_assets())
    return control.Environment(
        physics,
        WalkerFlip(random=random),
        time_limit=walker._DEFAULT_TIME_LIMIT,
        control_timestep=walker._CONTROL_TIMESTEP,
    )


def _quadruped_stand(random=None) -> control.Environment:
    physics = quadruped.Physics.from_xml_string(quadruped.make_model(), quadruped.common.ASSETS)
    return control.Environment(
        physics,
        QuadrupedStand(random=random),
        time_limit=quadruped._DEFAULT_TIME_LIMIT,
        control_timestep=quadruped._CONTROL_TIMESTEP,
    )


BUILDERS: dict[tuple[str, str], Callable[..., control.Environment]] = {
    ("cheetah", "stand"): _cheetah(CheetahStand),
    ("cheetah", "run"): cheetah.run,
    ("cheetah", "flip"): _cheetah(CheetahFlip),
    ("walker", "stand"): walker.stand,
    ("walker", "walk"): walker.walk,
    ("walker", "run"): walker.run,
    ("walker", "flip"): _walker_flip,
    ("quadruped", "stand"): _quadruped_stand,
    ("quadruped", "walk"): quadruped.walk,
    ("quadruped", "run"): quadruped.run,
    **{("stickman", t): partial(stickman.make, t) for t in ("stand", "walk", "run", "flip")},
}

CAMERAS: dict[str, int] = {"cheetah": 0, "walker": 0, "stickman": 0, "quadruped": 2}


def make_dmc(domain: str, task: str, random=None) -> control.Environment:
    """Build one of the paper's DMC tasks as a dm_control environment.

    Raises:
        ValueError: unknown domain/task pair.
    """
    if (domain, task) not in BUILDERS:
        known = ", ".join(f"{d}-{t}" for d, t in BUILDERS)
        raise ValueError(f"unknown DMC task {domain}-{task}; known: {known}")
    return BUILDERS[(domain, task)](random=random)
