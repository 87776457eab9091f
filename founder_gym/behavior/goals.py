"""Goals for the universal policy, drawn from the encoded dataset (see
:class:`~founder_gym.behavior.config.UniversalConfig`).

Shapes: ``B`` start states, ``F`` world-model features ``concat(h, s)``, ``E`` the VLM's
embedding size. Dataset goals are features of encoded rows in the form of ``Q(e)``'s goals:
``h`` and the class probabilities of ``s`` (the mean goal), or a one-hot sample of them when
goals are sampled (``goal_sample``), so training goals and prompt goals look alike.
"""

from __future__ import annotations

import numpy as np
import torch

from founder_gym.behavior.config import UniversalConfig
from founder_gym.grounding.mapping import MappingFunction
from founder_gym.grounding.states import EncodedStates


class DatasetGoals:
    """``goals(rows, generator) -> (B, F)``: a goal for each start row.

    Args:
        states: the encoded dataset (rows in episode order).
        config: the goal mix.
        sample: goals as one-hot samples of ``s`` (and of ``Q``) rather than probabilities.
        embed: ``(R, E)`` the VLM embedding of the clip ending at each row (for ``mapped``).
        mapping: ``Q(z | e)`` (for ``mapped``).
        clip_frames: frames per clip; rows whose step is below ``clip_frames - 1`` have no
            full clip and are never used for ``mapped`` goals.

    Raises:
        ValueError: ``mapped > 0`` without ``embed`` and ``mapping``, embeddings that do not
            pair with the rows, or ``other > 0`` with a single episode.
    """

    def __init__(
        self,
        states: EncodedStates,
        config: UniversalConfig,
        sample: bool = False,
        embed: torch.Tensor | None = None,
        mapping: MappingFunction | None = None,
        clip_frames: int = 1,
    ) -> None:
        self.states, self.config, self.sample = states, config, sample
        if config.mapped > 0:
            if embed is None or mapping is None:
                raise ValueError("mapped goals need the clip embeddings and the mapping Q(z | e)")
            if len(embed) != len(states):
                raise ValueError(
                    f"{len(embed)} clip embeddings for {len(states)} encoded states: they must "
                    "pair row for row"
                )
            rows = torch.nonzero(states.step >= clip_frames - 1).squeeze(-1)
            if len(rows) == 0:
                raise ValueError(f"no episode has {clip_frames} steps for a clip embedding")
            self.clip_rows = rows
        if config.other > 0 and len(states.lengths) < 2:
            raise ValueError("goals from other episodes need at least two episodes")
        self.embed, self.mapping = embed, mapping
        self.episode_end = torch.from_numpy(states.starts + states.lengths - 1)

    def _split(self, batch: int, rng: np.random.Generator) -> np.ndarray:
        """Which source (0 hindsight, 1 other, 2 mapped) each of ``batch`` goals comes from."""
        c = self.config
        return rng.choice(3, size=batch, p=[c.hindsight, c.other, c.mapped])

    def __call__(self, rows: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """Goals ``(B, F)`` for start rows ``(B,)`` (int64 indices into the states)."""
        s = self.states
        rng = np.random.default_rng(int(torch.randint(2**31, (1,), generator=generator)))
        source = self._split(len(rows), rng)
        goal_rows = rows.clone()
        # hindsight: 1..max_future steps later in the same episode, at most its last row
        ahead = torch.from_numpy(rng.integers(1, self.config.max_future + 1, len(rows)))
        episode = s.episode[rows]
        hindsight = torch.minimum(rows + ahead, self.episode_end[episode])
        # other: a random row of another episode
        episodes = len(s.lengths)
        shift = rng.integers(1, max(episodes, 2), len(rows))
        other_ep = (episode.numpy() + shift) % episodes
        other = torch.from_numpy(s.starts[other_ep] + rng.integers(0, s.lengths[other_ep]))
        goal_rows = torch.where(torch.from_numpy(source == 0), hindsight, goal_rows)
        goal_rows = torch.where(torch.from_numpy(source == 1), other, goal_rows)
        goals = s.features(goal_rows, sample=self.sample, generator=generator)
        mapped = np.flatnonzero(source == 2)
        if len(mapped):
            assert self.embed is not None and self.mapping is not None
            clips = self.clip_rows[
                torch.from_numpy(rng.integers(0, len(self.clip_rows), len(mapped)))
            ]
            with torch.no_grad():
                goals[torch.from_numpy(mapped)] = self.mapping.goal(
                    self.embed[clips].float(), sample=self.sample, generator=generator
                )
        return goals
