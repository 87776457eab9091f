"""The interface every video-language model backend implements.

A VLM embeds clips of ``frames_per_clip`` frames and text prompts into one ``dim``-sized
space; outputs are L2-normalised, computed under ``torch.no_grad`` in batches on the
backend's device, with a progress bar for large inputs.
"""

from __future__ import annotations

import hashlib
from abc import ABC, abstractmethod
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

DEFAULT_BATCH = 32
PROGRESS_MIN_ITEMS = 256


def weights_hash(paths: Sequence[str | Path]) -> str:
    """A short content hash of weight files (part of a VLM's identity)."""
    digest = hashlib.sha256()
    for path in sorted(Path(p) for p in paths):
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()[:16]


def clip_indices(steps: int, frames: int) -> np.ndarray:
    """``(steps, frames)`` frame indices: row ``t`` is ``t-F+1 .. t``, clipped at 0."""
    return np.clip(np.arange(steps)[:, None] - frames + 1 + np.arange(frames)[None, :], 0, None)


class VideoLanguageModel(ABC):
    """Base class of the VLM backends.

    Attributes:
        name: backend name (``"mini"``, ``"xclip"``, ``"clip"``, ``"internvideo2"``).
        dim: embedding size.
        frames_per_clip: frames per video clip ``F``.
        device: torch device of the model.
        aligner_signal: the weight of the clean clip embedding in the noised input a
            text-to-video aligner for this VLM is trained on (``AlignerConfig.signal`` when
            that is None). 0.5, GenRL's choice for its video foundation model, unless a
            backend measured better.
    """

    name: str
    dim: int
    frames_per_clip: int
    aligner_signal: float = 0.5

    def __init__(self, device: str | torch.device = "cpu", batch_size: int = DEFAULT_BATCH) -> None:
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.device = torch.device(device)
        self.batch_size = batch_size

    @property
    @abstractmethod
    def identity(self) -> str:
        """``{name}-{weights hash}``: keys caches of embeddings made with these weights."""

    @abstractmethod
    def _video_batch(self, frames: torch.Tensor) -> torch.Tensor:
        """uint8 ``(N, F, H, W, 3)`` on the device -> float ``(N, dim)`` (not normalised)."""

    @abstractmethod
    def _text_batch(self, texts: list[str]) -> torch.Tensor:
        """``N`` strings -> float ``(N, dim)`` (not normalised)."""

    def check_frames(self, frames: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Validate clips and return them as a uint8 tensor.

        Raises:
            ValueError: not uint8, not ``(N, F, H, W, 3)``, or ``F != frames_per_clip``.
        """
        expected = f"uint8 (N, {self.frames_per_clip}, H, W, 3)"
        if isinstance(frames, np.ndarray):
            if frames.dtype != np.uint8:
                raise ValueError(f"{self.name}: clips must be {expected}, got dtype {frames.dtype}")
            frames = torch.from_numpy(np.ascontiguousarray(frames))
        elif isinstance(frames, torch.Tensor):
            if frames.dtype != torch.uint8:
                raise ValueError(f"{self.name}: clips must be {expected}, got dtype {frames.dtype}")
        else:
            raise ValueError(
                f"{self.name}: clips must be a numpy array or tensor, got {type(frames).__name__}"
            )
        if frames.ndim != 5 or frames.shape[-1] != 3:
            raise ValueError(
                f"{self.name}: clips must be {expected}, got shape {tuple(frames.shape)}"
            )
        if frames.shape[1] != self.frames_per_clip:
            raise ValueError(
                f"{self.name}: clips must have {self.frames_per_clip} frames, got {frames.shape[1]} (shape {tuple(frames.shape)})"
            )
        return frames

    @staticmethod
    def check_texts(texts: Sequence[str]) -> list[str]:
        """Validate prompts.

        Raises:
            ValueError: not a list of non-empty strings.
        """
        if isinstance(texts, str) or not isinstance(texts, Sequence):
            raise ValueError(f"texts must be a list of strings, got {type(texts).__name__}")
        texts = list(texts)
        for i, text in enumerate(texts):
            if not isinstance(text, str):
                raise ValueError(f"texts[{i}] must be a str, got {type(text).__name__}")
            if not text.strip():
                raise ValueError(f"texts[{i}] is empty")
        return texts

    @torch.no_grad()
    def embed_video(
        self, frames: np.ndarray | torch.Tensor, progress: bool | None = None
    ) -> torch.Tensor:
        """Embed clips: uint8 ``(N, F, H, W, 3)`` -> float32 ``(N, dim)``, L2-normalised, on CPU."""
        frames = self.check_frames(frames)
        out = []
        starts = range(0, len(frames), self.batch_size)
        show = len(frames) >= PROGRESS_MIN_ITEMS if progress is None else progress
        for start in tqdm(starts, desc=f"{self.name} video", disable=not show, unit="batch"):
            chunk = frames[start : start + self.batch_size].to(self.device)
            out.append(self._video_batch(chunk).float().cpu())
        if not out:
            return torch.zeros(0, self.dim)
        return torch.nn.functional.normalize(torch.cat(out), dim=-1)

    def embed_steps(self, images: np.ndarray) -> torch.Tensor:
        """The clip of every step of one episode: uint8 ``(N, H, W, 3)`` frames -> float32
        ``(N, dim)``, row ``t`` the clip of frames ``t-F+1 .. t`` (the first frame repeated
        before the start). Backends whose frames are encoded one by one override it to
        encode each frame once instead of ``F`` times."""
        index = clip_indices(len(images), self.frames_per_clip)
        chunks = [
            self.embed_video(np.asarray(images[index[start : start + self.batch_size]]), False)
            for start in range(0, len(index), self.batch_size)
        ]
        return torch.cat(chunks) if chunks else torch.zeros(0, self.dim)

    @torch.no_grad()
    def embed_text(self, texts: Sequence[str], progress: bool | None = None) -> torch.Tensor:
        """Embed prompts: ``N`` strings -> float32 ``(N, dim)``, L2-normalised, on CPU."""
        texts = self.check_texts(texts)
        out = []
        show = len(texts) >= PROGRESS_MIN_ITEMS if progress is None else progress
        for start in tqdm(
            range(0, len(texts), self.batch_size),
            desc=f"{self.name} text",
            disable=not show,
            unit="batch",
        ):
            out.append(self._text_batch(texts[start : start + self.batch_size]).float().cpu())
        if not out:
            return torch.zeros(0, self.dim)
        return torch.nn.functional.normalize(torch.cat(out), dim=-1)
