"""What the page shows, computed from a FOUNDER run and a saved universal agent.

:class:`ServeSession` is the page without the web: ``goal(prompt)`` draws a prompt's goal
(``z_g`` and each ensemble head decoded, and the dataset frames nearest to it by ``D``),
``rollout(prompt, task)`` runs the universal agent on the task's env and keeps the rollout
GIF with a plot of the per-step ground-truth reward beside the agent's own reward
(``-D(z_t, z_g)`` for FOUNDER), and ``comparison()`` tabulates the evaluated agents. Every
picture is written to the session's media folder, named by what made it.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from founder_gym.serve.inputs import BadInputError
from founder_gym.serve.jobs import Progress
from founder_gym.tasks import get_task, tasks_of_domain

Prompt = str | np.ndarray
NEAREST_FRAMES = 6


class ServeSession:
    """The page's state: a run, its universal agent, evaluated agents and prompt videos.

    Args:
        run: a pretrained FOUNDER run directory (``founder.json``, world model, mapping,
            distance).
        agent: a saved universal agent trained in ``run`` (``founder-gym learn --universal``,
            then saved); None: the page grounds prompts but runs no rollouts.
        agents: saved agent directories with ``eval/*.json`` files for the comparison table;
            default: the folders beside ``agent`` that hold evaluations.
        prompt_set: a folder written by ``founder-gym prompt-set`` (its ``manifest.json``
            lists 8-frame prompt videos), offered beside the tasks' text prompts.
        vlm: the run's VLM (name or object; default the agent's, else the run's ``mini``).
        env_kwargs: passed to ``gym.make`` for rollouts (default: the task's defaults).
        max_steps: rollout length (default: the task's episode length).
        media: folder of the pictures (default: a new temporary folder).

    Raises:
        FileNotFoundError: ``run`` is not a FOUNDER run, or ``agent`` is no saved agent.
        ValueError: ``agent`` is not universal, or belongs to another domain.
    """

    def __init__(
        self,
        run: str | Path,
        agent: str | Path | None = None,
        agents: list[str | Path] | None = None,
        prompt_set: str | Path | None = None,
        vlm: Any = None,
        env_kwargs: dict[str, Any] | None = None,
        max_steps: int | None = None,
        media: str | Path | None = None,
    ) -> None:
        from founder_gym.agents.founder_files import read_agent_meta

        self.run = Path(run)
        meta_file = self.run / "founder.json"
        if not meta_file.is_file():
            raise FileNotFoundError(f"{run} is not a FOUNDER run directory (no founder.json)")
        self.meta = json.loads(meta_file.read_text())
        self.domain: str = self.meta["domain"]
        self.agent_dir = None if agent is None else Path(agent)
        self.agent_meta: dict[str, Any] | None = None
        if self.agent_dir is not None:
            self.agent_meta = read_agent_meta(self.agent_dir)
            if not self.agent_meta.get("universal", False):
                raise ValueError(
                    f"{agent} is a policy for the prompt {self.agent_meta.get('prompt')!r}; the "
                    "page needs a universal agent (founder-gym learn DOMAIN --universal)"
                )
            if self.agent_meta["domain"] != self.domain:
                raise ValueError(
                    f"{agent} is an agent of {self.agent_meta['domain']!r}, the run {run} of "
                    f"{self.domain!r}"
                )
        self.agents = [Path(a) for a in agents] if agents is not None else self._agents_beside()
        self.prompt_set = None if prompt_set is None else Path(prompt_set)
        self.videos = self._prompt_videos()
        self.vlm = vlm
        self.env_kwargs = dict(env_kwargs or {})
        self.max_steps = max_steps
        self.media = Path(media) if media else Path(tempfile.mkdtemp(prefix="founder-gym-serve-"))
        self.media.mkdir(parents=True, exist_ok=True)
        self._agent: Any = None

    # -- what the page lists -------------------------------------------------------------

    def info(self) -> dict[str, Any]:
        """The run, the tasks (with their text prompts), the prompt videos, the agent."""
        tasks = tasks_of_domain(self.domain)
        return {
            "run": str(self.run),
            "domain": self.domain,
            "tasks": [{"name": t.name, "prompt": t.prompt} for t in tasks],
            "videos": [{"name": n, **v["about"]} for n, v in self.videos.items()],
            "agent": None
            if self.agent_meta is None
            else {
                "path": str(self.agent_dir),
                "reward": self.agent_meta.get("reward"),
                "seed": self.agent_meta.get("seed"),
            },
            "agents": [str(a) for a in self.agents],
        }

    def prompt_video(self, name: str) -> np.ndarray:
        """The prompt set's video ``name`` (uint8 ``(8, H, W, 3)``)."""
        if name not in self.videos:
            known = ", ".join(sorted(self.videos)) or "none (no --prompt-set)"
            raise BadInputError(f"unknown prompt video {name!r}; known: {known}")
        return np.load(self.videos[name]["path"], allow_pickle=False)

    def check_task(self, task: str) -> Any:
        """The spec of ``task`` if the agent can run it.

        Raises:
            BadInputError: no agent was given, or ``task`` is not a task of the run's domain.
        """
        if self.agent_dir is None:
            raise BadInputError(
                "no agent to run: start the page with --agent DIR (a universal agent)"
            )
        names = [t.name for t in tasks_of_domain(self.domain)]
        if task not in names:
            raise BadInputError(
                f"unknown task {task!r} for {self.domain}; known: {', '.join(names)}"
            )
        return get_task(task)

    # -- the jobs ------------------------------------------------------------------------

    def goal(self, prompt: Prompt, tag: str, progress: Progress | None = None) -> dict[str, Any]:
        """Draw ``prompt``'s goal picture as ``{tag}-goal.png``; its record with ``picture``
        (the file name in the media folder) and ``nearest`` (the frames' distances)."""
        from founder_gym.eval.ground import ground_picture

        if progress:
            progress(0, 1)
        out = self.media / f"{tag}-goal.png"
        record = ground_picture(self.run, prompt, out, self._vlm(), NEAREST_FRAMES)
        if progress:
            progress(1, 1)
        return {"picture": out.name, "heads": record["heads"], "nearest": record["nearest"]}

    def rollout(
        self, prompt: Prompt, task: str, tag: str, seed: int = 0, progress: Progress | None = None
    ) -> dict[str, Any]:
        """Run the universal agent told ``prompt`` for one episode of ``task``'s env (its
        ground-truth reward scores it); keep ``{tag}-rollout.gif`` and ``{tag}-rewards.png``.

        Raises:
            BadInputError: see :meth:`check_task`.
        """
        from founder_gym.eval.evaluate import evaluate
        from founder_gym.eval.pseudo_reward import pseudo_reward_fn

        spec = self.check_task(task)
        total = self.max_steps or spec.episode_steps
        goal = self.goal(prompt, tag)
        agent = self._universal()
        own = pseudo_reward_fn(agent) if agent.method.per_state else None
        steps = [0]

        def trace(state: Any) -> np.ndarray:
            steps[0] += 1
            if progress:
                progress(min(steps[0], total), total)
            return own(state) if own is not None else np.zeros(1)

        result = evaluate(
            agent,
            spec.env_id,
            prompt=prompt,
            n_episodes=1,
            seed=seed,
            video_dir=self.media / f"{tag}-video",
            env_kwargs=self.env_kwargs,
            max_steps=self.max_steps,
            trace_fn=trace,
        )
        video = self.media / f"{tag}-rollout.gif"
        Path(result["video"]).replace(video)
        rewards = np.asarray(result["rewards"], dtype=float)[:, 0]
        ours = np.asarray(result["trace"], dtype=float)[:, 0] if own is not None else None
        plot = reward_plot(rewards, ours, agent.reward, self.media / f"{tag}-rewards.png")
        return {
            "task": task,
            "goal": goal,
            "video": video.name,
            "plot": plot.name,
            "steps": len(rewards),
            "return": float(result["mean_return"]),
            "normalized": float(result["mean_normalized"]),
            "success": result["success_rate"],
        }

    def comparison(self) -> dict[str, Any]:
        """The comparison of the evaluated agents: ``markdown``, ``table`` (methods, tasks,
        cells) and ``chart`` (a bar chart's file name); ``message`` when there is none."""
        from founder_gym.eval.compare import comparison, to_markdown
        from founder_gym.eval.plots import plot_comparison

        evaluated = [a for a in self.agents if any((a / "eval").glob("*.json"))]
        if not evaluated:
            return {"message": "no evaluated agents (founder-gym evaluate AGENT --task TASK)"}
        result = comparison(evaluated)
        chart = plot_comparison(result, self.media / "comparison.png")
        return {"markdown": to_markdown(result), "table": result, "chart": chart.name}

    # -- helpers -------------------------------------------------------------------------

    def _vlm(self) -> Any:
        """The VLM that grounds prompts: the given one, else the agent's (loaded with the
        weights it recorded), else the shipped mini VLM."""
        if self.vlm is None:
            self.vlm = self._universal().vlm if self.agent_dir is not None else "mini"
        return self.vlm

    def _universal(self) -> Any:
        from founder_gym.agents import Founder

        if self._agent is None:
            vlm = self.vlm if self.vlm is not None and not isinstance(self.vlm, str) else None
            self._agent = Founder.load(self.agent_dir, vlm=vlm, progress=False)
            if self.vlm is None:
                self.vlm = self._agent.vlm
        return self._agent

    def _agents_beside(self) -> list[Path]:
        if self.agent_dir is None:
            return []
        parent = self.agent_dir.resolve().parent
        return sorted(p for p in parent.iterdir() if p.is_dir() and (p / "eval").is_dir())

    def _prompt_videos(self) -> dict[str, dict[str, Any]]:
        if self.prompt_set is None:
            return {}
        manifest = self.prompt_set / "manifest.json"
        if not manifest.is_file():
            raise FileNotFoundError(f"{self.prompt_set}: no manifest.json (founder-gym prompt-set)")
        videos = json.loads(manifest.read_text()).get("videos", [])
        return {
            v["name"]: {
                "path": self.prompt_set / v["file"],
                "about": {k: v[k] for k in v if k not in ("file", "shape", "name")},
            }
            for v in videos
        }


def reward_plot(real: np.ndarray, own: np.ndarray | None, reward: str, out: Path) -> Path:
    """Per-step ground-truth reward ``real`` (T,) and the agent's own reward ``own`` (T,)
    on a second axis, as a PNG."""
    from founder_gym.eval.plots import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 2.6))
    steps = np.arange(1, len(real) + 1)
    ax.plot(steps, real, color="tab:blue", label="task reward (ground truth)")
    ax.set_xlabel("step")
    ax.set_ylabel("task reward (ground truth)", color="tab:blue")
    if own is not None:
        twin = ax.twinx()
        twin.plot(steps, own, color="tab:orange")
        twin.set_ylabel("agent's own reward", color="tab:orange")
        ax.set_title(f"per step: the task's reward and the agent's ({reward})", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out)
