"""Training GenRL's connector on a world-model run: ``RUN/grounding/connector-{vlm}/``."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from founder_gym.common.training_state import read_run_config
from founder_gym.grounding.config import MappingConfig
from founder_gym.grounding.connector import Connector
from founder_gym.grounding.train import (
    GROUNDING_DIR,
    _paired,
    _rows,
    fit,
    load_trained,
    stage_config,
)
from founder_gym.worldmodel.config import model_config_from_dict

CONNECTOR_LENGTH = 8  # GenRL's 8-step chunks


def connector_dir(run: str | Path, vlm_identity: str) -> Path:
    return Path(run) / GROUNDING_DIR / f"connector-{vlm_identity}"


def train_connector(
    run: str | Path,
    vlm_identity: str,
    config: MappingConfig | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Train the connector on (clip embedding at ``t``, posterior ``s_{t-L+1..t}``) pairs.
    Returns the held-out KL."""
    out = connector_dir(run, vlm_identity)
    config = stage_config(out, resume, config, MappingConfig)
    states, embed, frames, wm = _paired(run, vlm_identity)
    length = CONNECTOR_LENGTH
    train_rows, held_rows, _, _ = _rows(states, config.holdout_every, max(frames, length) - 1)
    torch.manual_seed(config.seed)
    module = Connector(embed.shape[1], wm, config, length)
    offsets = torch.arange(-length + 1, 1)

    def batch_loss(index: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        rng = np.random.default_rng((config.seed, index))
        rows = train_rows[torch.from_numpy(rng.integers(0, len(train_rows), config.batch_size))]
        return module.loss(embed[rows], states.probs[rows[:, None] + offsets].float())

    meta = {
        "kind": "connector",
        "vlm": vlm_identity,
        "embed_dim": int(embed.shape[1]),
        "length": length,
        "config": asdict(config),
    }
    fit(module, batch_loss, out, meta, config, resume, "connector", progress)
    with torch.no_grad():
        pick = held_rows[:2048]
        _, metrics = module.loss(embed[pick], states.probs[pick[:, None] + offsets].float())
    result = {"pairs": len(pick), "held_out_kl": float(metrics["kl"])}
    (out / "diagnostic.json").write_text(json.dumps(result, indent=2))
    return result


def load_connector(run: str | Path, vlm_identity: str) -> Connector:
    """The trained connector of a run for a VLM (raises CheckpointError)."""
    wm = model_config_from_dict(read_run_config(run)["model"])
    return load_trained(
        connector_dir(run, vlm_identity),
        lambda m: Connector(
            int(m["embed_dim"]), wm, MappingConfig(**m["config"]), int(m["length"])
        ),
        f"no GenRL connector for {vlm_identity} in {run}",
    )
