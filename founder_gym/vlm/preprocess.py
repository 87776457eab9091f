"""Frame preprocessing for image-pretrained VLMs: resize and normalise.

The paper resizes 64x64 frames to 224x224 and normalises with ImageNet statistics
(InternVideo2); CLIP-family models use CLIP's own statistics.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


def frames_to_model_input(
    frames: torch.Tensor, size: int, mean: tuple[float, ...], std: tuple[float, ...]
) -> torch.Tensor:
    """uint8 ``(N, F, H, W, 3)`` -> float ``(N, F, 3, size, size)``, resized and normalised.

    Bilinear resizing (antialiased when shrinking), then ``(x / 255 - mean) / std``.
    """
    n, f, h, w, c = frames.shape
    x = frames.reshape(n * f, h, w, c).permute(0, 3, 1, 2).float() / 255.0
    if (h, w) != (size, size):
        x = F.interpolate(
            x, size=(size, size), mode="bilinear", align_corners=False, antialias=size < max(h, w)
        )
    mean_t = torch.tensor(mean, device=x.device).view(1, 3, 1, 1)
    std_t = torch.tensor(std, device=x.device).view(1, 3, 1, 1)
    return ((x - mean_t) / std_t).reshape(n, f, c, size, size)
