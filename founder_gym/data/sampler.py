"""Batches of fixed-length windows of consecutive steps, sampled uniformly.

A window never crosses an episode boundary: an episode of ``N + 1`` steps holds
``N + 2 - T`` windows of ``T`` steps, and every valid window of the dataset is equally
likely. Batches are uint8 / float32 / bool torch tensors; models convert images themselves.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator

import numpy as np
import torch

from founder_gym.data.dataset import OfflineDataset

BATCH_KEYS = ("image", "action", "is_first", "is_last", "is_terminal")


class SequenceSampler:
    """Sample ``(B, T, ...)`` batches from an :class:`OfflineDataset`.

    Args:
        dataset: the dataset.
        batch_size: ``B``.
        seq_len: ``T``.
        seed: seed of the window choice (same seed, same batches). Batch ``k`` is drawn from
            its own generator seeded by ``(seed, k)``, so a sampler made with
            ``start_batch=k`` continues a stream exactly (resumed training).
        prefetch: batches prepared ahead in a background thread (0: none).
        start_batch: index of the first batch this sampler yields.
        episodes: sample only from these episode indices (default: all).
        shard: the rows of each batch this sampler yields (a data-parallel rank's share,
            :func:`founder_gym.common.distributed.shard`); batch ``k`` is still drawn whole
            from ``(seed, k)``, so the ranks' shards together are one process's batch.

    Raises:
        ValueError: bad sizes, or no episode holds ``T`` steps.
    """

    def __init__(
        self,
        dataset: OfflineDataset,
        batch_size: int,
        seq_len: int,
        seed: int = 0,
        prefetch: int = 0,
        start_batch: int = 0,
        episodes: np.ndarray | list[int] | None = None,
        shard: slice | None = None,
    ) -> None:
        if batch_size < 1 or seq_len < 1:
            raise ValueError(f"batch_size and seq_len must be >= 1, got {batch_size}, {seq_len}")
        if prefetch < 0 or start_batch < 0:
            raise ValueError(
                f"prefetch and start_batch must be >= 0, got {prefetch}, {start_batch}"
            )
        self.dataset = dataset
        self.batch_size = batch_size
        self.seq_len = seq_len
        windows = np.maximum(dataset.lengths + 2 - seq_len, 0)
        if episodes is not None:
            chosen = np.asarray(episodes, np.int64)
            if chosen.size and (chosen.min() < 0 or chosen.max() >= len(windows)):
                raise ValueError(f"episode indices outside 0..{len(windows) - 1}")
            mask = np.zeros(len(windows), bool)
            mask[chosen] = True
            windows = np.where(mask, windows, 0)
        if windows.sum() == 0:
            longest = int(dataset.lengths.max(initial=-1)) + 1
            raise ValueError(
                f"no episode of {dataset.root} has {seq_len} steps (longest: {longest})"
            )
        self._windows = windows
        self._cumulative = np.cumsum(windows)
        self._seed = seed
        self._next = start_batch
        self._prefetch = prefetch
        self._shard = shard if shard is not None else slice(None)
        self._queue: queue.Queue | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    @property
    def num_windows(self) -> int:
        """How many distinct windows the dataset holds."""
        return int(self._cumulative[-1])

    def _draw(self) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng((self._seed, self._next))
        self._next += 1
        flat = rng.integers(0, self.num_windows, self.batch_size)[self._shard]
        episodes = np.searchsorted(self._cumulative, flat, side="right")
        starts = flat - (self._cumulative[episodes] - self._windows[episodes])
        return episodes, starts

    def _make(self) -> dict[str, torch.Tensor]:
        episodes, starts = self._draw()
        parts = [
            self.dataset.steps(int(e), int(s), self.seq_len)
            for e, s in zip(episodes, starts, strict=True)
        ]
        batch = {k: torch.from_numpy(np.stack([p[k] for p in parts])) for k in BATCH_KEYS}
        batch["episode"] = torch.from_numpy(episodes)
        batch["start"] = torch.from_numpy(starts)
        return batch

    def sample(self) -> dict[str, torch.Tensor]:
        """One batch: ``image`` uint8 ``(B, T, S, S, 3)``, ``action`` float32 ``(B, T, A)``
        (the action that led to each step), ``is_first``/``is_last``/``is_terminal`` bool
        ``(B, T)``, and ``episode``/``start`` int64 ``(B,)`` saying where windows come from."""
        if self._prefetch == 0:
            return self._make()
        if self._thread is None:
            self._queue = queue.Queue(maxsize=self._prefetch)
            self._thread = threading.Thread(target=self._worker, daemon=True)
            self._thread.start()
        item = self._queue.get()
        if isinstance(item, BaseException):
            raise item
        return item

    def _worker(self) -> None:
        while not self._stop.is_set():
            try:
                item: object = self._make()
            except BaseException as error:  # handed to the consumer
                item = error
            while not self._stop.is_set():
                try:
                    self._queue.put(item, timeout=0.1)
                    break
                except queue.Full:
                    continue

    def __iter__(self) -> Iterator[dict[str, torch.Tensor]]:
        while True:
            yield self.sample()

    def close(self) -> None:
        """Stop the prefetch thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
