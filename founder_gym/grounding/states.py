"""Encoded dataset states (and their paired clip embeddings) as flat in-memory tensors.

Rows are dataset steps of all episodes in order; ``episode`` and ``step`` say where each
row comes from. World-model features of a state are ``concat(h, s)`` with ``s`` either a
one-hot sample of the posterior class probabilities or the probabilities themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F


@dataclass
class EncodedStates:
    """Posterior states of a dataset.

    Attributes:
        deter: float32 ``(R, deter)``.
        probs: float16 ``(R, stoch, classes)``.
        episode: int64 ``(R,)`` episode index of each row.
        step: int64 ``(R,)`` step of each row in its episode.
        starts: int64 ``(E,)`` first row of each episode; ``lengths`` ``(E,)`` its rows.
    """

    deter: torch.Tensor
    probs: torch.Tensor
    episode: torch.Tensor
    step: torch.Tensor
    starts: np.ndarray
    lengths: np.ndarray

    @classmethod
    def from_episodes(cls, episodes: list[dict[str, torch.Tensor]]) -> EncodedStates:
        """From :func:`founder_gym.worldmodel.encode.load_encoded`'s per-episode dicts."""
        if not episodes:
            raise ValueError("no encoded episodes")
        lengths = np.array([len(e["deter"]) for e in episodes], np.int64)
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        return cls(
            deter=torch.cat([e["deter"] for e in episodes]).float(),
            probs=torch.cat([e["probs"] for e in episodes]).to(torch.float16),
            episode=torch.from_numpy(np.repeat(np.arange(len(lengths)), lengths)),
            step=torch.from_numpy(np.concatenate([np.arange(n) for n in lengths])),
            starts=starts,
            lengths=lengths,
        )

    def __len__(self) -> int:
        return len(self.deter)

    @property
    def feat_size(self) -> int:
        return self.deter.shape[1] + self.probs.shape[1] * self.probs.shape[2]

    def features(
        self, rows: torch.Tensor, sample: bool = True, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """``(N, deter + stoch * classes)`` features of ``rows``: one-hot samples of the class
        probabilities (``sample``) or the probabilities."""
        return state_features(self.deter[rows], self.probs[rows].float(), sample, generator)


def state_features(
    deter: torch.Tensor,
    probs: torch.Tensor,
    sample: bool = True,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """``concat(h, s)`` from ``(N, deter)`` and ``(N, stoch, classes)`` probabilities."""
    if sample:
        flat = probs.reshape(-1, probs.shape[-1])
        index = torch.multinomial(flat, 1, generator=generator).reshape(probs.shape[:-1])
        stoch = F.one_hot(index, probs.shape[-1]).float()
    else:
        stoch = probs
    return torch.cat([deter, stoch.reshape(len(deter), -1)], -1)


def split_rows(states: EncodedStates, holdout_every: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, held-out) episode indices; every ``holdout_every``-th episode is held out."""
    from founder_gym.worldmodel.evaluate import split_episodes

    return split_episodes(len(states.lengths), holdout_every)


def rows_of(states: EncodedStates, episodes: np.ndarray, min_step: int = 0) -> torch.Tensor:
    """Row indices of ``episodes`` whose step is ``>= min_step``."""
    parts = [
        np.arange(states.starts[e] + min_step, states.starts[e] + states.lengths[e])
        for e in episodes
    ]
    return torch.from_numpy(np.concatenate(parts) if parts else np.zeros(0, np.int64))
