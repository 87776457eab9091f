"""Captions of 8-step clips from privileged simulator state, for training the embedded VLM.

Captions describe what a clip shows in generic words, with paraphrase variety; they never
copy the evaluation prompts of the task table. ``caption_clip(domain, states, rng)`` reads
the clip's stored ``state`` rows (the layout each env documents) and composes: the body,
its posture, height, gait (by the Froude number) and direction, rotation (locomotion);
which object moved and how (kitchen); what the player did (Crafter, from its achievement
counters: :mod:`founder_gym.vlm.captions_crafter`); where the point is (reach).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from founder_gym.vlm.captions_crafter import caption_crafter
from founder_gym.vlm.captions_crafter import pick as _pick

# Thresholds (SI units; angles in radians, angular velocities in rad/s).
# Gaits are told apart by the Froude number Fr = v^2 / (g * leg length), the dimensionless
# speed at which legged animals of any size change gait: walking gives way to running near
# Fr = 0.5 (Alexander, "Optimization and gaits in the locomotion of vertebrates", 1989), so
# a 1 m legged walker runs above about 2.2 m/s and the 0.38 m legged quadruped above 1.4.
GRAVITY = 9.81
RUN_FROUDE = 0.5  # walk -> run transition
BRISK_FROUDE = 0.25  # the faster half of walking speeds
SLOW_FROUDE = 0.1  # below: moving slowly (or backward, when negative)
STILL_FROUDE = 0.02  # below: staying in place
# Leg length (hip to foot, metres) of each body, measured on its MuJoCo model at rest.
LEG_LENGTH: dict[str, float] = {"cheetah": 0.6, "walker": 0.95, "stickman": 0.95, "quadruped": 0.38}
# Column of the forward speed (m/s) in each locomotion domain's state row (the layouts the
# envs document; the planar bodies' is after 2 orientation columns per body and the height).
SPEED_COLUMN: dict[str, int] = {
    "cheetah": 8,
    "walker": 2 * 7 + 2,
    "stickman": 2 * 13 + 2,
    "quadruped": 44,
}
SPIN = 3.0
UPRIGHT = 0.8
INVERTED = -0.5
NOSE_UP = -1.0  # cheetah body pitch (rooty) when rearing up on its back legs
NOSE_DOWN = 1.0
# A cheetah stands on one end when one foot is well up and the other on the floor: the
# cheetah-stand task's bounds (founder_gym.envs.dmc_tasks: high foot >= 1.0 m, margin 0.5;
# low foot <= 0.15 m, margin 0.225), each halfway into its margin.
CHEETAH_HIGH_FOOT = 0.75
CHEETAH_LOW_FOOT = 0.26
KITCHEN_MOVED = 0.02

GENERIC_BODY_FRACTION = 0.3
# Words of manner or quality that a watcher may add to any motion and that no simulator
# state decides ("walking smoothly", "runs clean"). A share of the locomotion captions
# carries one at random, whatever the clip shows, so that the text projection learns to
# ignore them: a prompt's evaluative words then do not pull its embedding off the motion
# it names.
MANNER_FRACTION = 0.3
MANNER_WORDS = (
    "smoothly",
    "cleanly",
    "clean",
    "neatly",
    "nicely",
    "well",
    "properly",
    "gracefully",
    "steadily",
    "with good form",
    "efficiently",
    "naturally",
    "confidently",
    "with skill",
    "in a controlled way",
    "perfectly",
)
GENERIC_BODIES = ("a robot", "the agent", "a body", "the character")
BODIES: dict[str, tuple[str, ...]] = {
    "cheetah": ("a cheetah-like robot", "a two-legged cheetah robot", "the cheetah robot"),
    "walker": ("a two-legged walker", "a bipedal walker robot", "the walker"),
    "stickman": ("a humanoid stick figure", "a stick-figure humanoid", "the stickman"),
    "quadruped": ("a four-legged spider robot", "a quadruped robot", "the spider-like robot"),
}


def _froude(v: float, leg: float) -> float:
    """The Froude number of forward speed ``v`` (m/s) for legs ``leg`` metres long, signed:
    negative when moving backward."""
    return v * abs(v) / (GRAVITY * leg)


def forward_speed(domain: str, states: np.ndarray) -> float:
    """Mean forward speed (m/s) of a locomotion clip's state rows ``(F, D)``."""
    if domain not in SPEED_COLUMN:
        raise ValueError(f"no forward speed in {domain!r} states; domains: {sorted(SPEED_COLUMN)}")
    return float(np.asarray(states)[:, SPEED_COLUMN[domain]].mean())


def _speed_phrase(v: float, leg: float, rng: np.random.Generator) -> str:
    """Words for forward speed ``v`` (m/s) of a body with legs ``leg`` metres long."""
    froude = _froude(v, leg)
    if froude >= RUN_FROUDE:
        return _pick(
            rng,
            (
                "running forward",
                "running fast to the front",
                "sprinting forward",
                "moving forward at high speed",
                "running ahead",
            ),
        )
    if froude >= BRISK_FROUDE:
        return _pick(
            rng, ("walking briskly forward", "striding ahead quickly", "walking at a quick pace")
        )
    if froude >= SLOW_FROUDE:
        return _pick(rng, ("walking forward", "walking ahead", "stepping forward"))
    if froude <= -SLOW_FROUDE:
        return _pick(rng, ("moving backward", "going in reverse", "drifting backwards"))
    if abs(froude) < STILL_FROUDE:
        return _pick(rng, ("staying in place", "not moving much", "holding still"))
    return _pick(rng, ("moving slowly", "shuffling along", "creeping forward"))


def _spin_phrase(w: float, rng: np.random.Generator) -> str | None:
    if w > SPIN:
        return _pick(
            rng, ("rotating forward head over heels", "doing a forward flip", "spinning forward")
        )
    if w < -SPIN:
        return _pick(rng, ("rotating backward", "doing a backflip", "spinning backwards"))
    return None


def _is_still(v: float, leg: float, w: float) -> bool:
    """Whether a body with legs ``leg`` metres long, moving at ``v`` m/s and turning at
    ``w`` rad/s, stays in place (the speed words' "holding still")."""
    return abs(_froude(v, leg)) < STILL_FROUDE and abs(w) <= SPIN


def _posture_phrase(
    upright: float, height: float | None, tall: float, still: bool, rng: np.random.Generator
) -> str:
    """Words for the torso's posture. Only a body that stays in place on its feet is
    "standing" (upright, or bent over at the hips when its height is known): a walker
    striding upright is "upright", so that standing and walking clips do not share their
    posture words (the stand prompts say "standing")."""
    if upright < INVERTED:
        return _pick(rng, ("upside down", "lying on its back", "turned over"))
    if upright > UPRIGHT and (height is None or height > tall):
        if still:
            return _pick(rng, ("standing upright", "standing tall", "balanced on its feet"))
        return _pick(rng, ("upright", "holding its body tall", "with its torso straight"))
    if height is not None and height < 0.5 * tall:
        return _pick(rng, ("lying on the ground", "collapsed on the floor", "down on the ground"))
    if still and height is not None:
        return _pick(rng, ("standing bent over", "standing hunched forward", "bent over in place"))
    return _pick(rng, ("crouched", "bent over", "leaning"))


def _locomotion(
    body: str, posture: str, v: float, leg: float, w: float, rng: np.random.Generator
) -> str:
    # Some captions leave the body out, so that motion words carry meaning of their own
    # (a prompt may name another embodiment than the one in the clip).
    if rng.random() < GENERIC_BODY_FRACTION:
        body = _pick(rng, GENERIC_BODIES)
    parts = [body, posture, _speed_phrase(v, leg, rng)]
    spin = _spin_phrase(w, rng)
    if spin:
        parts[2] = spin
    if rng.random() < MANNER_FRACTION:
        parts[2] = f"{parts[2]} {_pick(rng, MANNER_WORDS)}"
    template = _pick(rng, ("{0}, {1}, {2}", "{0} {2} while {1}", "{0} is {1} and {2}"))
    return template.format(*parts)


@functools.lru_cache(maxsize=1)
def _cheetah_kinematics() -> tuple[Any, Any, list[int]]:
    """dm_control's cheetah model, one ``MjData`` for it and the feet's body ids, loaded
    on the first cheetah caption (other domains never import MuJoCo here)."""
    import mujoco
    from dm_control.suite import cheetah

    model = mujoco.MjModel.from_xml_string(*cheetah.get_model_and_assets())
    return model, mujoco.MjData(model), [model.body("bfoot").id, model.body("ffoot").id]


def cheetah_feet_heights(s: np.ndarray) -> np.ndarray:
    """Heights ``(F, 2)`` of the back and front foot (``bfoot``, ``ffoot`` bodies, as the
    stand task measures them) from cheetah states ``(F, D)`` whose first 8 columns are
    ``qpos[1:]``, by forward kinematics of dm_control's cheetah model."""
    import mujoco

    model, data, feet = _cheetah_kinematics()
    out = np.empty((len(s), 2))
    for i, row in enumerate(s):
        data.qpos[0] = 0.0  # rootx: the horizontal position does not change heights
        data.qpos[1:] = row[: model.nq - 1]
        mujoco.mj_kinematics(model, data)
        out[i] = data.xpos[feet, 2]
    return out


def cheetah_stands(feet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which of feet heights ``(..., 2)`` (back, front; :func:`cheetah_feet_heights`) are a
    stand on the back foot (front foot high) and a handstand (back foot high): two boolean
    arrays ``(...)``, by the captions' thresholds."""
    back, front = feet[..., 0], feet[..., 1]
    on_back = (back < CHEETAH_LOW_FOOT) & (front > CHEETAH_HIGH_FOOT)
    on_front = (front < CHEETAH_LOW_FOOT) & (back > CHEETAH_HIGH_FOOT)
    return on_back, on_front


def _cheetah(s: np.ndarray, rng: np.random.Generator) -> str:
    # state: qpos[1:] = rootz, rooty, 6 joints; qvel = rootx, rootz, rooty, 6 joints
    pitch, v, w = float(s[:, 1].mean()), forward_speed("cheetah", s), float(s[:, 10].mean())
    on_back, on_front = cheetah_stands(cheetah_feet_heights(s).mean(0))
    body = _pick(rng, BODIES["cheetah"])
    if abs(w) > SPIN:
        posture = _pick(rng, ("in the air", "off the ground", "tumbling"))
    elif on_back:
        # what a person watching would say: it stands the way a human stands (the
        # likeness a web-trained VLM knows and these captions otherwise never name)
        posture = _pick(
            rng,
            (
                "upright on its back legs",
                "standing up on its hind legs",
                "balancing vertically",
                "standing upright on its back legs like a person",
                "standing up on its hind legs the way a human does",
            ),
        )
    elif on_front:
        posture = _pick(
            rng,
            (
                "standing up on its front legs",
                "balanced on its front foot, hind legs in the air",
                "upright on its front legs",
                "doing a handstand on its front foot",
            ),
        )
    elif pitch < NOSE_UP:
        posture = _pick(rng, ("rearing up", "tail down, nose in the air", "tipped backward"))
    elif pitch > NOSE_DOWN:
        posture = _pick(rng, ("nose down on its front legs", "tipped forward", "head down"))
    elif abs(np.cos(pitch)) < 0.3 or np.cos(pitch) < INVERTED:
        posture = _pick(rng, ("upside down", "on its back", "flipped over"))
    else:
        # level on both feet it has the outline of a four-legged animal seen from the side
        # (the likeness a watcher names, as the person of its stand on the back foot). Its
        # words name the horizontal body, not a stance: "on both legs" or "on its feet" read
        # as standing, the words of its stand on the back foot.
        posture = _pick(
            rng,
            (
                "with its body horizontal",
                "horizontal",
                "on all fours like a four-legged animal",
                "level, shaped like a four-legged animal",
            ),
        )
    return _locomotion(body, posture, v, LEG_LENGTH["cheetah"], w, rng)


def _planar(
    domain: str, bodies: int, tall: float
) -> Callable[[np.ndarray, np.random.Generator], str]:
    def caption(s: np.ndarray, rng: np.random.Generator) -> str:
        # state: orientations (xx, xz per body), torso height, qvel = rootz, rootx, rooty, ...
        upright = float(s[:, 0].mean())
        height = float(s[:, 2 * bodies].mean())
        v, w = forward_speed(domain, s), float(s[:, 2 * bodies + 3].mean())
        still = _is_still(v, LEG_LENGTH[domain], w)
        posture = _posture_phrase(upright, height, tall, still, rng)
        return _locomotion(_pick(rng, BODIES[domain]), posture, v, LEG_LENGTH[domain], w, rng)

    return caption


def _quadruped(s: np.ndarray, rng: np.random.Generator) -> str:
    # state: egocentric joints (44), torso velocity (3), torso upright (1), imu (6), forces (24)
    v, upright = forward_speed("quadruped", s), float(s[:, 47].mean())
    return _locomotion(
        _pick(rng, BODIES["quadruped"]),
        _posture_phrase(upright, None, 0.0, _is_still(v, LEG_LENGTH["quadruped"], 0.0), rng),
        v,
        LEG_LENGTH["quadruped"],
        0.0,
        rng,
    )


# kitchen state: robot qpos (9), robot qvel (9), object qpos (21) from data.qpos[9:]
_KITCHEN_OBJECTS: dict[str, tuple[slice, Sequence[str], Sequence[str]]] = {
    "microwave": (
        slice(31, 32),
        ("the microwave door swings open", "the robot opens the microwave"),
        ("the microwave door is open", "an open microwave"),
    ),
    "slide": (
        slice(28, 29),
        ("the sliding cabinet door moves", "the robot slides the upper cabinet"),
        ("the slide cabinet is open", "the upper cabinet door slid aside"),
    ),
    "light": (
        slice(26, 28),
        ("the light switch is flipped", "the robot turns the light switch"),
        ("the light is on", "the lamp above the stove is lit"),
    ),
    "burner": (
        slice(20, 22),
        ("the bottom burner knob turns", "the robot twists a stove knob"),
        ("the burner knob is turned", "a stove burner is on"),
    ),
    "kettle": (
        slice(32, 35),
        ("the kettle slides across the stove", "the robot pushes the kettle"),
        ("the kettle has moved", "the kettle sits in a new place"),
    ),
}
_KITCHEN_GOALS: dict[str, np.ndarray] = {
    "microwave": np.array([-0.75]),
    "slide": np.array([0.37]),
    "light": np.array([-0.69, -0.05]),
    "burner": np.array([-0.88, -0.01]),
    "kettle": np.array([-0.23, 0.75, 1.62]),
}
_KITCHEN_START: dict[str, np.ndarray] = {
    "microwave": np.array([0.0]),
    "slide": np.array([0.0]),
    "light": np.array([-0.0002, 0.0]),
    "burner": np.array([0.0, 0.0]),
    "kettle": np.array([-0.269, 0.350, 1.619]),
}


def _kitchen(s: np.ndarray, rng: np.random.Generator) -> str:
    moving, done = [], []
    for name, (cols, moving_words, done_words) in _KITCHEN_OBJECTS.items():
        values = s[:, cols]
        if np.linalg.norm(values[-1] - values[0]) > KITCHEN_MOVED:
            moving.append(_pick(rng, moving_words))
        start, goal = _KITCHEN_START[name], _KITCHEN_GOALS[name]
        if np.linalg.norm(values[-1] - goal) < 0.5 * np.linalg.norm(start - goal):
            done.append(_pick(rng, done_words))
    if moving:
        return _pick(rng, ("{}", "in the kitchen, {}", "a robot arm at the counter: {}")).format(
            " and ".join(moving)
        )
    if done:
        return _pick(rng, ("{}", "the kitchen with {}", "a robot arm near {}")).format(
            " and ".join(done)
        )
    return _pick(
        rng,
        (
            "a robot arm moves around the kitchen counter",
            "the robot arm reaches over the stove",
            "a kitchen robot moving without touching anything",
        ),
    )


REACH_REGION = 0.35  # |coordinate| beyond which the point is at that side of the arena
REACH_STILL = 0.05  # arena units moved over the clip below which the point is still
# Each side's words: as an adjective ("the upper left corner") and as a direction ("up").
REACH_SIDES: dict[str, tuple[tuple[str, ...], str]] = {
    "top": (("top", "upper"), "up"),
    "bottom": (("bottom", "lower"), "down"),
    "left": (("left", "left-hand"), "left"),
    "right": (("right", "right-hand"), "right"),
}
REACH_DOTS = ("an orange dot", "a point", "a small marker", "a dot", "a yellow ball")
REACH_GO = ("go to", "move to", "head for", "get to", "travel to", "reach")  # + place
REACH_TAKE = ("move", "bring", "take", "steer", "push")  # + the dot + to + place
# How people wrap an instruction; the words around it never change where it points.
REACH_POLITE = (
    "{}",
    "{}",
    "{}",
    "please {}",
    "{}, please",
    "{} please",
    "can you {}?",
    "could you {}",
    "try to {}",
    "now {}",
    "I want you to {}",
    "your goal: {}",
)


def _reach_corner(vertical: str, horizontal: str, rng: np.random.Generator) -> str:
    v = _pick(rng, REACH_SIDES[vertical][0])
    h = horizontal if rng.random() < 0.7 else REACH_SIDES[horizontal][0][1]
    up, side = REACH_SIDES[vertical][1], REACH_SIDES[horizontal][1]
    return _pick(
        rng,
        (
            f"the {v} {h} corner",
            f"the {v}-{horizontal} corner",
            f"the {v} {h} of the arena",
            f"the {v} {horizontal} part of the square",
            f"{up} and to the {side}",
            f"{up} {side}",
        ),
    )


def _reach_side(side: str, rng: np.random.Generator) -> str:
    word = _pick(rng, REACH_SIDES[side][0])
    return _pick(
        rng, (f"the {word} side", f"the {word} edge", f"the {side} of the arena", f"{side}")
    )


def _reach(s: np.ndarray, rng: np.random.Generator) -> str:
    """Where the point ends the clip (corner, side or centre, in varied words), as a
    description or as the instruction that clip fulfils."""
    x, y = (float(v) for v in s[-1, :2])
    vertical = "top" if y > REACH_REGION else "bottom" if y < -REACH_REGION else ""
    horizontal = "left" if x < -REACH_REGION else "right" if x > REACH_REGION else ""
    if vertical and horizontal:
        place = _reach_corner(vertical, horizontal, rng)
    elif vertical or horizontal:
        place = _reach_side(vertical or horizontal, rng)
    else:
        place = _pick(
            rng,
            ("the middle of the arena", "the centre", "the center of the square", "the middle"),
        )
    direction = not place.startswith("the")  # "up and to the left", "down right", "left"
    still = np.linalg.norm(s[-1, :2] - s[0, :2]) < REACH_STILL
    dot = _pick(rng, REACH_DOTS)
    the_dot = "the " + dot.split(" ", 1)[1]
    form = int(rng.integers(3))
    if form == 0:  # an instruction the clip fulfils, without an object (or just the place)
        verb = "move" if direction else _pick(rng, REACH_GO)
        text = place if rng.random() < 0.3 else f"{verb} {place}"
        return _pick(rng, REACH_POLITE).format(text)
    if form == 1:  # an instruction with the dot as its object
        text = f"{_pick(rng, REACH_TAKE)} {the_dot} {'' if direction else 'to '}{place}"
        return _pick(rng, REACH_POLITE).format(text)
    if direction:
        return f"{dot} {'sits' if still else 'moves'} {place}"
    where = "in" if place.endswith(("corner", "middle", "centre", "square", "arena")) else "at"
    return f"{dot} {where} {place}" if still else f"{dot} moving, now {where} {place}"


CAPTIONERS: dict[str, Callable[[np.ndarray, np.random.Generator], str]] = {
    "cheetah": _cheetah,
    "walker": _planar("walker", 7, 1.2),
    "stickman": _planar("stickman", 13, 1.15),
    "quadruped": _quadruped,
    "kitchen": _kitchen,
    "crafter": caption_crafter,
    "reach": _reach,
}


def caption_clip(domain: str, states: np.ndarray, rng: np.random.Generator) -> str:
    """A caption of a clip from its privileged states ``(F, D)``.

    Raises:
        ValueError: no captioner for ``domain``, or ``states`` is not 2-D.
    """
    if domain not in CAPTIONERS:
        raise ValueError(f"no captioner for domain {domain!r}; known: {sorted(CAPTIONERS)}")
    states = np.asarray(states, np.float64)
    if states.ndim != 2 or len(states) < 2:
        raise ValueError(f"states must be (F >= 2, D), got shape {states.shape}")
    return CAPTIONERS[domain](states, rng)


MEANING_SEED = 0


def caption_meaning(domain: str, states: np.ndarray) -> str:
    """The clip's caption drawn with a fixed generator: clips whose attributes (body,
    posture, speed, rotation; object and state; player action; point position) are the same
    get the same string (prefixed by the domain: the body is part of the meaning even when
    the caption leaves it out), whatever paraphrases :func:`caption_clip` picks. The
    contrastive loss counts clips of one meaning as positives of each other."""
    return f"{domain}: {caption_clip(domain, states, np.random.default_rng(MEANING_SEED))}"
