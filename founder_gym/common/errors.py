"""The exceptions of the pipeline's stages (the CLI prints them as one line)."""

from __future__ import annotations


class CheckpointError(FileNotFoundError):
    """A run directory or saved module without a usable checkpoint or config: missing, or
    written for another model (the message names the file, the key and what was expected)."""


class NonFiniteLossError(FloatingPointError):
    """A loss term or a gradient norm became NaN or infinite (the message names the term)."""
