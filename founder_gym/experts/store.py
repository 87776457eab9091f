"""Expert files: an actor's weights (safetensors) and its JSON record, and the experts
shipped with the package (``founder_gym/experts/weights/``).

``{name}.safetensors`` holds the actor's ``net.*`` tensors (``float16`` when shipped,
``float32`` in a training run) with the record also in its metadata; ``{name}.json`` is the
record: ``format``, ``algorithm``, ``task``, ``state_dim``, ``action_dim``, ``hidden``,
``log_std_bounds``, ``env_steps`` (of training when saved), ``fraction`` (of the run),
``eval_return`` and ``eval_normalized`` (deterministic policy, ground-truth reward).
Reading builds a fresh :class:`~founder_gym.experts.sac.Actor` and checks every key and
shape: nothing is unpickled.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import safe_open
from safetensors.torch import save

from founder_gym.common.checkpoint_io import atomic_write_bytes, load_weights, require_keys
from founder_gym.common.errors import CheckpointError
from founder_gym.experts.sac import Actor

EXPERT_FORMAT = 2
RECORD_KEY = "founder_gym.expert_actor"
RECORD_FIELDS = (
    "format",
    "algorithm",
    "task",
    "state_dim",
    "action_dim",
    "hidden",
    "log_std_bounds",
    "env_steps",
    "fraction",
)
SHIPPED_PACKAGE = "founder_gym.experts"
SHIPPED_DIR = "weights"
# The shipped snapshots of each RL expert (a training buffer's spread): the stage name and
# the fraction of its training run it was taken at.
STAGE_FRACTIONS = {"early": 0.25, "middle": 0.5, "final": 1.0}
STAGES = tuple(STAGE_FRACTIONS)


def save_actor(actor: Actor, record: dict[str, Any], path: Path, half: bool = False) -> Path:
    """Write ``actor``'s weights and ``record`` atomically to ``path`` and ``.json`` beside it."""
    require_keys(record, RECORD_FIELDS[1:], path)  # every field but the format
    record = {**record, "format": EXPERT_FORMAT}
    dtype = torch.float16 if half else torch.float32
    tensors = {k: v.detach().to(dtype).contiguous() for k, v in actor.state_dict().items()}
    data = save(tensors, metadata={RECORD_KEY: json.dumps(record)})
    atomic_write_bytes(path, data)
    atomic_write_bytes(path.with_suffix(".json"), (json.dumps(record, indent=1) + "\n").encode())
    return path


def load_actor(path: str | Path) -> tuple[Actor, dict[str, Any]]:
    """The actor and record of an expert file (weights only; float32).

    Raises:
        CheckpointError: missing, not safetensors, no record, or keys and shapes that do not
            match the record's network.
    """
    path = Path(path)
    if path.suffix != ".safetensors":
        raise CheckpointError(f"{path}: an expert must be a .safetensors file (never a pickle)")
    if not path.is_file():
        raise CheckpointError(f"{path}: expert file is missing")
    try:
        with safe_open(str(path), "pt") as f:
            metadata = f.metadata() or {}
            tensors = {key: f.get_tensor(key).float() for key in f.keys()}  # noqa: SIM118
        record = json.loads(metadata[RECORD_KEY])
    except KeyError as error:
        raise CheckpointError(f"{path}: no {RECORD_KEY!r} record in its metadata") from error
    except Exception as error:  # safetensors and json raise their own types
        raise CheckpointError(f"{path}: not a readable expert file ({error})") from error
    if not isinstance(record, dict):
        raise CheckpointError(f"{path}: the expert record is not a JSON object: {record!r}")
    require_keys(record, RECORD_FIELDS, path)
    if record["format"] != EXPERT_FORMAT:
        raise CheckpointError(f"{path}: format {record['format']!r}, expected {EXPERT_FORMAT}")
    try:
        actor = Actor(
            int(record["state_dim"]),
            int(record["action_dim"]),
            tuple(int(n) for n in record["hidden"]),
            tuple(float(x) for x in record["log_std_bounds"]),  # type: ignore[arg-type]
        )
    except (TypeError, ValueError) as error:
        raise CheckpointError(f"{path}: cannot build its actor from {record}: {error}") from error
    load_weights(actor, tensors, origin=str(path))
    actor.eval()
    return actor, record


def shipped_dir() -> Path:
    """The folder of the shipped experts inside the installed package."""
    return Path(str(resources.files(SHIPPED_PACKAGE))) / SHIPPED_DIR


def shipped_path(task: str, stage: str = "final") -> Path:
    """``weights/{task}-{stage}.safetensors`` of the shipped experts."""
    if stage not in STAGES:
        raise ValueError(f"unknown expert stage {stage!r}; known: {STAGES}")
    return shipped_dir() / f"{task}-{stage}.safetensors"


class ActorExpert:
    """A trained actor acting on the privileged state, with optional exploration noise.

    Args:
        actor: the network.
        record: its record (``task`` names what it was trained on).
        noise: standard deviation of Gaussian noise added to the deterministic action
            (then clipped to [-1, 1]); 0 for the plain policy.
    """

    def __init__(self, actor: Actor, record: dict[str, Any], noise: float = 0.0) -> None:
        if noise < 0:
            raise ValueError(f"noise must be >= 0, got {noise}")
        self.actor = actor
        self.record = record
        self.task = str(record["task"])
        self.noise = noise
        self._rng = np.random.default_rng(0)

    @classmethod
    def from_file(cls, path: str | Path, noise: float = 0.0) -> ActorExpert:
        """Load an expert file (see :func:`load_actor`)."""
        actor, record = load_actor(path)
        return cls(actor, record, noise)

    def reset(self, env: Any, seed: int) -> None:
        """Start an episode (seeds the noise)."""
        self._rng = np.random.default_rng(seed)

    def act(self, env: Any, observation: dict[str, Any]) -> np.ndarray:
        """The action ``(A,)`` for ``observation["state"]`` ``(D,)``."""
        state = torch.as_tensor(np.asarray(observation["state"], np.float32))[None]
        if state.shape[1] != self.record["state_dim"]:
            raise ValueError(
                f"expert for {self.task} takes states of size {self.record['state_dim']}, got "
                f"{state.shape[1]}"
            )
        action = self.actor.act(state, deterministic=True)[0].numpy()
        if self.noise:
            action = action + self._rng.normal(0.0, self.noise, action.shape)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def snapshot_path(run: str | Path, task: str, fraction: float) -> Path:
    """A training run's snapshot at ``fraction``: ``RUN/snapshots/{task}-{percent:03d}``."""
    return Path(run) / "snapshots" / f"{task}-{round(100 * fraction):03d}.safetensors"


def stage_snapshots(run: str | Path, task: str, partial: bool = False) -> dict[str, Path]:
    """The snapshot of a run that each stage is taken from: the one at the stage's fraction
    of the run (of the steps it actually ran, when it stopped early and kept a snapshot at
    every checkpoint: the nearest of those, each stage's later than the one before where
    the run has one, ties to the later).

    Args:
        partial: a run that has not finished gives its latest checkpoint snapshot as the
            final stage (the run so far), where it keeps one at every checkpoint.
    """
    final = snapshot_path(run, task, 1.0)
    every = sorted((Path(run) / "snapshots").glob(f"{task}-step*.json"))
    if partial and every and not final.with_suffix(".json").exists():
        final = every[-1].with_suffix(".safetensors")  # zero-padded steps sort in order
    if not every or not final.with_suffix(".json").exists():
        return {s: snapshot_path(run, task, f) for s, f in STAGE_FRACTIONS.items()}
    steps = {p: json.loads(p.read_text())["env_steps"] for p in every}
    last = json.loads(final.with_suffix(".json").read_text())["env_steps"]
    chosen = {"final": final}
    after = -1  # each stage comes later in the run than the one before, where it can
    for stage, fraction in STAGE_FRACTIONS.items():
        if stage != "final":
            later = [p for p in steps if steps[p] > after] or list(steps)
            # ties go to the later snapshot
            nearest = min(later, key=lambda p: (abs(steps[p] - fraction * last), -steps[p]))
            chosen[stage] = nearest.with_suffix(".safetensors")
            after = steps[nearest]
    return {s: chosen[s] for s in STAGES}


def export_stages(
    run: str | Path, task: str, out: str | Path, half: bool = True, partial: bool = False
) -> list[Path]:
    """Copy a training run's stage snapshots (:func:`stage_snapshots`) to
    ``out/{task}-{stage}.safetensors`` (``float16`` by default, as shipped); with
    ``partial``, an unfinished run's latest snapshot is the final stage and every record
    says ``"partial": true``.

    Raises:
        CheckpointError: a snapshot is missing (the run has not got that far).
    """
    written = []
    for stage, source in stage_snapshots(run, task, partial).items():
        actor, record = load_actor(source)
        if record["task"] != task:
            raise CheckpointError(f"{run}: a run of {record['task']}, not {task}")
        record = {k: v for k, v in record.items() if k != "format"} | {"stage": stage}
        if partial:
            record["partial"] = not snapshot_path(run, task, 1.0).with_suffix(".json").exists()
        written.append(save_actor(actor, record, Path(out) / f"{task}-{stage}.safetensors", half))
    return written
