"""One evaluation protocol for every agent with stable-baselines3's ``predict``.

``evaluate(policy, env_id)`` runs ``n_episodes`` episodes side by side in a synchronous
gymnasium vector env (episode ``i`` reset with seed ``seed + i``), calls
``policy.predict(obs, state, episode_start, deterministic)`` on the batched observations
and scores each first episode with the task's ground-truth reward, whatever prompt the
agent is told.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from founder_gym.tasks import episode_score, get_task, normalized_score

Prompt = str | np.ndarray


def _prompt_options(prompt: Prompt) -> dict[str, Any]:
    return {"prompt": prompt} if isinstance(prompt, str) else {"prompt_video": prompt}


class _ResetOptions(gym.Wrapper):
    """Resets its env with fixed options (one env's own prompt in a vector env)."""

    def __init__(self, env: gym.Env, options: dict[str, Any]) -> None:
        super().__init__(env)
        self.options = options

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        return self.env.reset(seed=seed, options=options or self.options)


def _env_factory(env_id: str, kwargs: dict[str, Any], prompt: Prompt | None) -> Callable:
    def make() -> gym.Env:
        env = gym.make(env_id, **kwargs)
        return env if prompt is None else _ResetOptions(env, _prompt_options(prompt))

    return make


def observation_adapter(policy: Any, space: gym.spaces.Dict) -> Callable[[Any], Any] | None:
    """What maps the env's batched dict observation to ``policy``'s input, read from the
    policy's ``observation_space`` (a stable-baselines3 model trained on
    :class:`~founder_gym.envs.wrappers.SB3ObservationWrapper` envs): its keys for a
    ``Dict``, the one key of the same shape and dtype for a ``Box``. None: the policy takes
    the dict itself (it has no ``observation_space``, or that space is the env's).

    Raises:
        ValueError: a space no key of the env's observation fits (the message says to pass
            ``observation_fn``).
    """
    from gymnasium import spaces

    wanted = getattr(policy, "observation_space", None)
    if wanted is None or wanted == space:
        return None
    if isinstance(wanted, spaces.Dict):
        keys = list(wanted.spaces)
        missing = [k for k in keys if k not in space.spaces]
        if not missing:
            return lambda obs: {k: obs[k] for k in keys}
    elif isinstance(wanted, spaces.Box):
        fits = [
            k
            for k, s in space.spaces.items()
            if isinstance(s, spaces.Box) and s.shape == wanted.shape and s.dtype == wanted.dtype
        ]
        if len(fits) == 1:
            key = fits[0]
            return lambda obs: obs[key]
    raise ValueError(
        f"cannot feed {type(policy).__name__}, whose observation space is {wanted}, from "
        f"the env's observation {space}: pass observation_fn (batched dict observation -> "
        "what the policy takes)"
    )


def episode_prompts(
    prompt: Prompt | Sequence[Prompt] | None, n_episodes: int
) -> list[Prompt | None]:
    """One prompt (or ``None``) per episode: ``prompt`` repeated, or a list of exactly
    ``n_episodes`` (else ``ValueError``)."""
    if prompt is None or isinstance(prompt, str | np.ndarray):
        return [prompt] * n_episodes
    prompts = list(prompt)
    if len(prompts) != n_episodes:
        raise ValueError(f"{len(prompts)} prompts for n_episodes={n_episodes}")
    return prompts


def evaluate(
    policy: Any,
    env_id: str,
    prompt: Prompt | Sequence[Prompt] | None = None,
    n_episodes: int = 10,
    seed: int = 0,
    video_dir: str | Path | None = None,
    deterministic: bool = True,
    env_kwargs: dict[str, Any] | None = None,
    observation_fn: Callable[[Any], Any] | None = None,
    max_steps: int | None = None,
    trace_fn: Callable[[Any], np.ndarray] | None = None,
) -> dict[str, Any]:
    """Evaluate ``policy`` on ``env_id``.

    Args:
        policy: anything with ``predict(obs, state, episode_start, deterministic)``.
        env_id: a founder-gym id (its ground-truth reward scores the episodes).
        prompt: what the agent is told (text or an ``(8, H, W, 3)`` video), default the
            task's own prompt; or a list of ``n_episodes`` prompts, one per episode (each
            env is reset with its own prompt in its reset options).
        n_episodes: episodes, run in parallel.
        seed: episode ``i`` resets with ``seed + i``.
        video_dir: write one GIF of all episodes side by side there.
        deterministic: passed to ``predict``.
        env_kwargs: passed to ``gym.make``.
        observation_fn: maps the env's batched observation to what ``policy`` takes;
            default: read from the policy's ``observation_space`` (an SB3 model trained on
            ``SB3ObservationWrapper`` envs gets the keys it was trained on), else the dict.
        max_steps: stop after this many steps (default: the task's episode length).
        trace_fn: called with the policy's state after each ``predict``; returns ``(N,)``
            values recorded per step (e.g. the agent's pseudo-reward of its current latent
            state), returned as ``trace`` beside the per-step ground-truth ``rewards``.

    Returns:
        ``returns``, ``normalized`` and ``success`` (one per episode; success is ``None``
        for tasks without it), their means ``mean_return``, ``mean_normalized``,
        ``success_rate``, ``video`` (the GIF's path or None), ``rewards`` (per step,
        ``(T, N)`` lists; zero after an episode ended) and ``trace`` (likewise, when
        ``trace_fn`` is given).

    Raises:
        ValueError: ``n_episodes < 1``, an unknown env id, a prompt list of another length,
            a policy whose observation space fits none of the env's keys, or one whose
            action space (its ``action_spec``, when it has one) is not the env's.
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    spec = get_task(env_id)
    env_id = f"founder/{spec.name}-v0"
    kwargs = dict(env_kwargs or {})
    prompts = episode_prompts(prompt, n_episodes)
    envs = gym.vector.SyncVectorEnv([_env_factory(env_id, kwargs, p) for p in prompts])
    check_policy_actions(policy, envs.single_action_space, env_id)
    if observation_fn is None:
        observation_fn = observation_adapter(policy, envs.single_observation_space)
    obs, _ = envs.reset(seed=[seed + i for i in range(n_episodes)])
    returns = np.zeros(n_episodes)
    final_state = np.array(obs["state"], np.float32)
    success: list[bool | None] = [None] * n_episodes
    done = np.zeros(n_episodes, bool)
    start = np.ones(n_episodes, bool)
    state = None
    frames: list[np.ndarray] = []
    rewards: list[list[float]] = []
    trace: list[list[float]] = []
    limit = max_steps or spec.episode_steps
    for _ in range(limit):
        if video_dir is not None:
            frames.append(np.where(done[:, None, None, None], 0, obs["image"]).astype(np.uint8))
        action, state = policy.predict(
            observation_fn(obs) if observation_fn else obs, state, start, deterministic
        )
        if trace_fn is not None:
            trace.append(np.where(done, 0.0, trace_fn(state)).tolist())
        obs, reward, term, trunc, info = envs.step(action)
        # (next-step autoreset: the step that ends an episode returns its last observation)
        final_state[~done] = obs["state"][~done]
        returns += np.where(done, 0.0, reward)
        rewards.append(np.where(done, 0.0, reward).tolist())
        if "success" in info:
            for i in np.flatnonzero(~done):
                success[i] = bool(success[i]) or bool(info["success"][i])
        done |= term | trunc
        start = np.zeros(n_episodes, bool)
        if done.all():
            break
    envs.close()
    scores = [episode_score(env_id, r, bool(s)) for r, s in zip(returns, success, strict=True)]
    normalized = [normalized_score(env_id, s) for s in scores]
    video = None
    if video_dir is not None and frames:
        from founder_gym.common.media import video_grid, write_gif

        grid = video_grid(
            [np.stack([f[i] for f in frames]) for i in range(n_episodes)],
            columns=min(n_episodes, 5),
        )
        video = write_gif(Path(video_dir) / f"{spec.name}-seed{seed}.gif", grid, fps=20)
    has_success = any(s is not None for s in success)
    return {
        "env_id": env_id,
        "returns": returns.tolist(),
        "normalized": normalized,
        "success": success,
        "mean_return": float(returns.mean()),
        "mean_normalized": float(np.mean(normalized)),
        "success_rate": float(np.mean([bool(s) for s in success])) if has_success else None,
        "video": str(video) if video else None,
        "rewards": rewards,
        "trace": trace if trace_fn is not None else None,
        "final_state": final_state.tolist(),
        "prompt": [_shown(p) for p in prompts],
    }


def check_policy_actions(policy: Any, space: gym.Space, env_id: str) -> None:
    """Raise ``ValueError`` when ``policy.action_spec`` (agents that have one, such as
    :class:`~founder_gym.agents.founder.Founder`) is not the action space of the env."""
    from founder_gym.common.actions import ActionSpec, check_same

    found = getattr(policy, "action_spec", None)
    if isinstance(found, ActionSpec):
        check_same(ActionSpec.from_space(space), found, env_id, "the policy")


def _shown(prompt: Prompt | None) -> str | None:
    """A prompt as a result records it: its text, ``"<video>"``, or None (the task's)."""
    return prompt if prompt is None or isinstance(prompt, str) else "<video>"


def write_evaluation(agent_dir: str | Path, result: dict[str, Any], seed: int) -> Path:
    """Store ``result`` as ``agent_dir/eval/{task}-v0-seed{seed}.json`` (what ``compare``
    and ``report`` read)."""
    import json

    out = Path(agent_dir) / "eval" / f"{Path(result['env_id']).name}-seed{seed}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(result))
    tmp.replace(out)
    return out
