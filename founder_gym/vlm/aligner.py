"""The text-to-video aligner (as GenRL and FOUNDER use it).

Text and video embeddings of a VLM sit in different regions of its space (the modality
gap). The aligner is trained on video embeddings only: from a noised embedding
``norm(0.5 * e + 0.5 * norm(eps))``, ``eps ~ N(0, I)``, it reconstructs ``e`` (loss
``1 - cos``). Applied to a text embedding, it returns a video-like embedding.

Its health (:func:`aligner_diagnostic`): on clips of held-out episodes, captioned from their
privileged states, how much closer the aligned caption embedding is to the clip's embedding
than the raw caption embedding (the text-to-clip cosine gain).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
import torch.nn.functional as F
from safetensors.torch import save_file
from torch import nn
from tqdm import trange

from founder_gym.common.checkpoint_io import load_weights
from founder_gym.common.errors import CheckpointError
from founder_gym.common.health import aligner_health, warn_if_unhealthy
from founder_gym.common.presets import choose

if TYPE_CHECKING:
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.vlm.base import VideoLanguageModel

HOLDOUT_EVERY = 10  # every 10th episode is held out of the aligner's training
DIAGNOSTIC_CLIPS = 256  # held-out clips captioned for the diagnostic


@dataclass(frozen=True)
class AlignerConfig:
    """Aligner size and training.

    Attributes:
        hidden_ratio: bottleneck width as a fraction of ``dim`` (GenRL: 512 -> 256 -> 512).
        signal: weight of the clean embedding in the noised input, in ``(0, 1]``; None:
            the VLM's own (``VideoLanguageModel.aligner_signal``, set by :func:`for_vlm`).
            The aligner is trained on noised clip embeddings and applied to text, so the
            noise must reach as far from a clip as the VLM's prompts lie.
        steps: gradient steps.
        batch_size: embeddings per step.
        lr: Adam learning rate.
    """

    hidden_ratio: float = 0.5
    signal: float | None = None
    steps: int = 2000
    batch_size: int = 256
    lr: float = 1e-3

    def __post_init__(self) -> None:
        if self.signal is not None and not 0 < self.signal <= 1:
            raise ValueError(f"AlignerConfig.signal must be in (0, 1] or None, got {self.signal}")


def for_vlm(config: AlignerConfig, vlm: VideoLanguageModel) -> AlignerConfig:
    """``config`` with an unset ``signal`` taken from ``vlm.aligner_signal``."""
    if config.signal is not None:
        return config
    return replace(config, signal=vlm.aligner_signal)


PRESETS: dict[str, AlignerConfig] = {
    "tiny": AlignerConfig(steps=300),
    "small": AlignerConfig(steps=2000),
    # 500K gradient steps, as the paper pretrains every component (GenRL trains its aligner
    # with the connector, for the whole pretraining).
    "paper": AlignerConfig(steps=500_000),
}


def preset(name: str, **overrides: Any) -> AlignerConfig:
    """The aligner config of preset ``name`` with fields replaced (raises ValueError)."""
    return choose(PRESETS, name, "aligner", **overrides)


class Aligner(nn.Module):
    """A residual U-Net-like MLP ``dim -> hidden -> dim`` on L2-normalised embeddings.

    Args:
        dim: embedding size.
        hidden_ratio: bottleneck width / ``dim``.
    """

    def __init__(self, dim: int, hidden_ratio: float = 0.5) -> None:
        super().__init__()
        hidden = max(int(dim * hidden_ratio), 8)
        self.dim = dim
        self.down = nn.Sequential(
            nn.Linear(dim, dim), nn.LayerNorm(dim), nn.SiLU(), nn.Linear(dim, hidden)
        )
        self.mid = nn.Sequential(nn.LayerNorm(hidden), nn.SiLU(), nn.Linear(hidden, hidden))
        self.up = nn.Sequential(nn.LayerNorm(2 * hidden), nn.SiLU(), nn.Linear(2 * hidden, dim))

    def forward(self, e: torch.Tensor) -> torch.Tensor:
        """``(N, dim)`` -> ``(N, dim)`` L2-normalised, with a skip connection."""
        h = self.down(e)
        out = self.up(torch.cat([h, self.mid(h)], dim=-1))
        return F.normalize(e + out, dim=-1)


def noised(
    e: torch.Tensor, signal: float, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``norm(signal * e + (1 - signal) * norm(eps))``, ``eps ~ N(0, I)``."""
    eps = torch.randn(e.shape, generator=generator, dtype=e.dtype)
    return F.normalize(signal * e + (1 - signal) * F.normalize(eps, dim=-1), dim=-1)


def alignment_loss(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean ``1 - cos(prediction, target)``."""
    return (1 - F.cosine_similarity(prediction, target, dim=-1)).mean()


def train_aligner(
    video_embeddings: torch.Tensor,
    config: AlignerConfig,
    seed: int = 0,
    progress: bool = True,
) -> Aligner:
    """Train an aligner on ``(N, dim)`` video embeddings (L2-normalised); ``config.signal``
    must be set (:func:`for_vlm`)."""
    if config.signal is None:
        raise ValueError(
            "AlignerConfig.signal is None: set it, or take the VLM's with for_vlm(config, vlm)"
        )
    if video_embeddings.ndim != 2 or len(video_embeddings) == 0:
        raise ValueError(
            f"video_embeddings must be a non-empty (N, dim) tensor, got {tuple(video_embeddings.shape)}"
        )
    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    data = F.normalize(video_embeddings.float(), dim=-1)
    model = Aligner(data.shape[1], config.hidden_ratio)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    bar = trange(config.steps, desc="aligner", disable=not progress)
    for _ in bar:
        idx = torch.randint(0, len(data), (config.batch_size,), generator=generator)
        target = data[idx]
        loss = alignment_loss(model(noised(target, config.signal, generator)), target)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        bar.set_postfix(loss=f"{loss.item():.4f}")
    return model.eval()


def save_aligner(model: Aligner, path: str | Path, vlm_identity: str) -> Path:
    """Save as safetensors, with the VLM identity it belongs to in the metadata."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_file(model.state_dict(), str(path), metadata={"vlm": vlm_identity, "dim": str(model.dim)})
    return path


def load_aligner(path: str | Path, vlm_identity: str, hidden_ratio: float = 0.5) -> Aligner:
    """Load an aligner, refusing one trained for another VLM.

    Raises:
        FileNotFoundError: no file at ``path``.
        ValueError: the file belongs to another VLM.
    """
    from safetensors import safe_open

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no aligner at {path}; train one with `founder-gym vlm align`")
    with safe_open(str(path), "pt") as f:
        meta = f.metadata() or {}
    if meta.get("vlm") != vlm_identity:
        raise ValueError(f"{path}: aligner of VLM {meta.get('vlm')!r}, not {vlm_identity!r}")
    if not str(meta.get("dim", "")).isdigit():
        raise CheckpointError(f"{path}: metadata 'dim' must be an integer, got {meta.get('dim')!r}")
    model = Aligner(int(meta["dim"]), hidden_ratio)
    return load_weights(model, path).eval()


def aligner_split(episodes: int, every: int = HOLDOUT_EVERY) -> tuple[list[int], list[int]]:
    """(train, held-out) episode indices: every ``every``-th episode is held out; with fewer
    than ``every`` episodes none can be spared and both lists hold every episode."""
    held = [i for i in range(episodes) if i % every == every - 1]
    if not held:
        return list(range(episodes)), list(range(episodes))
    return [i for i in range(episodes) if i % every != every - 1], held


@torch.no_grad()
def aligner_diagnostic(
    model: Aligner,
    vlm: VideoLanguageModel,
    dataset: OfflineDataset,
    embeddings: Sequence[torch.Tensor],
    episodes: Sequence[int],
    clips: int = DIAGNOSTIC_CLIPS,
    seed: int = 0,
) -> dict[str, Any]:
    """The text-to-clip cosine gain of ``model`` on clips of ``episodes``.

    Each clip (the last ``F`` frames up to a step, whose cached embedding is
    ``embeddings[episode][step]``) gets a caption from its privileged states
    (:func:`~founder_gym.vlm.captions.caption_clip`); ``gain`` is the mean
    ``cos(aligner(text), clip)`` minus the mean ``cos(text, clip)``. Without a captioner for
    the domain or privileged states, it says so (``checked: false`` and the reason).
    """
    from founder_gym.vlm.captions import CAPTIONERS, caption_clip

    frames = vlm.frames_per_clip
    if dataset.domain not in CAPTIONERS:
        return {"checked": False, "reason": f"no captioner for domain {dataset.domain!r}"}
    slots = [(e, t) for e in episodes for t in range(frames - 1, len(embeddings[e]))]
    if not slots:
        return {"checked": False, "reason": f"no episode of {frames} frames to caption"}
    rng = np.random.default_rng(seed)
    picks = np.sort(rng.choice(len(slots), min(clips, len(slots)), replace=False))
    states: dict[int, np.ndarray] = {}
    captions, targets = [], []
    for k in picks:
        episode, step = slots[int(k)]
        if episode not in states:
            privileged = dataset.privileged(episode)
            if "state" not in privileged:
                return {"checked": False, "reason": "the dataset stores no privileged states"}
            states[episode] = privileged["state"]
        captions.append(
            caption_clip(dataset.domain, states[episode][step - frames + 1 : step + 1], rng)
        )
        targets.append(embeddings[episode][step])
    clip = F.normalize(torch.stack(targets).float(), dim=-1)
    text = vlm.embed_text(captions, progress=False)
    before = float(F.cosine_similarity(text, clip, dim=-1).mean())
    after = float(F.cosine_similarity(model(text), clip, dim=-1).mean())
    return {
        "checked": True,
        "clips": len(picks),
        "episodes": len(episodes),
        "cosine_text_clip": before,
        "cosine_aligned_clip": after,
        "gain": after - before,
    }


def diagnose_aligner(
    model: Aligner,
    vlm: VideoLanguageModel,
    dataset: OfflineDataset,
    embeddings: Sequence[torch.Tensor],
    held_out: Sequence[int],
    out: str | Path,
    trained_on_held_out: bool = False,
) -> dict[str, Any]:
    """:func:`aligner_diagnostic` on the ``held_out`` episodes, written to ``out`` (JSON);
    a warning when the aligner does not help."""
    result = {
        **aligner_diagnostic(model, vlm, dataset, embeddings, held_out),
        "held_out": not trained_on_held_out,
        "vlm": vlm.identity,
    }
    Path(out).write_text(json.dumps(result, indent=2))
    warn_if_unhealthy(aligner_health(result, f"aligner {vlm.identity}"))
    return result
