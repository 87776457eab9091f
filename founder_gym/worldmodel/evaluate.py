"""Held-out quality of a world model: reconstruction and open-loop prediction error.

Both are mean squared errors per pixel in model pixel space (``[-0.5, 0.5]``), reported
next to two references measured on the same clips: the *copy* baseline (every future frame
predicted as the last context frame) and the dataset's mean image.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch

from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.sampler import SequenceSampler
from founder_gym.worldmodel.model import WorldModel
from founder_gym.worldmodel.networks import to_model_pixels


def split_episodes(count: int, holdout_every: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, held-out) episode indices: every ``holdout_every``-th episode is held out
    (none when ``holdout_every`` is 0 or the dataset has fewer episodes)."""
    index = np.arange(count)
    if holdout_every <= 0 or count < holdout_every:
        return index, index[:0]
    held = index % holdout_every == holdout_every - 1
    return index[~held], index[held]


def mean_image(dataset: OfflineDataset, episodes: np.ndarray, frames: int = 2048) -> torch.Tensor:
    """Mean frame ``(S, S, 3)`` in model pixels over up to ``frames`` frames spread evenly
    over ``episodes``."""
    rng = np.random.default_rng(0)
    lengths = dataset.lengths[episodes] + 1
    picks = rng.integers(0, lengths.sum(), min(frames, int(lengths.sum())))
    cumulative = np.cumsum(lengths)
    total = torch.zeros(dataset.image_size, dataset.image_size, 3)
    for flat in picks:
        slot = int(np.searchsorted(cumulative, flat, side="right"))
        step = int(flat - (cumulative[slot] - lengths[slot]))
        image = np.array(dataset.steps(int(episodes[slot]), step, 1)["image"][0])
        total += to_model_pixels(torch.from_numpy(image))
    return total / len(picks)


@dataclass
class Quality:
    """Held-out errors (MSE per pixel, model pixels)."""

    recon_mse: float
    openloop_mse: float
    copy_mse: float
    mean_image_mse: float
    openloop_mse_by_step: list[float]
    clips: int

    def as_dict(self) -> dict:
        return asdict(self)


@torch.no_grad()
def evaluate(
    model: WorldModel,
    dataset: OfflineDataset,
    episodes: np.ndarray,
    context: int,
    horizon: int,
    batches: int = 4,
    batch_size: int = 16,
    seed: int = 1,
) -> Quality:
    """Reconstruction error of the ``context`` observed frames and open-loop error of the next
    ``horizon`` imagined ones, on windows of ``episodes``, with the two baselines."""
    sampler = SequenceSampler(dataset, batch_size, context + horizon, seed, episodes=episodes)
    mean = mean_image(dataset, episodes)
    recon, future, copy, meanerr, by_step = [], [], [], [], []
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        for _ in range(batches):
            batch = sampler.sample()
            pred, truth = model.open_loop(batch, context, horizon)
            err = (pred - truth).pow(2)
            recon.append(err[:, :context].mean())
            future.append(err[:, context:].mean())
            by_step.append(err[:, context:].mean((0, 2, 3, 4)))
            last = truth[:, context - 1 : context]
            copy.append((truth[:, context:] - last).pow(2).mean())
            meanerr.append((truth[:, context:] - mean).pow(2).mean())
    return Quality(
        recon_mse=float(torch.stack(recon).mean()),
        openloop_mse=float(torch.stack(future).mean()),
        copy_mse=float(torch.stack(copy).mean()),
        mean_image_mse=float(torch.stack(meanerr).mean()),
        openloop_mse_by_step=[round(float(v), 6) for v in torch.stack(by_step).mean(0)],
        clips=batches * batch_size,
    )


def openloop_video(
    model: WorldModel, batch: dict[str, torch.Tensor], context: int, horizon: int, clips: int = 4
) -> np.ndarray:
    """uint8 ``(T, H, W, 3)`` video: per clip, truth above prediction, clips side by side."""
    from founder_gym.common.media import label_video, video_grid
    from founder_gym.worldmodel.networks import to_uint8

    small = {k: v[:clips] for k, v in batch.items()}
    with torch.random.fork_rng():
        torch.manual_seed(0)
        pred, truth = model.open_loop(small, context, horizon)
    videos = []
    for kind, frames in (("true", truth), ("model", pred)):
        for i in range(len(frames)):
            video = to_uint8(frames[i]).numpy()
            labels = [
                kind if t < context else f"{kind}+{t - context + 1}" for t in range(len(video))
            ]
            videos.append(
                np.stack(
                    [label_video(f[None], lab, 2)[0] for f, lab in zip(video, labels, strict=True)]
                )
            )
    return video_grid(videos, columns=len(truth), scale=1)
