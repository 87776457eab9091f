"""Evaluation episodes fanned out over a Ray cluster (``founder-gym evaluate --backend ray``).

The ``n`` episodes are cut into contiguous chunks, one Ray task each; chunk ``[a, b)`` runs
:func:`~founder_gym.eval.evaluate.evaluate` on episodes ``a..b-1`` with their own reset
seeds (``seed + i``) and prompts, so every episode is the one the local backend runs, and
the chunks' results are merged into one result of the same form.

The agent travels as its folder (each task loads it with
:func:`~founder_gym.agents.kinds.load_agent`: safetensors and JSON, on a filesystem the
workers share) or, from Python, as the object itself (Ray serialises it in memory).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from founder_gym.common.ray_cluster import ray_session
from founder_gym.eval.evaluate import Prompt, episode_prompts, evaluate

WORKER_TORCH_THREADS = 1  # one intra-op thread per task: K tasks on K cores
PER_EPISODE = ("returns", "normalized", "success", "final_state", "prompt")


def chunks(n_episodes: int, workers: int) -> list[tuple[int, int]]:
    """``[a, b)`` ranges covering ``0..n_episodes - 1`` in at most ``workers`` near-equal
    contiguous pieces."""
    pieces = max(1, min(workers, n_episodes))
    edges = np.linspace(0, n_episodes, pieces + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in itertools.pairwise(edges) if b > a]


def _evaluate_chunk(
    agent: Any, env_id: str, prompts: list[Prompt | None], seed: int, kwargs: dict[str, Any]
) -> dict[str, Any]:
    """One Ray task: load the agent (when given as a folder) and run its episodes."""
    import torch

    torch.set_num_threads(WORKER_TORCH_THREADS)
    if isinstance(agent, str | Path):
        from founder_gym.agents.kinds import load_agent

        agent = load_agent(agent, env_id)
    return evaluate(agent, env_id, prompts, n_episodes=len(prompts), seed=seed, **kwargs)


def merge(results: list[dict[str, Any]]) -> dict[str, Any]:
    """One result from the results of consecutive episode chunks (per-step lists padded
    with zeros to the longest chunk, as one vector env pads ended episodes)."""
    merged: dict[str, Any] = {"env_id": results[0]["env_id"], "video": None}
    for key in PER_EPISODE:
        merged[key] = [x for r in results for x in r[key]]
    for key in ("rewards", "trace"):
        if results[0][key] is None:
            merged[key] = None
            continue
        steps = max(len(r[key]) for r in results)
        parts = []
        for r in results:
            width = len(r["returns"])
            block = np.zeros((steps, width))
            if r[key]:
                block[: len(r[key])] = np.asarray(r[key], float)
            parts.append(block)
        merged[key] = np.concatenate(parts, 1).tolist()
    returns = np.asarray(merged["returns"], float)
    merged["mean_return"] = float(returns.mean())
    merged["mean_normalized"] = float(np.mean(merged["normalized"]))
    has_success = any(s is not None for s in merged["success"])
    merged["success_rate"] = (
        float(np.mean([bool(s) for s in merged["success"]])) if has_success else None
    )
    return merged


def evaluate_on_ray(
    agent: Any,
    env_id: str,
    prompt: Prompt | Sequence[Prompt] | None = None,
    n_episodes: int = 10,
    seed: int = 0,
    workers: int = 2,
    address: str | None = None,
    deterministic: bool = True,
    env_kwargs: dict[str, Any] | None = None,
    max_steps: int | None = None,
    trace_fn: Callable[[Any], np.ndarray] | None = None,
) -> dict[str, Any]:
    """:func:`~founder_gym.eval.evaluate.evaluate` with the episodes run as Ray tasks.

    Args:
        agent: a saved agent's folder (loaded by each task) or a policy object.
        workers: chunks of episodes (and the CPUs of a local Ray instance).
        address: a running Ray cluster (default ``$RAY_ADDRESS``, else a local instance).
        the rest: as for :func:`~founder_gym.eval.evaluate.evaluate` (no video: each task
            would write its own).

    Raises:
        ValueError: ``n_episodes < 1`` or a prompt list of another length.
        ImportError: Ray is not installed.
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    prompts = episode_prompts(prompt, n_episodes)
    kwargs = {
        "deterministic": deterministic,
        "env_kwargs": env_kwargs,
        "max_steps": max_steps,
        "trace_fn": trace_fn,
    }
    pieces = chunks(n_episodes, workers)
    with ray_session(workers, address) as ray:
        task = ray.remote(num_cpus=1)(_evaluate_chunk)
        shared = ray.put(agent)  # one copy of the agent in the object store
        refs = [task.remote(shared, env_id, prompts[a:b], seed + a, kwargs) for a, b in pieces]
        results = ray.get(refs)
    return merge(results)
