"""Which expert drives which task, and loading it: the shipped experts by default.

- DMC locomotion: trained SAC actors (:mod:`.train`), shipped at three stages of their
  training run (``early``, ``middle``, ``final``; see :mod:`.store`).
- Franka Kitchen, Crafter and the reach toy: scripted controllers from privileged state
  (they have a single stage; dataset variety comes from action noise).

Every expert has ``task``, ``noise``, ``reset(env, seed)`` and ``act(env, observation)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

from founder_gym.common.errors import CheckpointError
from founder_gym.experts.store import STAGES, ActorExpert, shipped_path
from founder_gym.tasks import get_task

SCRIPTED_DOMAINS = ("kitchen", "crafter", "reach")
TRAINED_DOMAINS = ("cheetah", "walker", "stickman", "quadruped")


class Expert(Protocol):
    """What recording and evaluation need of an expert."""

    task: str
    noise: float

    def reset(self, env: Any, seed: int) -> None:
        """Start an episode."""

    def act(self, env: Any, observation: dict[str, Any]) -> Any:
        """The action for ``observation`` (``env`` gives scripted experts privileged access)."""


def expert_kind(task: str) -> str:
    """``"scripted"`` or ``"trained"`` for a task.

    Raises:
        ValueError: a task no expert drives (flips and MineDojo: prompted zero-shot).
    """
    spec = get_task(task)
    if spec.domain in SCRIPTED_DOMAINS:
        return "scripted"
    if spec.domain in TRAINED_DOMAINS and spec.task != "flip":
        return "trained"
    raise ValueError(
        f"no expert for {task!r}: experts drive the {', '.join(TRAINED_DOMAINS)} stand/walk/run "
        f"tasks and every {', '.join(SCRIPTED_DOMAINS)} task (flips are prompted zero-shot)"
    )


def _scripted(task: str, noise: float) -> Expert:
    domain = get_task(task).domain
    if domain == "kitchen":
        from founder_gym.experts.scripted_kitchen import KitchenScriptedExpert

        return KitchenScriptedExpert(task, noise)
    if domain == "crafter":
        from founder_gym.experts.scripted_crafter import CrafterScriptedExpert

        return CrafterScriptedExpert(task, noise)
    from founder_gym.experts.scripted_reach import ReachScriptedExpert

    return ReachScriptedExpert(task, noise)


def expert_file(task: str, stage: str = "final", folder: str | Path | None = None) -> Path:
    """The file of a trained expert's ``stage``: ``folder/{task}-{stage}.safetensors``, or the
    shipped one when ``folder`` is None."""
    if stage not in STAGES:
        raise ValueError(f"unknown expert stage {stage!r}; known: {STAGES}")
    if folder is None:
        return shipped_path(task, stage)
    return Path(folder) / f"{task}-{stage}.safetensors"


def load_expert(
    task: str,
    stage: str = "final",
    noise: float = 0.0,
    path: str | Path | None = None,
    folder: str | Path | None = None,
) -> Expert:
    """The expert of ``task``: a scripted controller, or a trained actor read from ``path``,
    from ``folder`` (``{task}-{stage}.safetensors``) or from the shipped experts.

    Raises:
        ValueError: a task without an expert, or a ``path`` given for a scripted one.
        CheckpointError: the trained expert's file is missing, unreadable, or for another task.
    """
    if expert_kind(task) == "scripted":
        if path is not None:
            raise ValueError(f"{task} is driven by a scripted expert; it takes no file ({path})")
        return _scripted(task, noise)
    file = Path(path) if path is not None else expert_file(task, stage, folder)
    if not file.exists():
        raise CheckpointError(
            f"{file}: no {stage} expert for {task}; train one with `founder-gym expert train "
            f"{task}` (or collect with --train-experts)"
        )
    expert = ActorExpert.from_file(file, noise)
    if expert.task != task:
        raise CheckpointError(f"{file}: an expert for {expert.task}, not {task}")
    return expert
