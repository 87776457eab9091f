"""MineCLIP's "direct" reward with any VLM (the paper's appendix, MineCLIP-IQL).

The clip of a step is scored against ``N_T`` prompts, the task's prompt and ``N_T - 1``
negatives: ``P_G = softmax(scale * cos(clip, prompts))[task]`` and the reward is
``max(P_G - 1 / N_T, 0)``, the probability above that of a random guess (thresholded at
zero). Negatives of a text prompt are, by default, the domain's other task prompts (the
task table's); a video prompt is compared with video embeddings, by default clips drawn
from the dataset (a text negative and a video prompt would not share a similarity scale).
"""

from __future__ import annotations

import numpy as np
import torch

from founder_gym.tasks import tasks_of_domain


def default_negatives(domain: str, prompt: str) -> list[str]:
    """The prompts of ``domain``'s tasks, without ``prompt`` itself (case and spaces aside)."""
    own = " ".join(prompt.lower().split())
    seen, out = {own}, []
    for spec in tasks_of_domain(domain):
        key = " ".join(spec.prompt.lower().split())
        if key not in seen:
            seen.add(key)
            out.append(spec.prompt)
    return out


def sample_clips(embeddings: list[torch.Tensor], count: int, seed: int) -> torch.Tensor:
    """``count`` distinct step embeddings ``(count, D)`` drawn from per-episode ``(N_i + 1, D)``
    tensors (all of them when there are fewer)."""
    flat = torch.cat(embeddings)
    rng = np.random.default_rng(seed)
    index = rng.choice(len(flat), size=min(count, len(flat)), replace=False)
    return flat[torch.from_numpy(np.sort(index))]


def prompt_probability_reward(
    clips: torch.Tensor, prompt: torch.Tensor, negatives: torch.Tensor, logit_scale: float
) -> torch.Tensor:
    """``max(P_G - 1 / N_T, 0)`` of each clip.

    Args:
        clips: ``(N, D)`` clip embeddings.
        prompt: ``(D,)`` or ``(1, D)`` the task prompt's embedding.
        negatives: ``(N_T - 1, D)`` the other prompts' embeddings.
        logit_scale: the softmax's inverse temperature on cosine similarities.

    Returns:
        float32 ``(N,)`` in ``[0, 1 - 1 / N_T]``.

    Raises:
        ValueError: no negatives (one prompt's probability is always 1).
    """
    if len(negatives) == 0:
        raise ValueError(
            "the prompt-probability reward needs at least one negative prompt "
            "(with one prompt its probability is always 1)"
        )
    candidates = torch.cat([prompt.reshape(1, -1), negatives]).float()
    candidates = torch.nn.functional.normalize(candidates, dim=-1)
    x = torch.nn.functional.normalize(clips.float(), dim=-1)
    probability = torch.softmax(logit_scale * x @ candidates.T, dim=1)[:, 0]
    return (probability - 1.0 / len(candidates)).clamp_min(0.0)


def episode_rewards(
    embeddings: list[torch.Tensor],
    prompt: torch.Tensor,
    negatives: torch.Tensor,
    logit_scale: float,
) -> list[torch.Tensor]:
    """Per episode the float32 ``(N + 1,)`` reward of arriving at each step."""
    return [prompt_probability_reward(e, prompt, negatives, logit_scale) for e in embeddings]
