"""One way to pick a named preset: every stage's config module has ``PRESETS`` (name ->
frozen config dataclass) and ``preset(name, **overrides)`` built on :func:`choose`.

The names are the same in every stage: ``tiny`` (tests, seconds), ``small`` (2 CPU cores,
minutes to an hour) and ``paper`` (the paper's sizes, for a GPU).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

C = TypeVar("C")
PRESET_NAMES = ("tiny", "small", "paper")


def choose(presets: Mapping[str, C], name: str, stage: str, **overrides: Any) -> C:
    """``presets[name]`` with the fields of ``overrides`` that are not ``None`` replaced.

    Raises:
        ValueError: an unknown preset name or field (the message lists the known ones).
    """
    if name not in presets:
        raise ValueError(f"unknown {stage} preset {name!r}; known: {', '.join(presets)}")
    chosen = presets[name]
    given = {k: v for k, v in overrides.items() if v is not None}
    known = {f.name for f in dataclasses.fields(chosen)}  # type: ignore[arg-type]
    unknown = sorted(set(given) - known)
    if unknown:
        raise ValueError(f"unknown {stage} options {unknown}; known: {', '.join(sorted(known))}")
    return dataclasses.replace(chosen, **given)  # type: ignore[type-var]
