"""Prompts read from the observation, grounded in goal states once and cached.

A universal agent's ``predict`` gets the env's dict observation; each env's prompt is its
``prompt`` text, or its ``prompt_video`` where the text is empty. :class:`PromptGoals`
grounds a prompt the first time it is seen (VLM -> aligner for text -> ``Q`` -> ``z_g``) and
keeps its goal under an integer key, so that a goal is computed once per prompt, never per
step.
"""

from __future__ import annotations

import hashlib
import re
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from founder_gym.behavior.policy import GoalFn, GoalRequest
from founder_gym.grounding.mapping import MappingFunction

Prompt = str | np.ndarray


def embed_prompt(vlm: Any, prompt: Prompt, aligner: Callable[[], Any]) -> torch.Tensor:
    """``(1, dim)`` VLM embedding of a text prompt (through the aligner ``aligner()``
    returns, normalised) or of an 8-frame uint8 ``(F, H, W, 3)`` video prompt.

    Raises:
        ValueError: an empty text or a video of another rank.
        TypeError: a prompt that is neither ``str`` nor a uint8 video array.
    """
    if isinstance(prompt, str):
        if not prompt.strip():
            raise ValueError("the text prompt is empty")
        align = aligner()
        with torch.no_grad():
            return torch.nn.functional.normalize(align(vlm.embed_text([prompt])), dim=-1)
    if isinstance(prompt, np.ndarray):
        if prompt.ndim != 4:
            raise ValueError(f"a video prompt must be uint8 (F, H, W, 3), got shape {prompt.shape}")
        return vlm.embed_video(prompt[None])
    raise TypeError(
        f"a prompt must be a str or a uint8 (F, H, W, 3) array, got {type(prompt).__name__}"
    )


def prompt_key(prompt: Prompt) -> str:
    """A directory name for a prompt: its words (text) or a hash (video)."""
    if isinstance(prompt, str):
        words = re.sub(r"[^a-z0-9]+", "-", prompt.lower()).strip("-")[:48]
        return f"{words}-{hashlib.sha256(prompt.encode()).hexdigest()[:8]}"
    return f"video-{hashlib.sha256(np.ascontiguousarray(prompt).tobytes()).hexdigest()[:12]}"


def prompt_digest(prompt: Prompt) -> int:
    """A stable int64 key of a text or video prompt (the first 60 bits of its SHA-256)."""
    if isinstance(prompt, str):
        data = b"text:" + prompt.encode()
    else:
        video = np.ascontiguousarray(prompt)
        data = b"video:" + str(video.shape).encode() + video.tobytes()
    return int(hashlib.sha256(data).hexdigest()[:15], 16)


def observation_prompts(observation: Any, n: int) -> list[Prompt]:
    """The prompt of each of ``n`` envs in a (batched) founder-gym dict observation.

    Raises:
        ValueError: no ``prompt`` / ``prompt_video`` keys, or an env with neither a text nor
            a (non-blank) video prompt.
    """
    if not isinstance(observation, dict) or "prompt" not in observation:
        raise ValueError(
            "a universal agent reads its prompt from the observation: pass the env's dict "
            "observation (with 'prompt' and 'prompt_video'), not only its image"
        )
    texts = observation["prompt"]
    texts = [texts] if isinstance(texts, str) else [str(t) for t in texts]
    videos = observation.get("prompt_video")
    if videos is not None:
        videos = np.asarray(videos)
        if videos.ndim == 4:
            videos = videos[None]
    if len(texts) != n:
        raise ValueError(f"{len(texts)} prompts for {n} observations")
    prompts: list[Prompt] = []
    for i, text in enumerate(texts):
        if text.strip():
            prompts.append(text)
        elif videos is not None and videos[i].any():
            prompts.append(videos[i])
        else:
            raise ValueError(f"env {i} has neither a text prompt nor a video prompt")
    return prompts


class PromptGoals:
    """Goals of prompts, grounded once each.

    Args:
        embed: ``prompt -> (1, E)`` its VLM embedding (text through the aligner).
        mapping: ``Q(z | e)``.
        sample: each goal re-selection draws a fresh sample of ``Q(z | e_g)`` (the paper's
            Minecraft choice) rather than taking its mean.
        on_new: called with ``(prompt, seconds)`` after a prompt is grounded.
    """

    def __init__(
        self,
        embed: Callable[[Prompt], torch.Tensor],
        mapping: MappingFunction,
        sample: bool = False,
        on_new: Callable[[Prompt, float], None] | None = None,
    ) -> None:
        self.embed, self.mapping, self.sample, self.on_new = embed, mapping, sample, on_new
        self.goal_fns: dict[int, GoalFn] = {}
        self.goals: dict[int, torch.Tensor] = {}

    def ground(self, prompt: Prompt) -> int:
        """Ground ``prompt`` (if new) and return its key."""
        key = prompt_digest(prompt)
        if key in self.goal_fns:
            return key
        import time

        began = time.perf_counter()
        embedding = self.embed(prompt)
        with torch.no_grad():
            goal = self.mapping.goal(embedding)
        self.goals[key] = goal
        if self.sample:
            mapping = self.mapping

            def fn(n: int, generator: torch.Generator) -> torch.Tensor:
                with torch.no_grad():
                    return mapping.goal(embedding.expand(n, -1), sample=True, generator=generator)
        else:

            def fn(n: int, generator: torch.Generator) -> torch.Tensor:
                return goal.expand(n, -1)

        self.goal_fns[key] = fn
        if self.on_new is not None:
            self.on_new(prompt, time.perf_counter() - began)
        return key

    def request(self, prompts: list[Prompt]) -> GoalRequest:
        """The per-env goals of ``prompts`` (one per env)."""
        keys = np.array([self.ground(p) for p in prompts], np.int64)
        return GoalRequest(keys, self.goal_fns)


class IgnoredPrompts:
    """A per-prompt agent acts toward its own prompt: it warns, once per other prompt, that
    it ignores the one in the observation. ``agent`` names the agent in the warning."""

    def __init__(self, agent: str = "FOUNDER") -> None:
        self.seen: set[int] = set()
        self.agent = agent

    def check(self, observation: Any, n: int, own: int, own_text: str | None) -> None:
        """Warn for each prompt of ``observation`` (``n`` envs) that is not ``own`` (a
        :func:`prompt_digest`) and was not warned about before."""
        if not isinstance(observation, dict) or "prompt" not in observation:
            return
        for prompt in observation_prompts(observation, n):
            digest = prompt_digest(prompt)
            if digest == own or digest in self.seen:
                continue
            self.seen.add(digest)
            shown = prompt if isinstance(prompt, str) else "<video>"
            warnings.warn(
                f"this {self.agent} agent was trained for the prompt {own_text!r} and acts "
                f"toward it; it ignores the observation's prompt {shown!r} (a universal "
                "FOUNDER agent, learned with learn(dataset) and no prompt, acts on any prompt)",
                stacklevel=4,
            )
