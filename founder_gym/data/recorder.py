"""A gymnasium wrapper that records every episode of a founder-gym env for a dataset."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

from founder_gym.data.episode import Episode, EpisodeBuilder
from founder_gym.tasks import tasks_of_domain


class EpisodeRecorder(gym.Wrapper):
    """Record images, actions, states and every task's ground truth; hand finished episodes
    to ``sink``. Wrap the founder env directly (before any observation wrapper).

    Args:
        env: a founder-gym env, best made with ``all_tasks=True`` so that every task of the
            domain is scored.
        source: stored with each episode, e.g. ``{"policy": "random", "task": "walker-run"}``.
        sink: called with each finished :class:`Episode`.
    """

    def __init__(
        self, env: gym.Env, source: dict[str, Any], sink: Callable[[Episode], None]
    ) -> None:
        super().__init__(env)
        self.source = source
        self.sink = sink
        spec = env.unwrapped.task_spec
        self.task_name = spec.name
        self.tasks = [t.name for t in tasks_of_domain(spec.domain)]
        self._builder: EpisodeBuilder | None = None
        self.steps_recorded = 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Start recording a new episode (an unfinished one is dropped)."""
        obs, info = self.env.reset(**kwargs)
        self._builder = EpisodeBuilder(self.source, kwargs.get("seed"))
        self._builder.first(obs["image"], obs["state"], self.tasks)
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Step and record; at the episode's end, build it and hand it to the sink."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._builder is None:
            raise RuntimeError("call reset() before step()")
        rewards = info.get("task_rewards", {self.task_name: reward})
        success = info.get("task_success", {self.task_name: bool(info.get("success", False))})
        self._builder.add(action, obs["image"], obs["state"], rewards, success)
        if terminated or truncated:
            episode = self._builder.build(terminated)
            self._builder = None
            self.steps_recorded += episode.length
            self.sink(episode)
        return obs, reward, terminated, truncated, info
