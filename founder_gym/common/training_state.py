"""Resumable training state shared by every trained stage (world model, VLM, grounding).

A run directory ``RUN`` holds::

    RUN/config.json                  what the run trains (configs, data)
    RUN/checkpoint/model.safetensors weights
    RUN/checkpoint/optimizer.pt      optimiser state (tensors and numbers: weights_only loadable)
    RUN/checkpoint/rng.pt            torch RNG state
    RUN/checkpoint/state.json        step, and whatever else the stage needs to resume exactly

A checkpoint is written into a fresh directory that then replaces the old one, so a crash
while writing leaves the previous checkpoint intact.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import save_file

from founder_gym.common import distributed
from founder_gym.common.checkpoint_io import load_weights
from founder_gym.common.errors import CheckpointError

CONFIG_FILE = "config.json"
CHECKPOINT_DIR = "checkpoint"
WEIGHTS_FILE = "model.safetensors"
OPTIMIZER_FILE = "optimizer.pt"
STATE_FILE = "state.json"
RNG_FILE = "rng.pt"


def write_checkpoint(
    run: Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer, state: dict[str, Any]
) -> Path:
    """Write weights, optimiser state, ``state`` (JSON) and the torch RNG state atomically."""
    final = run / CHECKPOINT_DIR
    tmp = run / f".{CHECKPOINT_DIR}.tmp"
    old = run / f".{CHECKPOINT_DIR}.old"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    tensors = {k: v.detach().contiguous().cpu() for k, v in model.state_dict().items()}
    save_file(tensors, str(tmp / WEIGHTS_FILE))
    torch.save(optimizer.state_dict(), tmp / OPTIMIZER_FILE)
    torch.save({"torch": torch.get_rng_state()}, tmp / RNG_FILE)
    (tmp / STATE_FILE).write_text(json.dumps(state, indent=2))
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)
    return final


def _recover(run: Path) -> None:
    """Finish a replacement a crash interrupted (the old checkpoint was moved aside)."""
    final, old = run / CHECKPOINT_DIR, run / f".{CHECKPOINT_DIR}.old"
    if not final.exists() and old.exists():
        os.replace(old, final)


def read_state(run: str | Path) -> dict[str, Any]:
    """The ``state.json`` of a run's checkpoint.

    Raises:
        CheckpointError: no checkpoint in ``run``.
    """
    run = Path(run)
    _recover(run)
    path = run / CHECKPOINT_DIR / STATE_FILE
    if not path.exists():
        raise CheckpointError(f"{run}: no checkpoint to resume from ({path} is missing)")
    return json.loads(path.read_text())


def load_training_state(
    run: Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer
) -> dict[str, Any]:
    """Restore weights, optimiser and RNG state; returns ``state.json``."""
    state = read_state(run)
    ckpt = run / CHECKPOINT_DIR
    if not (ckpt / OPTIMIZER_FILE).exists():
        source = state.get("installed_from")
        origin = f" (installed from the bundle {source})" if source else ""
        raise CheckpointError(
            f"{run}: the checkpoint at step {state.get('step')} has no optimiser state{origin}, "
            "so it cannot be trained further; train this stage in another run directory"
        )
    load_weights(model, ckpt / WEIGHTS_FILE)
    optimizer.load_state_dict(torch.load(ckpt / OPTIMIZER_FILE, weights_only=True))
    rng = torch.load(ckpt / RNG_FILE, weights_only=True)
    torch.set_rng_state(rng["torch"])
    return state


def read_run_config(run: str | Path, kind: str = "training") -> dict[str, Any]:
    """``config.json`` of a run.

    Raises:
        CheckpointError: missing.
    """
    path = Path(run) / CONFIG_FILE
    if not path.exists():
        raise CheckpointError(f"{run}: not a {kind} run ({path} is missing)")
    return json.loads(path.read_text())


def write_run_config(run: Path, payload: dict[str, Any]) -> None:
    """``run/config.json``, atomically; only rank 0 writes under data parallelism."""
    if not distributed.is_main():
        return
    run.mkdir(parents=True, exist_ok=True)
    tmp = run / f".{CONFIG_FILE}.tmp"
    tmp.write_text(json.dumps(payload, indent=2, sort_keys=True))
    os.replace(tmp, run / CONFIG_FILE)


def stage_done(run: str | Path, steps: int) -> bool:
    """Whether ``run``'s checkpoint has reached ``steps`` (False without a checkpoint)."""
    try:
        return int(read_state(run)["step"]) >= steps
    except CheckpointError:
        return False


def stage_started(run: str | Path) -> bool:
    """Whether ``run`` holds a stage's config and checkpoint (so it can be resumed)."""
    run = Path(run)
    return (run / CONFIG_FILE).exists() and (run / CHECKPOINT_DIR).exists()
