"""Captions from privileged state: the right words for known states, variety, no task prompts."""

import re

import numpy as np
import pytest

from founder_gym.tasks import TASKS
from founder_gym.vlm.captions import caption_clip, caption_meaning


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
        ("cheetah", _cheetah(speed=6.0), ("sprinting", "fast", "high speed")),
        ("cheetah", _cheetah(spin=8.0), ("flip", "rotating", "spinning")),
        (
            "walker",
            _walker(upright=-0.9, height=0.2),
            ("upside down", "on its back", "turned over"),
        ),
        ("walker", _walker(speed=2.0), ("moving forward", "walking ahead", "going forward")),
        ("walker", _walker(spin=-6.0), ("backflip", "backward")),
    ],
)
def test_locomotion_words(domain, states, words):
    rng = np.random.default_rng(0)
    for _ in range(10):
        text = caption_clip(domain, states, rng)
        assert any(w in text for w in words), text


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
