"""Real return against pseudo-return: does the reward a policy learned from agree with the
task's ground truth along its own rollouts? (the paper's case-study figures)

The pseudo-reward of a FOUNDER agent (or of a model-based baseline with a per-state
reward) is computed on the latent state the agent filters from its observations, toward
the goal it currently pursues: ``-D(z_t, z_g)`` for FOUNDER, the cosine to ``z_g`` without
TempD, the cosine in VLM space for WM-CLIP.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from founder_gym.methods import METHODS, get_method


def pseudo_reward_fn(agent: Any) -> Callable[[Any], np.ndarray]:
    """``state -> (N,)`` pseudo-rewards of a :class:`~founder_gym.agents.Founder` agent.

    ``state`` is what the agent's ``predict`` returns (its filtered latent state and goal).
    The reward's modules come from the agent's run directory (where it was trained).

    Raises:
        ValueError: a reward that is not a function of one state (GenRL's sequence match).
    """
    from founder_gym.methods.base import GoalContext

    if not agent.method.per_state or agent.parts is None:
        raise ValueError(
            f"the {agent.reward!r} reward scores state sequences, not single states; "
            "pseudo-rewards are defined for "
            f"{tuple(name for name in METHODS if get_method(name).per_state)}"
        )
    parts = agent.parts
    context = GoalContext(
        agent.wm_run,
        parts.wm,
        parts.mapping,
        parts.embedding,
        agent.vlm_identity,
        parts.behavior,
    )
    reward = agent.method.objective(context).reward

    @torch.no_grad()
    def trace(state: Any) -> np.ndarray:
        deter, stoch, _, _, goal = state[:5]
        feat = torch.cat([torch.as_tensor(deter), torch.as_tensor(stoch)], -1)[:, None]
        return reward(feat, torch.as_tensor(goal))[:, 0].numpy()

    return trace


def plot_real_vs_pseudo(result: dict[str, Any], out: str | Path, title: str = "") -> Path:
    """Cumulative real reward and cumulative pseudo-reward per step, one line per episode
    (two panels: the scales differ), from an :func:`~founder_gym.evaluate` result with a
    ``trace``.

    Raises:
        ValueError: the result has no ``trace``.
    """
    from founder_gym.eval.plots import pyplot, save_figure

    if not result.get("trace"):
        raise ValueError("the evaluation result has no pseudo-reward trace (pass trace_fn)")
    real = np.cumsum(np.asarray(result["rewards"]), 0)  # (T, N)
    pseudo = np.cumsum(np.asarray(result["trace"]), 0)
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    for i in range(real.shape[1]):
        axes[0].plot(real[:, i], label=f"episode {i}")
        axes[1].plot(pseudo[:, i])
    axes[0].set_ylabel("real return (task reward)")
    axes[1].set_ylabel("pseudo-return (agent's reward)")
    for ax in axes:
        ax.set_xlabel("env step")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title or result["env_id"])
    fig.tight_layout()
    return save_figure(fig, out)


def real_pseudo_correlation(result: dict[str, Any]) -> float:
    """Pearson correlation over all episode steps between real and pseudo per-step reward."""
    real = np.asarray(result["rewards"]).ravel()
    pseudo = np.asarray(result["trace"]).ravel()
    if real.std() == 0 or pseudo.std() == 0:
        return float("nan")
    return float(np.corrcoef(real, pseudo)[0, 1])
