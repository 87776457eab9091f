"""A saved FOUNDER agent on disk: what :meth:`Founder.save` writes and :meth:`Founder.load`
reads back (safetensors + JSON, every file checked)::

    AGENT/agent.json                format, domain, preset, reward, seed, prompt, VLM,
                                    every module's config, the action space (``actions``:
                                    kind, nvec, start), where it was trained
    AGENT/world_model.safetensors   the world model
    AGENT/behavior.safetensors      actor, critics, normalisers
    AGENT/mapping.safetensors       Q(z | e) (goals for new samples)
    AGENT/goal.safetensors          goal (1, G) and prompt embedding (1, E) (zeros for a
                                    universal agent, whose goals come from its prompts)
    AGENT/aligner.safetensors       the text-to-video aligner (grounds new text prompts)
"""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import save_file

from founder_gym.behavior.config import BehaviorConfig
from founder_gym.behavior.learner import ImaginationLearner
from founder_gym.behavior.train import recorded_actions
from founder_gym.common import distributed
from founder_gym.common.actions import ActionSpec
from founder_gym.common.checkpoint_io import (
    config_from_dict,
    load_weights,
    read_weights,
    require_keys,
)
from founder_gym.common.errors import CheckpointError
from founder_gym.grounding.config import MappingConfig
from founder_gym.grounding.mapping import MappingFunction
from founder_gym.worldmodel.config import WorldModelConfig
from founder_gym.worldmodel.model import WorldModel

AGENT_FILE = "agent.json"
AGENT_FORMAT = 1
FILES = {
    "wm": "world_model.safetensors",
    "learner": "behavior.safetensors",
    "mapping": "mapping.safetensors",
    "goal": "goal.safetensors",
    "aligner": "aligner.safetensors",
}
REQUIRED = ("format", "domain", "preset", "reward", "seed", "prompt", "vlm", "world_model")
REQUIRED += ("mapping", "behavior", "discrete", "feat_size")


@dataclass
class FounderParts:
    """Everything a learned FOUNDER policy consists of.

    Attributes:
        wm: the world model (filters the state from observations).
        learner: actor and critics.
        mapping: Q(z | e) (goals are sampled from it when ``behavior.goal_sample``).
        goal: ``(1, G)`` what the policy is conditioned on.
        embedding: ``(1, E)`` the prompt's VLM embedding.
        behavior: the behaviour config the policy was trained with.
        actions: the action space (kind, slot sizes) the policy acts in.
        modules: the reward's trained modules by name (absent after a reload).
        behavior_dir: where it was trained (absent after a reload).
    """

    wm: WorldModel
    learner: ImaginationLearner
    mapping: MappingFunction
    goal: torch.Tensor
    embedding: torch.Tensor
    behavior: BehaviorConfig
    actions: ActionSpec
    modules: dict[str, torch.nn.Module] | None = None
    behavior_dir: Path | None = None


def _tensors(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().contiguous() for k, v in module.state_dict().items()}


def write_agent(
    path: str | Path,
    parts: FounderParts,
    meta: dict[str, Any],
    aligner: Path | None = None,
) -> Path:
    """Write ``parts`` and ``meta`` (domain, preset, reward, ...) to ``path`` atomically
    (a temporary folder replaces the old one); ``aligner``, the run's aligner file, is copied
    in so that the agent grounds new text prompts without its run. With data-parallel
    ranks, rank 0 writes the one copy and every rank returns once it is complete."""
    path = Path(path)
    if distributed.is_main():
        _write_agent(path, parts, meta, aligner)
    distributed.barrier()
    return path


def _write_agent(
    path: Path, parts: FounderParts, meta: dict[str, Any], aligner: Path | None
) -> None:
    tmp = path.with_name(path.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    save_file(_tensors(parts.wm), str(tmp / FILES["wm"]))
    save_file(_tensors(parts.learner), str(tmp / FILES["learner"]))
    save_file(_tensors(parts.mapping), str(tmp / FILES["mapping"]))
    goals = {"goal": parts.goal.detach().clone(), "embedding": parts.embedding.detach().clone()}
    save_file(goals, str(tmp / FILES["goal"]))
    if aligner is not None:
        shutil.copyfile(aligner, tmp / FILES["aligner"])
    full = {
        "format": AGENT_FORMAT,
        **meta,
        "world_model": {"model": asdict(parts.wm.config), "action_dim": parts.wm.action_dim},
        "mapping": {"embed_dim": parts.mapping.embed_dim, "config": asdict(parts.mapping.config)},
        "behavior": asdict(parts.behavior),
        "discrete": parts.actions.discrete,
        "actions": parts.actions.to_dict(),
        "feat_size": parts.wm.config.feat_size,
    }
    full["trained_in"]["behavior"] = str(parts.behavior_dir) if parts.behavior_dir else None
    (tmp / AGENT_FILE).write_text(json.dumps(full, indent=2))
    if path.exists():
        shutil.rmtree(path)
    tmp.rename(path)


def read_agent_meta(path: str | Path) -> dict[str, Any]:
    """``agent.json`` of a saved agent, checked for its format and keys.

    Raises:
        FileNotFoundError: not a saved agent.
        CheckpointError: another format version, or a key missing.
    """
    path = Path(path)
    meta_path = path / AGENT_FILE
    if not meta_path.is_file():
        raise FileNotFoundError(f"{path} is not a saved FOUNDER agent ({meta_path} is missing)")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as error:
        raise CheckpointError(f"{meta_path}: not valid JSON ({error})") from error
    if not isinstance(meta, dict):
        raise CheckpointError(f"{meta_path}: must hold a JSON object")
    if meta.get("format") != AGENT_FORMAT:
        raise CheckpointError(
            f"{meta_path}: format {meta.get('format')!r}, this version reads format "
            f"{AGENT_FORMAT}; save the agent again with this version"
        )
    require_keys(meta, REQUIRED, meta_path)
    return meta


def read_parts(path: str | Path, meta: dict[str, Any]) -> FounderParts:
    """Rebuild every module of a saved agent from its files (shapes checked).

    Raises:
        CheckpointError: a file missing, a config field unknown, a key or shape that does not
            match (the message names the file and the key).
    """
    path = Path(path)
    source = path / AGENT_FILE
    require_keys(meta["world_model"], ("model", "action_dim"), source)
    require_keys(meta["mapping"], ("embed_dim", "config"), source)
    wm_config = config_from_dict(WorldModelConfig, meta["world_model"]["model"], source)
    action_dim = int(meta["world_model"]["action_dim"])
    try:
        actions = recorded_actions(meta, action_dim, source)
    except ValueError as error:
        raise CheckpointError(str(error)) from error
    wm = WorldModel(wm_config, action_dim, actions=actions)
    load_weights(wm, path / FILES["wm"])
    behavior = config_from_dict(BehaviorConfig, meta["behavior"], source)
    goals = read_weights(path / FILES["goal"])
    require_keys(goals, ("goal", "embedding"), path / FILES["goal"])
    learner = ImaginationLearner(
        int(meta["feat_size"]), actions, behavior, int(goals["goal"].shape[-1])
    )
    load_weights(learner, path / FILES["learner"])
    mapping_config = config_from_dict(MappingConfig, meta["mapping"]["config"], source)
    mapping = MappingFunction(int(meta["mapping"]["embed_dim"]), wm.config, mapping_config)
    load_weights(mapping, path / FILES["mapping"])
    return FounderParts(
        wm.eval(),
        learner.eval(),
        mapping.eval(),
        goals["goal"],
        goals["embedding"],
        behavior,
        actions,
    )
