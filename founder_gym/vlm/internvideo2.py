"""The paper's VLM, InternVideo2 (stage 2, 512-d, 8 frames), from a user's checkout.

InternVideo2's code is not on PyPI, so this backend imports the user's installed copy (its
``multi_modality`` package, on ``PYTHONPATH``) and a stage-2 checkpoint the user downloaded.
Frames are resized 64 -> 224 and normalised with ImageNet statistics, as in the paper.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

import torch

from founder_gym.vlm.base import VideoLanguageModel, weights_hash
from founder_gym.vlm.preprocess import IMAGENET_MEAN, IMAGENET_STD, frames_to_model_input

IMAGE_SIZE = 224
FRAMES = 8
DIM = 512
CODE_MODULE = "multi_modality"
INSTALL_HINT = (
    "internvideo2 needs the InternVideo2 code and a stage-2 checkpoint: clone "
    "https://github.com/OpenGVLab/InternVideo, put InternVideo2/multi_modality on PYTHONPATH "
    "(so that `import multi_modality` works), download a stage-2 checkpoint "
    "(e.g. InternVideo2-stage2_1b-224p-f4.pt) and pass checkpoint=PATH and config=PATH "
    "(the matching config .py from multi_modality/scripts)"
)


class InternVideo2VLM(VideoLanguageModel):
    """InternVideo2 stage 2 through the user's installed code.

    Args:
        checkpoint: path of the stage-2 checkpoint.
        config: path of the model's config file from the InternVideo2 repository.
        device: torch device.
        batch_size: clips per forward pass.

    Raises:
        ImportError: the InternVideo2 code is not importable.
        FileNotFoundError: the checkpoint or config is missing.
    """

    name = "internvideo2"
    dim = DIM
    frames_per_clip = FRAMES

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        config: str | Path | None = None,
        device: str = "cpu",
        batch_size: int = 8,
    ) -> None:
        super().__init__(device, batch_size)
        try:
            code = importlib.import_module(CODE_MODULE)
        except ImportError as error:
            raise ImportError(
                f"internvideo2: `import {CODE_MODULE}` failed. {INSTALL_HINT}"
            ) from error
        for label, path in (("checkpoint", checkpoint), ("config", config)):
            if path is None or not Path(path).is_file():
                raise FileNotFoundError(f"internvideo2: {label} {path!r} not found. {INSTALL_HINT}")
        self.model = self._build(code, Path(config), Path(checkpoint)).to(self.device).eval()
        self._identity = f"{self.name}-{weights_hash([checkpoint])}"

    @staticmethod
    def _build(code: Any, config: Path, checkpoint: Path) -> torch.nn.Module:
        """Build the model the way the InternVideo2 demo does (its ``setup_internvideo2``)."""
        utils = importlib.import_module(f"{CODE_MODULE}.utils.config")
        cfg = utils.Config.from_file(str(config))
        cfg.model.vision_encoder.pretrained = None
        cfg.pretrained_path = str(checkpoint)
        demo = importlib.import_module(f"{CODE_MODULE}.demo.utils")
        model, _ = demo.setup_internvideo2(cfg)
        return model

    @property
    def identity(self) -> str:
        return self._identity

    def _video_batch(self, frames: torch.Tensor) -> torch.Tensor:
        pixels = frames_to_model_input(frames, IMAGE_SIZE, IMAGENET_MEAN, IMAGENET_STD)
        return self.model.get_vid_feat(pixels)

    def _text_batch(self, texts: list[str]) -> torch.Tensor:
        return torch.cat([self.model.get_txt_feat(text) for text in texts])
