"""Stage 1 of FOUNDER: a DreamerV3 world model (RSSM) learned offline from pixels and actions.

``config`` (typed presets) -> ``networks`` (encoder, decoder) + ``rssm`` -> ``model``
(:class:`WorldModel`) -> ``trainer`` (resumable training) -> ``evaluate`` (held-out
quality) and ``encode`` (posterior states for the grounding stage).
"""

from founder_gym.common.errors import CheckpointError
from founder_gym.worldmodel.checkpoint import load_world_model
from founder_gym.worldmodel.config import PRESETS, TrainConfig, WorldModelConfig, preset
from founder_gym.worldmodel.model import WorldModel
from founder_gym.worldmodel.rssm import State

__all__ = [
    "PRESETS",
    "CheckpointError",
    "State",
    "TrainConfig",
    "WorldModel",
    "WorldModelConfig",
    "load_world_model",
    "preset",
]
