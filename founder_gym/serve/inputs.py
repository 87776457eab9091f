"""What a person sends the page, checked where it enters: a text prompt, or an uploaded
8-frame video prompt (``.npy`` holding uint8 ``(8, H, W, 3)``, or an animated GIF of 8
frames). Every check raises :class:`BadInputError` with a message the page shows as it is.
"""

from __future__ import annotations

import io

import numpy as np

from founder_gym.envs.prompts import PROMPT_VIDEO_FRAMES, validate_text_prompt

# Limits of an uploaded video prompt: its file size and its frames' sides in pixels.
MAX_UPLOAD_BYTES: int = 8 * 1024 * 1024
MIN_VIDEO_SIDE: int = 8
MAX_VIDEO_SIDE: int = 512
VIDEO_SUFFIXES: tuple[str, ...] = (".npy", ".gif")


class BadInputError(ValueError):
    """A request the page refuses, with the reason to show (HTTP 400, or 413 when too big)."""

    def __init__(self, message: str, status: int = 400) -> None:
        super().__init__(message)
        self.status = status


def text_prompt(value: object) -> str:
    """A text prompt from the page (stripped); empty or malformed ones raise BadInputError."""
    if not isinstance(value, str):
        raise BadInputError(f"the prompt must be text, got {type(value).__name__}")
    if not value.strip():
        raise BadInputError("the prompt is empty: type what the agent should do")
    try:
        return validate_text_prompt(value.strip())
    except ValueError as error:
        raise BadInputError(str(error)) from error


def check_upload_size(size: int | None) -> None:
    """Refuse an upload whose declared size is over :data:`MAX_UPLOAD_BYTES` (HTTP 413)."""
    if size is not None and size > MAX_UPLOAD_BYTES:
        raise BadInputError(
            f"the upload is {size / 2**20:.1f} MiB; a video prompt may be at most "
            f"{MAX_UPLOAD_BYTES / 2**20:.0f} MiB",
            status=413,
        )


def video_prompt(data: bytes, filename: str) -> np.ndarray:
    """The uint8 ``(8, H, W, 3)`` video in an uploaded file's bytes.

    Raises:
        BadInputError: an empty, too large or unreadable file, another suffix than
            :data:`VIDEO_SUFFIXES`, or a video of another number of frames, channels, dtype
            or of sides outside ``[MIN_VIDEO_SIDE, MAX_VIDEO_SIDE]``.
    """
    check_upload_size(len(data))
    if not data:
        raise BadInputError(f"{filename!r} is empty")
    suffix = "." + filename.rsplit(".", 1)[-1].lower() if "." in filename else ""
    if suffix not in VIDEO_SUFFIXES:
        raise BadInputError(
            f"{filename!r} is not a video prompt file: upload a .npy (uint8 (8, H, W, 3)) or "
            "an animated .gif of 8 frames"
        )
    video = _read_npy(data, filename) if suffix == ".npy" else _read_gif(data, filename)
    if video.dtype != np.uint8:
        raise BadInputError(f"{filename!r}: a video prompt must be uint8, got {video.dtype}")
    if video.ndim != 4 or video.shape[-1] != 3:
        raise BadInputError(
            f"{filename!r}: a video prompt must be (8, H, W, 3) RGB frames, got shape {video.shape}"
        )
    if video.shape[0] != PROMPT_VIDEO_FRAMES:
        raise BadInputError(
            f"{filename!r}: a video prompt has {PROMPT_VIDEO_FRAMES} frames, this one has "
            f"{video.shape[0]}"
        )
    sides = video.shape[1:3]
    if min(sides) < MIN_VIDEO_SIDE or max(sides) > MAX_VIDEO_SIDE:
        raise BadInputError(
            f"{filename!r}: frames of {sides[0]}x{sides[1]} pixels; each side must be in "
            f"[{MIN_VIDEO_SIDE}, {MAX_VIDEO_SIDE}]"
        )
    return np.ascontiguousarray(video)


def _read_npy(data: bytes, filename: str) -> np.ndarray:
    try:
        return np.load(io.BytesIO(data), allow_pickle=False)
    except Exception as error:  # numpy raises ValueError, OSError, EOFError, ...
        raise BadInputError(f"{filename!r} is not a readable .npy array ({error})") from error


def _read_gif(data: bytes, filename: str) -> np.ndarray:
    from PIL import Image, ImageSequence, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(data)) as image:
            if image.format != "GIF":
                raise BadInputError(f"{filename!r} is a {image.format} image, not a GIF")
            frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(image)]
    except (UnidentifiedImageError, OSError, SyntaxError) as error:
        raise BadInputError(f"{filename!r} is not a readable GIF ({error})") from error
    return np.stack(frames)
