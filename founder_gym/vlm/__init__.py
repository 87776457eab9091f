"""Video-language models: one interface, several backends (``load_vlm``)."""

from __future__ import annotations

from typing import Any

from founder_gym.vlm.base import VideoLanguageModel

BACKENDS = ("mini", "xclip", "clip", "internvideo2")


def load_vlm(name: str, **kwargs: Any) -> VideoLanguageModel:
    """Load a VLM backend by name.

    Args:
        name: ``"mini"`` (the embedded default), ``"xclip"``, ``"clip"`` or ``"internvideo2"``.
        **kwargs: the backend's arguments (``weights``, ``model_id_or_path``, ``device``, ...).

    Raises:
        ValueError: unknown backend.
    """
    if name == "mini":
        from founder_gym.vlm.mini import MiniVLM

        return MiniVLM(**kwargs)
    if name == "xclip":
        from founder_gym.vlm.hf_backends import XClipVLM

        return XClipVLM(**kwargs)
    if name == "clip":
        from founder_gym.vlm.hf_backends import ClipVLM

        return ClipVLM(**kwargs)
    if name == "internvideo2":
        from founder_gym.vlm.internvideo2 import InternVideo2VLM

        return InternVideo2VLM(**kwargs)
    raise ValueError(f"unknown VLM backend {name!r}; known: {', '.join(BACKENDS)}")


__all__ = ["BACKENDS", "VideoLanguageModel", "load_vlm"]
