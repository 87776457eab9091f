"""Prompt goals: the text and video prompt spaces, and validation of reset options.

Every task env of this package carries its goal in the observation: ``prompt`` (text) and
``prompt_video`` (8 frames). A text goal leaves ``prompt_video`` all zeros; a video goal
sets ``prompt`` to the empty string. Goals are set per episode with
``env.reset(options={"prompt": "..."})`` or ``env.reset(options={"prompt_video": frames})``.
"""

from __future__ import annotations

import string
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from PIL import Image

PROMPT_CHARSET: str = string.ascii_letters + string.digits + string.punctuation + " "
PROMPT_MAX_LENGTH: int = 512
PROMPT_VIDEO_FRAMES: int = 8
RESET_OPTION_KEYS: frozenset[str] = frozenset({"prompt", "prompt_video"})


def text_prompt_space() -> spaces.Text:
    """The ``prompt`` space: printable ASCII (letters, digits, punctuation, space).

    ``min_length`` is 0 because a video goal sets the text prompt to ``""``.
    """
    return spaces.Text(max_length=PROMPT_MAX_LENGTH, min_length=0, charset=PROMPT_CHARSET)


def video_prompt_space(image_size: int) -> spaces.Box:
    """The ``prompt_video`` space: uint8 ``(8, S, S, 3)``."""
    shape = (PROMPT_VIDEO_FRAMES, image_size, image_size, 3)
    return spaces.Box(0, 255, shape, np.uint8)


def validate_text_prompt(prompt: Any) -> str:
    """Check a text prompt and return it.

    Raises:
        ValueError: not a ``str``, empty, longer than ``PROMPT_MAX_LENGTH`` or with characters
            outside ``PROMPT_CHARSET``.
    """
    if not isinstance(prompt, str):
        raise ValueError(f"prompt must be a str, got {type(prompt).__name__}: {prompt!r}")
    if not prompt.strip():
        raise ValueError(f"prompt must contain text, got {prompt!r}")
    if len(prompt) > PROMPT_MAX_LENGTH:
        raise ValueError(
            f"prompt is {len(prompt)} characters long; the limit is {PROMPT_MAX_LENGTH}"
        )
    bad = sorted(set(prompt) - set(PROMPT_CHARSET))
    if bad:
        raise ValueError(
            f"prompt {prompt!r} has characters outside the prompt charset "
            f"(printable ASCII letters, digits, punctuation, space): {bad}"
        )
    return prompt


def validate_prompt_video(frames: Any, image_size: int) -> np.ndarray:
    """Check a video prompt and resize it to the env's image size.

    Args:
        frames: uint8 array ``(8, H, W, 3)``, any ``H, W``.
        image_size: side ``S`` of the env's square images.

    Returns:
        uint8 array ``(8, S, S, 3)`` (bilinear resize when ``H, W != S``), a copy.

    Raises:
        ValueError: not a numpy array, wrong dtype, or wrong shape.
    """
    expected = f"a uint8 numpy array of shape ({PROMPT_VIDEO_FRAMES}, H, W, 3)"
    if not isinstance(frames, np.ndarray):
        raise ValueError(f"prompt_video must be {expected}, got {type(frames).__name__}")
    if frames.dtype != np.uint8:
        raise ValueError(f"prompt_video must be {expected}, got dtype {frames.dtype}")
    if frames.ndim != 4 or frames.shape[0] != PROMPT_VIDEO_FRAMES or frames.shape[3] != 3:
        raise ValueError(f"prompt_video must be {expected}, got shape {frames.shape}")
    if min(frames.shape[1:3]) < 1:
        raise ValueError(f"prompt_video frames must be non-empty, got shape {frames.shape}")
    if frames.shape[1:3] != (image_size, image_size):
        frames = np.stack(
            [
                np.asarray(Image.fromarray(f).resize((image_size, image_size), Image.BILINEAR))
                for f in frames
            ]
        )
    return np.ascontiguousarray(frames).copy()


@dataclass(frozen=True)
class PromptGoal:
    """The goal of one episode: a text prompt, or a video prompt with ``text == ""``."""

    text: str
    video: np.ndarray | None = None

    @property
    def is_video(self) -> bool:
        """Whether the goal is a video prompt."""
        return self.video is not None


def goal_from_options(
    options: Mapping[str, Any] | None, default_prompt: str, image_size: int
) -> PromptGoal:
    """Turn ``reset`` options into the episode's goal.

    Raises:
        ValueError: unknown option keys, both prompts at once, or an invalid prompt.
    """
    if options is None:
        return PromptGoal(default_prompt)
    if not isinstance(options, Mapping):
        raise ValueError(f"reset options must be a dict, got {type(options).__name__}")
    unknown = set(options) - RESET_OPTION_KEYS
    if unknown:
        raise ValueError(
            f"unknown reset options {sorted(unknown)}; accepted: {sorted(RESET_OPTION_KEYS)}"
        )
    text = options.get("prompt")
    video = options.get("prompt_video")
    if text is not None and video is not None:
        raise ValueError("give either 'prompt' or 'prompt_video' in reset options, not both")
    if video is not None:
        return PromptGoal("", validate_prompt_video(video, image_size))
    if text is not None:
        return PromptGoal(validate_text_prompt(text))
    return PromptGoal(default_prompt)
