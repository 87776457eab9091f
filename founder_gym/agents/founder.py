"""The FOUNDER agent: ``learn`` on an offline dataset and a prompt, ``predict`` like SB3.

    agent = Founder("cheetah", vlm="mini", preset="small")
    agent.learn("runs/datasets/cpu-small-cheetah-v0", prompt="running like a quadruped")
    action, state = agent.predict(obs, state, episode_start, deterministic=True)
    agent.save("runs/agents/cheetah-run"); Founder.load("runs/agents/cheetah-run")

``learn`` runs every stage that is not done yet (world model, encoding, clip embeddings,
aligner, mapping, distance, the reward method's own modules, behaviour for the prompt); one
pretraining serves many prompts. The reward method (FOUNDER or a baseline) is one entry of
:data:`founder_gym.methods.METHODS`.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from founder_gym.agents.founder_files import (
    FounderParts,
    read_agent_meta,
    read_parts,
    write_agent,
)
from founder_gym.agents.stages import (
    FounderConfig,
    pretrain_grounding,
    pretrain_world_model,
    with_stage_steps,
)
from founder_gym.agents.stages import preset as stage_preset
from founder_gym.behavior.policy import GoalPolicy, PolicyState
from founder_gym.common.run_layout import RunLayout
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.storage import DatasetError
from founder_gym.methods import check_method, get_method
from founder_gym.tasks import resolve_domain


def prompt_key(prompt: str | np.ndarray) -> str:
    """A directory name for a prompt: its words (text) or a hash (video)."""
    if isinstance(prompt, str):
        words = re.sub(r"[^a-z0-9]+", "-", prompt.lower()).strip("-")[:48]
        return f"{words}-{hashlib.sha256(prompt.encode()).hexdigest()[:8]}"
    return f"video-{hashlib.sha256(np.ascontiguousarray(prompt).tobytes()).hexdigest()[:12]}"


class Founder:
    """FOUNDER: a world model grounded in a VLM, and goal-conditioned policies for prompts.

    Args:
        env_id_or_domain: e.g. ``"cheetah"`` or ``"founder/cheetah-run-v0"``.
        vlm: a VLM name for :func:`founder_gym.vlm.load_vlm` or a loaded VLM.
        preset: ``tiny``, ``small`` or ``paper`` (every stage's sizes).
        reward: a method of :data:`founder_gym.methods.METHODS`: ``temporal_distance``
            (FOUNDER), ``cosine`` (FOUNDER w/o TempD) or
            ``wm_clip`` (the WM-CLIP baseline: a reverse map to the VLM space, the prompt
            embedding as the policy's goal), ``genrl`` (GenRL: a connector from the prompt
            embedding to an 8-step target sequence of stochastic states, best-aligned
            cosine reward) or ``genrl_tempd`` (GenRL with a temporal distance over
            stochastic states in place of the cosine).
        run_dir: where stages are stored (default ``runs/founder/{domain}-{preset}``; a run
            holds the pretraining of one dataset: another dataset needs another run_dir).
        vlm_kwargs: passed to ``load_vlm`` (e.g. ``weights=...``).
        seed: seed of every stage.
        progress: progress bars.
        config: every stage's config, in place of the preset's (its ``wm.image_size`` must
            match the dataset's).
        stage_steps: gradient-step budgets that replace the config's, by stage name
            (``wm``, ``mapping``, ``distance``, ``behavior``, ``aligner``).

    Pretraining stages are shared by every prompt, reward and seed of a run directory
    (each is trained once, with the seed it was first run with); ``seed`` seeds the
    behaviour stage, which has one folder per reward, prompt and seed.
    """

    def __init__(
        self,
        env_id_or_domain: str,
        vlm: Any = "mini",
        preset: str = "small",
        reward: str = "temporal_distance",
        run_dir: str | Path | None = None,
        vlm_kwargs: dict[str, Any] | None = None,
        seed: int = 0,
        progress: bool = True,
        config: FounderConfig | None = None,
        stage_steps: dict[str, int] | None = None,
    ) -> None:
        self.reward = check_method(reward)
        self.method = get_method(reward)
        self.domain = resolve_domain(env_id_or_domain)
        self.preset, self.seed, self.progress = preset, seed, progress
        stage_preset(preset)  # validates the preset name
        self._config = config
        self.stage_steps = dict(stage_steps or {})
        with_stage_steps(stage_preset(preset), self.stage_steps)  # validates the names
        self._vlm_spec = vlm
        self._vlm_kwargs = dict(vlm_kwargs or {})
        self._vlm: Any = None if isinstance(vlm, str) else vlm
        self.layout = RunLayout(Path(run_dir or f"runs/founder/{self.domain}-{preset}"))
        self.policy: GoalPolicy | None = None
        self.prompt: str | None = None
        self.parts: FounderParts | None = None
        self._dataset: OfflineDataset | None = None
        self._identity: str | None = None

    @property
    def run(self) -> Path:
        """The run directory (see :class:`~founder_gym.common.run_layout.RunLayout`)."""
        return self.layout.root

    # -- stages ---------------------------------------------------------------------------
    @property
    def vlm_identity(self) -> str:
        """The VLM's identity (without loading it when the agent was loaded from disk)."""
        return self._identity or self.vlm.identity

    @property
    def vlm(self) -> Any:
        if self._vlm is None:
            from founder_gym.vlm import load_vlm

            self._vlm = load_vlm(self._vlm_spec, **self._vlm_kwargs)
        return self._vlm

    def config(self, image_size: int = 64) -> FounderConfig:
        """Every stage's config for images of ``image_size``.

        Raises:
            DatasetError: a custom config for another image size.
        """
        if self._config is not None:
            if self._config.wm.image_size != image_size:
                raise DatasetError(
                    f"the agent's world model takes {self._config.wm.image_size}-pixel images, "
                    f"the dataset has {image_size}"
                )
            return with_stage_steps(self._config, self.stage_steps)
        return with_stage_steps(stage_preset(self.preset, image_size, self.seed), self.stage_steps)

    def pretrain(self, dataset: str | Path | OfflineDataset) -> Founder:
        """Run the pretraining stages that are not done yet (resuming partial ones).

        Raises:
            DatasetError: a dataset of another domain, or another dataset than the one the
                run directory was pretrained on.
        """
        from founder_gym.methods.base import PretrainContext

        data = dataset if isinstance(dataset, OfflineDataset) else OfflineDataset(dataset)
        if data.domain != self.domain:
            raise DatasetError(
                f"{data.root}: dataset of domain {data.domain!r}, the agent's is {self.domain!r}"
            )
        config = self.config(data.image_size)
        self.run.mkdir(parents=True, exist_ok=True)
        self._write_meta(data)
        pretrain_world_model(self.layout, data, config, self.progress)
        pretrain_grounding(self.layout, data, self.vlm, config, self.progress)
        self.method.pretrain(
            PretrainContext(
                self.layout.wm,
                data,
                self.vlm.identity,
                config.mapping,
                config.distance,
                self.progress,
            )
        )
        self._dataset = data
        return self

    def learn(
        self,
        dataset: str | Path | OfflineDataset,
        prompt: str | np.ndarray,
        total_steps: int | None = None,
    ) -> Founder:
        """Pretrain (what is missing) and learn a policy for ``prompt``."""
        self.pretrain(dataset)
        return self.learn_prompt(prompt, total_steps)

    def goal_embedding(self, prompt: str | np.ndarray) -> torch.Tensor:
        """``(1, dim)`` VLM embedding of a text (through the aligner) or 8-frame video prompt.

        Raises:
            TypeError: a prompt that is neither ``str`` nor a uint8 video array.
        """
        from founder_gym.vlm.aligner import load_aligner

        if isinstance(prompt, str):
            if not prompt.strip():
                raise ValueError("the text prompt is empty")
            aligner = load_aligner(self.layout.aligner(self.vlm.identity), self.vlm.identity)
            with torch.no_grad():
                return torch.nn.functional.normalize(aligner(self.vlm.embed_text([prompt])), dim=-1)
        if isinstance(prompt, np.ndarray):
            if prompt.ndim != 4:
                raise ValueError(
                    f"a video prompt must be uint8 (F, H, W, 3), got shape {prompt.shape}"
                )
            return self.vlm.embed_video(prompt[None])
        raise TypeError(
            f"a prompt must be a str or a uint8 (F, H, W, 3) array, got {type(prompt).__name__}"
        )

    def learn_prompt(self, prompt: str | np.ndarray, total_steps: int | None = None) -> Founder:
        """Learn (or resume) the policy for ``prompt`` on the pretrained stages."""
        from founder_gym.behavior.train import train_behavior
        from founder_gym.grounding.train import load_mapping, load_states
        from founder_gym.methods.base import GoalContext
        from founder_gym.worldmodel.checkpoint import load_world_model

        wm_run = self.layout.wm
        wm = load_world_model(wm_run.root)
        states, dataset, _ = load_states(wm_run.root, self._dataset)
        mapping = load_mapping(wm_run.root, self.vlm.identity)
        embed = self.goal_embedding(prompt)
        config = self.config(wm.config.image_size).behavior
        if total_steps is not None:
            config = replace(config, steps=total_steps)
        objective = self.method.objective(
            GoalContext(wm_run, wm, mapping, embed, self.vlm.identity, config)
        )
        out = self.layout.behavior(self.reward, prompt_key(prompt), self.seed)
        meta = {
            "prompt": prompt if isinstance(prompt, str) else "<video>",
            "reward": self.reward,
            "vlm": self.vlm.identity,
            "discrete": dataset.discrete,
        }
        learner, _ = train_behavior(
            out,
            wm,
            states,
            objective.goal_fn,
            objective.reward,
            config,
            meta,
            {"goal": objective.goal, "embedding": embed},
            resume=(out / "checkpoint").exists(),
            progress=self.progress,
        )
        self.prompt = meta["prompt"]
        parts = FounderParts(
            wm,
            learner,
            mapping,
            objective.goal,
            embed,
            config,
            dataset.discrete,
            objective.modules,
            out,
        )
        self._set_parts(parts)
        self._summarize_health()
        return self

    def _summarize_health(self) -> None:
        """Every stage's health in one screen (:mod:`founder_gym.eval.doctor`): logged, and
        printed when ``progress`` is on."""
        import logging

        from founder_gym.common.health import format_health
        from founder_gym.eval.doctor import run_health

        if not self.layout.meta.is_file():
            return
        table = f"stage health of {self.run}\n{format_health(run_health(self.run))}"
        logging.getLogger("founder_gym").info("%s", table)
        if self.progress:
            print(table)

    def _set_parts(self, parts: FounderParts) -> None:
        goal_fn = self.method.goal_fn(parts.goal, parts.embedding, parts.mapping, parts.behavior)
        self.parts = parts
        self.policy = GoalPolicy(
            parts.wm,
            parts.learner.actor,
            goal_fn,
            parts.behavior.goal_every,
            parts.discrete,
            self.seed,
        )

    # -- acting ---------------------------------------------------------------------------
    def predict(
        self,
        observation: Any,
        state: PolicyState | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, PolicyState]:
        """stable-baselines3's ``predict``: ``observation`` is the env's dict (or its
        ``image``), single ``(S, S, 3)`` or batched ``(N, S, S, 3)``."""
        if self.policy is None:
            raise RuntimeError(
                "no policy yet: call learn(...) / learn_prompt(...) or Founder.load(...)"
            )
        image = observation["image"] if isinstance(observation, dict) else observation
        image = np.asarray(image)
        if image.dtype != np.uint8 or image.shape[-1] != 3 or image.ndim not in (3, 4):
            raise ValueError(
                f"observation image must be uint8 (S, S, 3) or (N, S, S, 3), got {image.dtype} {image.shape}"
            )
        single = image.ndim == 3
        if episode_start is not None:
            episode_start = np.atleast_1d(np.asarray(episode_start, bool))
        action, state = self.policy.act(
            image[None] if single else image, state, episode_start, deterministic
        )
        return (action[0] if single else action), state

    # -- persistence ----------------------------------------------------------------------
    def _write_meta(self, data: OfflineDataset) -> None:
        """``RUN/founder.json``: what the shared pretraining is (written by the first agent;
        later agents of any reward and seed must match its domain, preset, VLM and dataset).

        Raises:
            ValueError: another domain, preset or VLM than the run's.
            DatasetError: another dataset than the run's (the message names both).
        """
        from founder_gym.worldmodel.trainer import dataset_summary

        summary = dataset_summary(data)
        meta = {
            "domain": self.domain,
            "preset": self.preset,
            "vlm": self.vlm.identity,
            "dataset": summary["root"],
            "dataset_summary": summary,
            "pretraining_seed": self.seed,
        }
        path = self.layout.meta
        if not path.exists():
            path.write_text(json.dumps(meta, indent=2))
            return
        old = json.loads(path.read_text())
        for key in ("domain", "preset", "vlm"):
            if old.get(key) != meta[key]:
                raise ValueError(
                    f"{path}: the run was made with {key}={old.get(key)!r}, this agent has {meta[key]!r}; use another run_dir"
                )
        recorded = old.get("dataset_summary") or {"root": old.get("dataset")}
        same = {k: v for k, v in recorded.items() if k != "root"} == {
            k: v for k, v in summary.items() if k != "root" and k in recorded
        }
        if recorded.get("root") != summary["root"] or not same:
            raise DatasetError(
                f"{self.run} holds the pretraining of dataset {recorded.get('root')} "
                f"({recorded}); {data.root} is another dataset ({summary}). Give this "
                "dataset another run directory (run_dir=..., --run DIR), or remove "
                f"{self.run} to pretrain on it there"
            )

    def save(self, path: str | Path) -> Path:
        """Save the current policy and every module it needs (safetensors + JSON; see
        :mod:`founder_gym.agents.founder_files`)."""
        if self.parts is None:
            raise RuntimeError("nothing to save: no policy learned yet")
        name = self._vlm_spec if isinstance(self._vlm_spec, str) else type(self.vlm).__name__
        meta = {
            "domain": self.domain,
            "preset": self.preset,
            "reward": self.reward,
            "seed": self.seed,
            "prompt": self.prompt,
            "vlm": {"name": name, "identity": self.vlm_identity},
            # where it was trained (reports link the stages' logs)
            "trained_in": {"run": str(self.run)},
        }
        return write_agent(path, self.parts, meta)

    @classmethod
    def load(
        cls, path: str | Path, env: str | None = None, vlm: Any = None, progress: bool = True
    ) -> Founder:
        """Load a saved agent.

        Args:
            path: directory written by :meth:`save`.
            env: an env id or domain the agent must belong to (checked).
            vlm: the VLM to use for new prompts (name or object); its identity must match.

        Raises:
            FileNotFoundError: not a saved agent.
            CheckpointError: another format, or files that do not match ``agent.json``.
            ValueError: the domain or the VLM identity does not match.
        """
        meta = read_agent_meta(path)
        if env is not None and resolve_domain(env) != meta["domain"]:
            raise ValueError(
                f"{path}: agent of domain {meta['domain']!r}, not {resolve_domain(env)!r}"
            )
        agent = cls(
            meta["domain"],
            vlm=vlm if vlm is not None else meta["vlm"]["name"],
            preset=meta["preset"],
            reward=meta["reward"],
            seed=meta["seed"],
            progress=progress,
            run_dir=(meta.get("trained_in") or {}).get("run"),
        )
        if vlm is not None and agent.vlm.identity != meta["vlm"]["identity"]:
            raise ValueError(
                f"{path}: agent grounded in VLM {meta['vlm']['identity']!r}, the given VLM is {agent.vlm.identity!r}"
            )
        agent._identity = meta["vlm"]["identity"]
        agent.prompt = meta["prompt"]
        agent._set_parts(read_parts(path, meta))
        return agent
