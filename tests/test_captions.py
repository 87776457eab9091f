"""Captions from privileged state: the right words for known states, variety, no task prompts."""

import re

import numpy as np
import pytest

from founder_gym.tasks import TASKS
from founder_gym.vlm.captions import caption_clip, caption_meaning, cheetah_feet_heights


def _cheetah(pitch=0.0, speed=0.0, spin=0.0):
    s = np.zeros((8, 17))
    s[:, 1], s[:, 8], s[:, 10] = pitch, speed, spin
    return s


def _walker(upright=1.0, height=1.3, speed=0.0, spin=0.0):
    s = np.zeros((8, 24))
    s[:, 0], s[:, 14], s[:, 16], s[:, 17] = upright, height, speed, spin
    return s


@pytest.mark.parametrize(
    ("domain", "states", "words"),
    [
        ("cheetah", _cheetah(pitch=-1.5), ("back legs", "hind legs", "vertically")),
        ("cheetah", _cheetah(speed=6.0), ("running", "sprinting", "high speed")),
        ("cheetah", _cheetah(spin=8.0), ("flip", "rotating", "spinning")),
        (
            "walker",
            _walker(upright=-0.9, height=0.2),
            ("upside down", "on its back", "turned over"),
        ),
        ("walker", _walker(speed=1.2), ("walking forward", "walking ahead", "stepping forward")),
        ("walker", _walker(speed=2.0), ("walking briskly", "striding", "quick pace")),
        ("walker", _walker(speed=4.0), ("running", "sprinting", "high speed")),
        ("walker", _walker(spin=-6.0), ("backflip", "backward")),
    ],
)
def test_locomotion_words(domain, states, words):
    rng = np.random.default_rng(0)
    for _ in range(10):
        text = caption_clip(domain, states, rng)
        assert any(w in text for w in words), text


def _quadruped(speed=0.0):
    s = np.zeros((8, 78))
    s[:, 44], s[:, 47] = speed, 1.0
    return s


def test_gait_words_follow_the_froude_number_of_each_body():
    """The same speed is a run for the short-legged quadruped and a walk for the walker."""
    rng = np.random.default_rng(0)
    for _ in range(10):
        assert re.search(
            r"running|sprinting|high speed", caption_clip("quadruped", _quadruped(1.6), rng)
        )
        assert re.search(
            r"walking|striding|stepping", caption_clip("walker", _walker(speed=1.6), rng)
        )
    assert caption_meaning("walker", _walker(speed=1.6)) != caption_meaning(
        "walker", _walker(speed=2.5)
    )


def test_only_a_body_that_stays_in_place_is_standing():
    """An upright walker, stickman or quadruped on the move is "upright", never "standing":
    the stand prompts say "standing", and walking clips must not share the word."""
    rng = np.random.default_rng(0)
    moving = [("walker", _walker(speed=1.5)), ("quadruped", _quadruped(1.0))]
    still = [("walker", _walker()), ("quadruped", _quadruped(0.0))]
    for _ in range(20):
        for domain, states in moving:
            assert "standing" not in caption_clip(domain, states, rng)
    standing = [
        "standing" in caption_clip(domain, states, rng)
        for _ in range(20)
        for domain, states in still
    ]
    assert 0 < sum(standing) < len(standing)  # a paraphrase among others
    # a walker bent over at the hips stands when it stays in place, not when it moves
    bowing = _walker(upright=0.1, height=1.0)
    assert any("standing" in caption_clip("walker", bowing, rng) for _ in range(20))
    bent_moving = _walker(upright=0.1, height=1.0, speed=1.5)
    assert not any("standing" in caption_clip("walker", bent_moving, rng) for _ in range(20))


def _cheetah_on_one_end(pitch):
    s = _cheetah(pitch=pitch)
    s[:, 0] = 0.1 - cheetah_feet_heights(s).min(1)  # rootz: the lower foot on the floor
    return s


def test_cheetah_standing_on_either_end_is_told_by_its_feet():
    rng = np.random.default_rng(0)
    front = _cheetah_on_one_end(1.3)  # nose down: back foot up, front foot on the floor
    back, front_feet = cheetah_feet_heights(front).mean(0)
    assert back > 0.75 and front_feet < 0.26
    for _ in range(10):
        assert "front" in caption_clip("cheetah", front, rng)
        assert re.search(
            "back legs|hind legs|vertically",
            caption_clip("cheetah", _cheetah_on_one_end(-1.3), rng),
        )
    level = caption_clip("cheetah", _cheetah(), rng)
    assert not re.search("standing up|upright on", level), level
    # a stand on the back foot is sometimes likened to a person's, a handstand never
    back_stand = [caption_clip("cheetah", _cheetah_on_one_end(-1.3), rng) for _ in range(60)]
    assert any(re.search("person|human", t) for t in back_stand), back_stand
    handstand = [caption_clip("cheetah", front, rng) for _ in range(60)]
    assert not any(re.search("person|human", t) for t in handstand), handstand
    assert any("handstand" in t for t in handstand), handstand
    # level on both feet it is sometimes likened to a four-legged animal, on one end never
    levels = [caption_clip("cheetah", _cheetah(), rng) for _ in range(60)]
    assert any("four-legged animal" in t for t in levels), levels
    # and named by its horizontal body, never with a stance's words
    assert not any(re.search(r"\blegs\b|\bfeet\b|stand", t) for t in levels), levels
    assert not any("animal" in t for t in back_stand + handstand)


def test_reach_and_crafter_and_kitchen():
    rng = np.random.default_rng(0)
    corner = np.tile([-0.8, 0.8], (8, 1))
    texts = [caption_clip("reach", corner, rng) for _ in range(20)]
    for text in texts:  # the place in one of its wordings, never another place
        assert re.search(r"(top|upper)[ -]left|up (and to the )?left", text), text
        assert not re.search(r"right|bottom|lower|down|middle|cent", text), text
    assert len(set(texts)) >= 10  # many paraphrases of one meaning
    middle = caption_clip("reach", np.zeros((8, 2)), rng)
    assert re.search(r"middle|cent(re|er)", middle), middle
    rng = np.random.default_rng(0)
    crafter = np.zeros((8, 22))
    crafter[:, 20] = 1.0  # daylight
    crafter[-1, 5] = 1  # wood +1
    assert any(w in caption_clip("crafter", crafter, rng) for w in ("wood", "tree", "logs"))
    crafter[-1, 5] = -2  # wood spent with no tool made: a table was placed
    assert "table" in caption_clip("crafter", crafter, rng)
    crafter[-1, 13] = 1  # ... unless a wooden sword came of it
    assert "table" not in caption_clip("crafter", crafter, rng)
    kitchen = np.zeros((8, 59))
    kitchen[:, 31] = np.linspace(0, -0.7, 8)  # microwave door opening
    assert "microwave" in caption_clip("kitchen", kitchen, rng)


def test_variety_and_no_evaluation_prompts():
    rng = np.random.default_rng(1)
    texts = {caption_clip("cheetah", _cheetah(pitch=-1.5), rng) for _ in range(40)}
    assert len(texts) >= 5
    prompts = {spec.prompt for spec in TASKS.values()}
    assert not texts & prompts
    with pytest.raises(ValueError, match="no captioner"):
        caption_clip("dog", np.zeros((8, 3)), rng)


def test_meaning_ignores_paraphrases_but_not_attributes():
    fast, still = _cheetah(speed=8.0), _cheetah(speed=0.0)
    texts = {caption_clip("cheetah", fast, np.random.default_rng(s)) for s in range(20)}
    assert len(texts) > 3  # paraphrases differ ...
    assert caption_meaning("cheetah", fast) == caption_meaning(
        "cheetah", fast.copy()
    )  # ... meaning not
    assert caption_meaning("cheetah", fast) != caption_meaning("cheetah", still)
    assert caption_meaning("cheetah", fast).startswith("cheetah: ")


def test_crafter_deeds_come_from_achievement_counters_when_recorded():
    """A drink with a full bar changes no inventory count: the counter still tells it."""
    from founder_gym.envs.crafter import ACHIEVEMENT_NAMES, ITEM_NAMES, STATE_EXTRAS
    from founder_gym.vlm import captions_crafter

    assert captions_crafter._CRAFTER_ITEMS == ITEM_NAMES
    assert captions_crafter._CRAFTER_ACHIEVEMENTS == ACHIEVEMENT_NAMES
    assert captions_crafter._CRAFTER_EXTRAS == STATE_EXTRAS
    rng = np.random.default_rng(0)
    s = np.zeros((8, len(ITEM_NAMES) + STATE_EXTRAS + len(ACHIEVEMENT_NAMES)))
    s[:, len(ITEM_NAMES) + 4] = 1.0  # daylight
    s[:, ITEM_NAMES.index("drink")] = 9  # full, before and after
    first = len(ITEM_NAMES) + STATE_EXTRAS
    s[-1, first + ACHIEVEMENT_NAMES.index("collect_drink")] = 1
    assert re.search("drink|quench", caption_clip("crafter", s, rng))
    s[-1, first + ACHIEVEMENT_NAMES.index("collect_drink")] = 0
    s[-1, first + ACHIEVEMENT_NAMES.index("defeat_zombie")] = 1
    for _ in range(5):
        assert re.search("zombie|monster", caption_clip("crafter", s, rng))


def test_manner_words_come_with_any_motion_at_random():
    """A share of the locomotion captions carries a manner word ("smoothly", "clean"), as
    often for a standing clip as for a running one: no state decides them."""
    from founder_gym.vlm.captions import MANNER_FRACTION, MANNER_WORDS

    def share(states) -> float:
        rng = np.random.default_rng(3)
        texts = [caption_clip("walker", states, rng) for _ in range(400)]
        return np.mean([any(re.search(rf"\b{w}\b", t) for w in MANNER_WORDS) for t in texts])

    for states in (_walker(speed=4.0), _walker(speed=0.0)):
        assert abs(share(states) - MANNER_FRACTION) < 0.08
