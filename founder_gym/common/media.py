"""Pictures a person looks at: image grids and animated GIFs of rollouts."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw


def label_frame(frame: np.ndarray, text: str) -> np.ndarray:
    """Return ``frame`` (uint8 ``(H, W, 3)``) with ``text`` written in its top-left corner."""
    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    draw.rectangle((0, 0, image.width, 11), fill=(0, 0, 0))
    draw.text((2, 0), text, fill=(255, 255, 255))
    return np.asarray(image)


def label_video(frames: np.ndarray, text: str, scale: int = 1) -> np.ndarray:
    """Upscale uint8 ``(T, H, W, 3)`` frames by ``scale`` and label each with ``text``."""
    big = frames.repeat(scale, axis=1).repeat(scale, axis=2) if scale > 1 else frames
    return np.stack([label_frame(f, text) for f in big])


def video_grid(videos: Sequence[np.ndarray], columns: int, scale: int = 2) -> np.ndarray:
    """Tile videos into one video.

    Args:
        videos: each uint8 ``(T_i, H, W, 3)``; shorter ones hold their last frame.
        columns: videos per row.
        scale: integer upscaling of every frame (nearest neighbour).

    Returns:
        uint8 ``(max T_i, rows * H * scale, columns * W * scale, 3)``.
    """
    if not videos:
        raise ValueError("video_grid needs at least one video")
    shapes = {v.shape[1:] for v in videos}
    if len(shapes) != 1:
        raise ValueError(f"all videos need one frame shape, got {sorted(shapes)}")
    length = max(len(v) for v in videos)
    h, w, c = videos[0].shape[1:]
    rows = -(-len(videos) // columns)
    grid = np.zeros((length, rows * h, columns * w, c), np.uint8)
    for i, video in enumerate(videos):
        r, col = divmod(i, columns)
        padded = np.concatenate([video, np.repeat(video[-1:], length - len(video), axis=0)])
        grid[:, r * h : (r + 1) * h, col * w : (col + 1) * w] = padded
    if scale > 1:
        grid = grid.repeat(scale, axis=1).repeat(scale, axis=2)
    return grid


def write_gif(path: str | Path, video: np.ndarray, fps: int = 10) -> Path:
    """Write uint8 ``(T, H, W, 3)`` frames as a looping GIF; return the path.

    Each frame gets its own adaptive 256-colour palette, so scenes with few colours (a
    kitchen beside a green Crafter world) keep their tones.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = [
        Image.fromarray(f).quantize(colors=256, method=Image.Quantize.MEDIANCUT) for f in video
    ]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return path
