"""Hugging Face backends: X-CLIP (video-text) and CLIP (image-text, frames averaged).

Models load from a model id (users' machines with a hub connection or a warm cache) or a
local directory; ``local_files_only=True`` never touches the network. Weights load from
safetensors only (``use_safetensors=True``): a pickled ``pytorch_model.bin`` is refused,
never unpickled. Frames are resized to the model's image size and normalised with CLIP's
statistics here, so no processor download is needed; the tokenizer is loaded from the
same place as the model.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import torch

from founder_gym.vlm.base import VideoLanguageModel, weights_hash
from founder_gym.vlm.preprocess import CLIP_MEAN, CLIP_STD, frames_to_model_input

XCLIP_DEFAULT = "microsoft/xclip-base-patch32"
CLIP_DEFAULT = "openai/clip-vit-base-patch32"
XCLIP_FRAMES = 8
MAX_TEXT_TOKENS = 77


def _features(output: object) -> torch.Tensor:
    """transformers 4 returns the projected features, 5 an output with ``pooler_output``."""
    return output if isinstance(output, torch.Tensor) else output.pooler_output


def _weight_files(model_dir: Path) -> list[Path]:
    return sorted(model_dir.glob("*.safetensors")) + sorted(model_dir.glob("*.bin"))


def _resolve_identity(name: str, source: str, model: torch.nn.Module) -> str:
    path = Path(source)
    if path.is_dir() and _weight_files(path):
        return f"{name}-{weights_hash(_weight_files(path))}"
    # A hub id: hash the parameters themselves (identical weights, identical identity).
    digest = hashlib.sha256()
    for tensor in model.state_dict().values():
        digest.update(
            tensor.detach().cpu().contiguous().view(-1).view(torch.uint8).numpy().tobytes()
        )
    return f"{name}-{digest.hexdigest()[:16]}"


def _load(kind: str, source: str, local_files_only: bool):
    import transformers

    model_cls = {"xclip": transformers.XCLIPModel, "clip": transformers.CLIPModel}[kind]
    path = Path(source)
    pickled = sorted(path.glob("*.bin")) if path.is_dir() else []
    if pickled and not list(path.glob("*.safetensors")):
        raise FileNotFoundError(
            f"{kind}: {path} holds only pickled weights ({pickled[0].name}), which are never "
            f"unpickled; save the model as safetensors (save_pretrained writes model.safetensors)"
        )
    try:
        model = model_cls.from_pretrained(
            source, local_files_only=local_files_only, use_safetensors=True
        )
        tokenizer = transformers.AutoTokenizer.from_pretrained(
            source, local_files_only=local_files_only
        )
    except OSError as error:
        raise FileNotFoundError(
            f"{kind}: cannot load {source!r} ({error}); give a local directory with the model's "
            f"config, weights and tokenizer, or a model id on a machine that can download it"
        ) from error
    return model.eval(), tokenizer


class _HFBackend(VideoLanguageModel):
    def __init__(
        self, kind: str, model_id_or_path: str, device: str, batch_size: int, local_files_only: bool
    ) -> None:
        super().__init__(device, batch_size)
        self.name = kind
        self.model, self.tokenizer = _load(kind, model_id_or_path, local_files_only)
        self.model.to(self.device)
        self.image_size = int(self.model.config.vision_config.image_size)
        self.dim = int(self.model.config.projection_dim)
        self._identity = _resolve_identity(kind, model_id_or_path, self.model)

    @property
    def identity(self) -> str:
        return self._identity

    def _tokens(self, texts: list[str]) -> dict[str, torch.Tensor]:
        limit = min(MAX_TEXT_TOKENS, int(self.model.config.text_config.max_position_embeddings))
        tokens = self.tokenizer(
            texts, padding=True, truncation=True, max_length=limit, return_tensors="pt"
        )
        return {
            k: v.to(self.device) for k, v in tokens.items() if k in ("input_ids", "attention_mask")
        }

    def _pixels(self, frames: torch.Tensor) -> torch.Tensor:
        return frames_to_model_input(frames, self.image_size, CLIP_MEAN, CLIP_STD)


class XClipVLM(_HFBackend):
    """Hugging Face ``XCLIPModel`` (video-text, 8 frames).

    Args:
        model_id_or_path: hub id (default ``microsoft/xclip-base-patch32``) or local directory.
        device: torch device.
        batch_size: clips per forward pass.
        local_files_only: never download.
    """

    def __init__(
        self,
        model_id_or_path: str = XCLIP_DEFAULT,
        device: str = "cpu",
        batch_size: int = 16,
        local_files_only: bool = False,
    ) -> None:
        super().__init__("xclip", model_id_or_path, device, batch_size, local_files_only)
        self.frames_per_clip = int(
            getattr(self.model.config.vision_config, "num_frames", XCLIP_FRAMES)
        )

    def _video_batch(self, frames: torch.Tensor) -> torch.Tensor:
        return _features(self.model.get_video_features(pixel_values=self._pixels(frames)))

    def _text_batch(self, texts: list[str]) -> torch.Tensor:
        # X-CLIP's text embedding conditions on video; the prompt-only features are the
        # projected text features, comparable with get_video_features.
        return _features(self.model.get_text_features(**self._tokens(texts)))


class ClipVLM(_HFBackend):
    """Hugging Face ``CLIPModel``; a clip's embedding is the mean of its frames' embeddings.

    Args:
        model_id_or_path: hub id (default ``openai/clip-vit-base-patch32``) or local directory.
        device: torch device.
        batch_size: clips per forward pass.
        frames_per_clip: frames per clip (FOUNDER's 8).
        local_files_only: never download.
    """

    def __init__(
        self,
        model_id_or_path: str = CLIP_DEFAULT,
        device: str = "cpu",
        batch_size: int = 16,
        frames_per_clip: int = XCLIP_FRAMES,
        local_files_only: bool = False,
    ) -> None:
        super().__init__("clip", model_id_or_path, device, batch_size, local_files_only)
        self.frames_per_clip = frames_per_clip

    def _video_batch(self, frames: torch.Tensor) -> torch.Tensor:
        n, f = frames.shape[:2]
        pixels = self._pixels(frames).flatten(0, 1)
        per_frame = torch.nn.functional.normalize(
            _features(self.model.get_image_features(pixel_values=pixels)), dim=-1
        )
        return per_frame.reshape(n, f, -1).mean(1)

    def _text_batch(self, texts: list[str]) -> torch.Tensor:
        return _features(self.model.get_text_features(**self._tokens(texts)))
