"""Prompt videos rendered from a domain's saved experts (cross-embodiment, cross-view).

``render_prompt_video`` runs a task's expert in that task's env, from any camera, and keeps
8 consecutive frames after a warm-up, so the clip shows the behaviour (a running gait, a
flip) rather than the reset pose. The expert is the SB3 model a dataset's collection saved
(its weights only: ``experts/{task}-expert.safetensors``, or the ``policy.pth`` of a legacy
SB3 zip read with ``torch.load(weights_only=True)``; nothing is unpickled) where the dataset
has one, else the task's shipped expert (:func:`founder_gym.experts.load.load_expert`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from founder_gym.tasks import get_task

PROMPT_FRAMES = 8
WARMUP_STEPS = 100


def expert_path(dataset: str | Path, task: str) -> Path:
    """Where a collection saved the expert of ``task``: its ``.safetensors`` file, or a
    legacy SB3 ``.zip`` when only that exists (the ``.safetensors`` path when neither does)."""
    from founder_gym.data.collect import EXPERTS_DIR
    from founder_gym.data.experts import EXPERT_SUFFIX, LEGACY_SUFFIX

    path = Path(dataset) / EXPERTS_DIR / f"{get_task(task).name}-expert{EXPERT_SUFFIX}"
    legacy = path.with_suffix(LEGACY_SUFFIX)
    return legacy if not path.is_file() and legacy.is_file() else path


def has_expert(dataset: str | Path, task: str) -> bool:
    """Whether :func:`render_prompt_video` finds an expert for ``task`` (the dataset's, or a
    shipped or scripted one)."""
    from founder_gym.experts.load import expert_file, expert_kind

    if expert_path(dataset, task).is_file():
        return True
    try:
        return expert_kind(task) == "scripted" or expert_file(get_task(task).name).is_file()
    except ValueError:  # no expert drives this task
        return False


def load_expert(path: Path, env: gym.Env) -> Any:
    """An SB3 SAC/PPO model over the env's privileged state, weights from ``path`` (a
    ``.safetensors`` expert with its record, or a legacy SB3 zip's ``policy.pth``).

    Raises:
        FileNotFoundError: no file at ``path``.
        CheckpointError: a file that is not weights-only, or written for another model.
    """
    from founder_gym.common.checkpoint_io import load_weights
    from founder_gym.data.experts import (
        LEGACY_SUFFIX,
        SB3_POLICY,
        load_sb3_expert,
        sb3_algorithm,
        sb3_policy_weights,
    )

    if not path.is_file():
        raise FileNotFoundError(f"no saved expert at {path}; collect the task's expert data first")
    if path.suffix != LEGACY_SUFFIX:
        return load_sb3_expert(path, env, seed=0, device="cpu", training=False)
    _, algorithm = sb3_algorithm(env.action_space)  # legacy: SB3's default sizes
    model = algorithm(SB3_POLICY, env, seed=0, verbose=0, device="cpu")
    load_weights(model.policy, sb3_policy_weights(path), origin=str(path))
    return model


def render_prompt_video(
    dataset: str | Path,
    task: str,
    camera: int | str | None = None,
    seed: int = 0,
    warmup: int = WARMUP_STEPS,
    frames: int = PROMPT_FRAMES,
    env_kwargs: dict[str, Any] | None = None,
) -> np.ndarray:
    """uint8 ``(frames, S, S, 3)`` of the task's expert, after ``warmup`` steps.

    Args:
        dataset: a dataset directory whose collection saved an SB3 expert of the task
            (else the shipped expert is used).
        task: task name or env id (its domain is the embodiment).
        camera: DMC camera id/name, or kitchen view (``main``, ``right``, ``top``).
    """
    from founder_gym.envs.wrappers import SB3ObservationWrapper

    spec = get_task(task)
    kwargs = dict(env_kwargs or {})
    if camera is not None:
        kwargs["view" if spec.domain == "kitchen" else "camera"] = camera
    env = gym.make(f"founder/{spec.name}-v0", **kwargs)
    path = expert_path(dataset, task)
    if path.is_file():
        model = load_expert(path, SB3ObservationWrapper(env, ("state",)))

        def act(obs: dict[str, Any]) -> Any:
            return model.predict(obs["state"], deterministic=True)[0]
    else:
        from founder_gym.experts.load import load_expert as shipped_expert

        expert = shipped_expert(spec.name)
        expert.reset(env, seed)

        def act(obs: dict[str, Any]) -> Any:
            return expert.act(env, obs)

    obs, _ = env.reset(seed=seed)
    images = []
    for t in range(warmup + frames):
        obs, _, term, trunc, _ = env.step(act(obs))
        if t >= warmup:
            images.append(obs["image"])
        if term or trunc:
            obs, _ = env.reset()
    env.close()
    return np.stack(images).astype(np.uint8)
