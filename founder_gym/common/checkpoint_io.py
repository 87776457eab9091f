"""Reading saved weights and configs back, with errors that say what does not match.

Every saved module is a safetensors file and every config a JSON object. A file written
for another model raises :class:`~founder_gym.common.errors.CheckpointError` naming the
file, the key (or field) and what was expected, never torch's bare ``RuntimeError`` or a
dataclass's ``TypeError``.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, TypeVar

import torch
from safetensors.torch import load_file

from founder_gym.common.errors import CheckpointError

C = TypeVar("C")


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a fsynced temporary file and an atomic rename: a
    kill leaves the previous file or the new one, never a part."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def read_weights(path: str | Path) -> dict[str, torch.Tensor]:
    """The tensors of a safetensors file.

    Raises:
        CheckpointError: missing or not a safetensors file.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: weights file is missing")
    try:
        return load_file(str(path))
    except Exception as error:  # safetensors raises its own error types
        raise CheckpointError(f"{path}: not a readable safetensors file ({error})") from error


def load_weights(
    module: torch.nn.Module, source: str | Path | dict[str, torch.Tensor], origin: str = ""
) -> torch.nn.Module:
    """Load ``source`` (a safetensors path or a state dict) into ``module`` after checking
    that both hold the same keys with the same shapes.

    Args:
        module: the freshly built module.
        source: its weights file, or tensors already read.
        origin: what to name in errors when ``source`` is a dict (e.g. the file it came from).

    Raises:
        CheckpointError: a missing or unexpected key, or a shape that differs; the message
            names the file, the key, the shape found and the shape expected.
    """
    name = str(source) if isinstance(source, (str, Path)) else (origin or "the weights")
    weights = read_weights(source) if isinstance(source, (str, Path)) else source
    expected = module.state_dict()
    missing = sorted(set(expected) - set(weights))
    unexpected = sorted(set(weights) - set(expected))
    what = type(module).__name__
    if missing:
        raise CheckpointError(
            f"{name}: key {missing[0]!r} of the {what} is missing "
            f"({len(missing)} missing); the file was written for another model"
        )
    if unexpected:
        raise CheckpointError(
            f"{name}: unexpected key {unexpected[0]!r} ({len(unexpected)} unexpected); "
            f"the file was not written for this {what}"
        )
    for key, tensor in expected.items():
        if tuple(weights[key].shape) != tuple(tensor.shape):
            raise CheckpointError(
                f"{name}: key {key!r} has shape {tuple(weights[key].shape)}, the {what} "
                f"expects {tuple(tensor.shape)}; the file was written for another size"
            )
    module.load_state_dict(weights)
    return module


def config_from_dict(cls: type[C], values: Any, source: str | Path) -> C:
    """Rebuild the dataclass ``cls`` from a stored JSON object.

    Lists are turned back into the tuples the dataclass declares.

    Raises:
        CheckpointError: not an object, an unknown or missing field, or a bad value; the
            message names ``source``, the field and the fields ``cls`` has.
    """
    name = cls.__name__
    if not isinstance(values, dict):
        raise CheckpointError(f"{source}: the {name} must be a JSON object, got {values!r}")
    known = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise CheckpointError(
            f"{source}: unknown {name} field {unknown[0]!r}; known fields: {', '.join(known)}"
        )
    required = [
        f
        for f, spec in known.items()
        if spec.default is dataclasses.MISSING
        and spec.default_factory is dataclasses.MISSING
        and f not in values
    ]
    if required:
        raise CheckpointError(f"{source}: {name} field {required[0]!r} is missing")
    given = {
        k: tuple(v) if isinstance(v, list) and isinstance(getattr(cls, k, None), tuple) else v
        for k, v in values.items()
    }
    try:
        return cls(**given)
    except (TypeError, ValueError) as error:
        raise CheckpointError(f"{source}: bad {name}: {error}") from error


def require_keys(values: dict[str, Any], keys: tuple[str, ...], source: str | Path) -> None:
    """Raise :class:`CheckpointError` naming ``source`` and the first key ``values`` lacks."""
    for key in keys:
        if key not in values:
            raise CheckpointError(f"{source}: key {key!r} is missing")
