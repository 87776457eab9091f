"""World-model run directories and their checkpoints.

A run directory ``RUN`` holds::

    RUN/config.json                  model and training configs, dataset it trains on
    RUN/checkpoint/model.safetensors weights (the file later stages load)
    RUN/checkpoint/optimizer.pt      Adam state (tensors and numbers: weights_only loadable)
    RUN/checkpoint/state.json        step, and the RNG state needed to resume exactly
    RUN/tb/                          TensorBoard scalars
    RUN/videos/openloop_{step}.gif   open-loop predictions

A checkpoint is written into a fresh directory that then replaces the old one, so a crash
while writing leaves the previous checkpoint intact.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from founder_gym.common.actions import ActionSpec
from founder_gym.common.checkpoint_io import load_weights
from founder_gym.common.errors import CheckpointError
from founder_gym.common.training_state import CHECKPOINT_DIR, WEIGHTS_FILE, read_state
from founder_gym.common.training_state import read_run_config as _read_run_config
from founder_gym.worldmodel.config import (
    WorldModelConfig,
    model_config_from_dict,
)

if TYPE_CHECKING:
    from founder_gym.worldmodel.model import WorldModel


def read_run_config(run: str | Path) -> dict[str, Any]:
    """``config.json`` of a world-model run.

    Raises:
        CheckpointError: missing.
    """
    return _read_run_config(run, "world-model")


def weights_hash(run: str | Path) -> str:
    """First 16 hex digits of the SHA-256 of the run's weights file."""
    path = Path(run) / CHECKPOINT_DIR / WEIGHTS_FILE
    if not path.exists():
        raise CheckpointError(f"{run}: no world-model weights ({path} is missing)")
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def load_world_model(run: str | Path, device: str | torch.device = "cpu") -> Any:
    """The trained :class:`~founder_gym.worldmodel.model.WorldModel` of a run, in eval mode.

    Raises:
        CheckpointError: the run has no config or no weights.
    """
    from founder_gym.worldmodel.model import WorldModel

    run = Path(run)
    config = read_run_config(run)
    read_state(run)
    model_config: WorldModelConfig = model_config_from_dict(config["model"])
    # Inference runs in what this machine does fastest, whatever the run trained in.
    model = WorldModel(model_config, int(config["action_dim"]), "auto", run_actions(run, config))
    load_weights(model, run / CHECKPOINT_DIR / WEIGHTS_FILE)
    return model.to(device).eval()


def run_actions(run: Path, config: dict[str, Any]) -> ActionSpec | None:
    """The action space a run's dataset had (None for runs recorded before action kinds).

    Raises:
        CheckpointError: an unreadable action record.
    """
    record = (config.get("dataset") or {}).get("actions")
    if record is None:
        return None
    try:
        return ActionSpec.from_dict(record, run / "config.json")
    except ValueError as error:
        raise CheckpointError(str(error)) from error


def with_dataset_actions(model: WorldModel, dataset: Any) -> WorldModel:
    """``model`` acting in the action space of ``dataset`` (an ``OfflineDataset``): a run
    recorded before action kinds takes the dataset's; a recorded one must match it.

    Raises:
        DatasetError: an action space other than the run's, or of another size.
    """
    from founder_gym.data.storage import DatasetError

    spec = dataset.action_spec
    if spec.dim != model.action_dim or (model.actions_recorded and model.actions != spec):
        raise DatasetError(
            f"{dataset.root}: actions {spec.describe()}, the world model was trained on "
            f"{model.actions.describe()}"
        )
    model.actions, model.actions_recorded = spec, True
    return model


def run_config_payload(
    model: WorldModelConfig, train: Any, action_dim: int, dataset: dict[str, Any]
) -> dict[str, Any]:
    """What ``config.json`` holds."""
    return {
        "model": asdict(model),
        "train": asdict(train),
        "action_dim": action_dim,
        "dataset": dataset,
    }
