"""Reward methods of the comparison: one protocol (:class:`~founder_gym.methods.base.RewardMethod`),
one class per method, one table.

Adding a method is one new module with its class and one line in :data:`METHODS` (name ->
title and ``module:Class`` entry point, imported only when the method is used).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from founder_gym.methods.base import RewardMethod


@dataclass(frozen=True)
class MethodEntry:
    """A registered method: its column title and where its class lives."""

    title: str
    entry_point: str


METHODS: dict[str, MethodEntry] = {
    "temporal_distance": MethodEntry(
        "FOUNDER", "founder_gym.methods.founder:TemporalDistanceMethod"
    ),
    "cosine": MethodEntry("FOUNDER w/o TempD", "founder_gym.methods.founder:CosineMethod"),
    "wm_clip": MethodEntry("WM-CLIP", "founder_gym.methods.wm_clip:WMClipMethod"),
    "genrl": MethodEntry("GenRL", "founder_gym.methods.genrl:GenRLMethod"),
    "genrl_tempd": MethodEntry("GenRL-TempD", "founder_gym.methods.genrl:GenRLTempDMethod"),
    "genrl_founder_wm": MethodEntry(
        "GenRL (FOUNDER's WM)", "founder_gym.methods.genrl:GenRLFounderWMMethod"
    ),
}


def check_method(name: str) -> str:
    """``name`` when it is a registered method.

    Raises:
        ValueError: unknown method (the message lists the known ones).
    """
    if name not in METHODS:
        raise ValueError(f"reward must be one of {tuple(METHODS)}, got {name!r}")
    return name


def get_method(name: str) -> RewardMethod:
    """A fresh instance of the registered method ``name`` (raises ValueError when unknown)."""
    module, cls = METHODS[check_method(name)].entry_point.split(":")
    return getattr(importlib.import_module(module), cls)()


__all__ = ["METHODS", "MethodEntry", "check_method", "get_method"]
