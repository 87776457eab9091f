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

import logging
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from founder_gym.agents.founder_files import (
    FILES,
    FounderParts,
    read_agent_meta,
    read_parts,
    write_agent,
)
from founder_gym.agents.prompt_goals import (
    IgnoredPrompts,
    PromptGoals,
    embed_prompt,
    observation_prompts,
    prompt_digest,
    prompt_key,
)
from founder_gym.agents.stages import (
    FounderConfig,
    pretrain_grounding,
    pretrain_world_model,
    record_pretraining,
    with_stage_steps,
)
from founder_gym.agents.stages import preset as stage_preset
from founder_gym.agents.vlm_record import load_checked_vlm, vlm_record
from founder_gym.behavior.config import for_domain
from founder_gym.behavior.policy import GoalPolicy, PolicyState
from founder_gym.common.actions import ActionSpec
from founder_gym.common.run_layout import RunLayout, WorldModelRun
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.storage import DatasetError
from founder_gym.methods import check_method, get_method
from founder_gym.tasks import resolve_domain


class Founder:
    """FOUNDER: a world model grounded in a VLM, and goal-conditioned policies for prompts.

    Args:
        env_id_or_domain: e.g. ``"cheetah"`` or ``"founder/cheetah-run-v0"``.
        vlm: a VLM name for :func:`founder_gym.vlm.load_vlm` or a loaded VLM.
        preset: ``tiny``, ``small`` or ``paper`` (every stage's sizes).
        reward: a method of :data:`founder_gym.methods.METHODS`: ``temporal_distance``
            (FOUNDER), ``cosine`` (FOUNDER w/o TempD), ``wm_clip``, ``genrl`` or
            ``genrl_tempd`` (GenRL's family trains on its own world model, whose posterior
            sees the observation alone; see :mod:`founder_gym.methods`).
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
        self.universal = False
        self.parts: FounderParts | None = None
        self._dataset: OfflineDataset | None = None
        self._identity: str | None = None
        self._prompt_id: int | None = None
        self._prompt_goals: PromptGoals | None = None
        self._aligner_file: Path | None = None
        self._aligner: Any = None
        self._ignored = IgnoredPrompts()

    @property
    def run(self) -> Path:
        """The run directory (see :class:`~founder_gym.common.run_layout.RunLayout`)."""
        return self.layout.root

    @property
    def wm_run(self) -> WorldModelRun:
        """The world model the reward method trains on (GenRL's family: its own)."""
        return self.layout.world_model(self.method.world_model)

    # -- stages ---------------------------------------------------------------------------
    @property
    def vlm_identity(self) -> str:
        """The VLM's identity (without loading it when the agent was loaded from disk)."""
        return self._identity or self.vlm.identity

    @property
    def vlm(self) -> Any:
        if self._vlm is None:
            self._vlm = load_checked_vlm(self._vlm_spec, self._vlm_kwargs, self._identity)
        return self._vlm

    def config(self, image_size: int = 64) -> FounderConfig:
        """Every stage's config for images of ``image_size`` (goals sampled or not as the
        domain does it, where the config leaves ``behavior.goal_sample`` None).

        Raises:
            DatasetError: a custom config for another image size.
        """
        if self._config is not None:
            if self._config.wm.image_size != image_size:
                raise DatasetError(
                    f"the agent's world model takes {self._config.wm.image_size}-pixel images, "
                    f"the dataset has {image_size}"
                )
            config = self._config
        else:
            config = stage_preset(self.preset, image_size, self.seed, self.domain)
        # the domain's goal sampling (sampled for crafter and minedojo) unless set explicitly
        behavior = for_domain(config.behavior, self.domain)
        return with_stage_steps(replace(config, behavior=behavior), self.stage_steps)

    def pretrain(
        self,
        dataset: str | Path | OfflineDataset,
        pretrained: str | Path | None = None,
        reground: bool = False,
    ) -> Founder:
        """Run the pretraining stages that are not done yet (resuming partial ones), after
        installing the bundle ``pretrained`` (:mod:`~founder_gym.agents.pretrained`) if given;
        ``reground``: a bundle of another VLM, whose world model and distance only are used.

        Raises:
            DatasetError: a dataset of another domain or than the run's (or the bundle's kind).
        """
        from founder_gym.agents.pretrained import install_pretraining
        from founder_gym.methods.base import PretrainContext

        data = dataset if isinstance(dataset, OfflineDataset) else OfflineDataset(dataset)
        if data.domain != self.domain:
            raise DatasetError(
                f"{data.root}: dataset of domain {data.domain!r}, the agent's is {self.domain!r}"
            )
        if pretrained is not None:  # its stages are final: their steps become the budgets
            args = (self.run, data, self.vlm.identity, self.preset, self.stage_steps)
            self.stage_steps = install_pretraining(pretrained, *args, reground=reground)
        config = self.config(data.image_size)
        self.run.mkdir(parents=True, exist_ok=True)
        record_pretraining(
            self.layout, data, self.domain, self.preset, self.vlm.identity, self.seed
        )
        kind, shared = self.method.world_model, self.method.shared_stages
        pretrain_world_model(self.layout, data, config, self.progress, kind)
        pretrain_grounding(self.layout, data, self.vlm, config, self.progress, kind, shared)
        self.method.pretrain(
            PretrainContext(
                self.wm_run,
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
        prompt: str | np.ndarray | None = None,
        total_steps: int | None = None,
    ) -> Founder:
        """Pretrain (what is missing) and learn a policy for ``prompt``, or, without a
        prompt, the universal policy that acts on any prompt it is given at rollout."""
        self.pretrain(dataset)
        if prompt is None:
            return self.learn_universal(total_steps)
        return self.learn_prompt(prompt, total_steps)

    def learn_universal(self, total_steps: int | None = None) -> Founder:
        """Learn (or resume) the universal policy on the pretrained stages: goals drawn from
        the dataset, the method's reward; then ``predict`` grounds the prompt of each env's
        observation (cached per prompt) and acts toward it with no training.

        Raises:
            ValueError: a reward method whose goal is not a world-model state.
        """
        from founder_gym.agents.universal import UNIVERSAL_PROMPT, train_universal, wm_image_size

        config = self.config(wm_image_size(self.layout))
        parts = train_universal(
            self.layout,
            self.method,
            self.vlm.identity,
            config,
            self.seed,
            self._dataset,
            total_steps,
            self.progress,
        )
        self.prompt, self.universal, self._prompt_id = UNIVERSAL_PROMPT, True, None
        self._set_parts(parts)
        self._summarize_health()
        return self

    @property
    def kind(self) -> str:
        """``"universal"`` (acts on the observation's prompt) or ``"per-prompt"``."""
        return "universal" if self.universal else "per-prompt"

    def __repr__(self) -> str:
        prompt = "any prompt" if self.universal else f"prompt {self.prompt!r}"
        return f"Founder({self.domain!r}, {self.kind}, reward={self.reward!r}, {prompt})"

    def goal_embedding(self, prompt: str | np.ndarray) -> torch.Tensor:
        """``(1, dim)`` VLM embedding of a text (through the aligner) or 8-frame video prompt
        (:func:`~founder_gym.agents.prompt_goals.embed_prompt`; raises ``TypeError`` for
        anything else)."""
        return embed_prompt(self.vlm, prompt, self._load_aligner)

    def _load_aligner(self) -> Any:
        from founder_gym.vlm.aligner import load_aligner

        if self._aligner is None:
            path = self._aligner_file or self.layout.aligner(self.vlm.identity)
            self._aligner = load_aligner(path, self.vlm.identity)
        return self._aligner

    def learn_prompt(
        self,
        prompt: str | np.ndarray,
        total_steps: int | None = None,
        from_universal: bool = False,
    ) -> Founder:
        """Learn (or resume) the policy for ``prompt`` on the pretrained stages.

        Args:
            prompt: text or a uint8 ``(F, H, W, 3)`` video.
            total_steps: behaviour steps in place of the preset's.
            from_universal: start from the universal policy's actor and critic (trained
                first with :meth:`learn_universal`); the policy has its own folder
                (``{reward}-{prompt}-from-universal-seed{k}``).
        """
        from founder_gym.behavior.train import train_behavior
        from founder_gym.grounding.train import load_mapping, load_states
        from founder_gym.methods.base import GoalContext
        from founder_gym.worldmodel.checkpoint import load_world_model, with_dataset_actions

        wm_run = self.wm_run
        states, dataset, _ = load_states(wm_run.root, self._dataset)
        wm = with_dataset_actions(load_world_model(wm_run.root), dataset)
        mapping = load_mapping(wm_run.root, self.vlm.identity)
        embed = self.goal_embedding(prompt)
        config = self.config(wm.config.image_size).behavior
        if total_steps is not None:
            config = replace(config, steps=total_steps)
        objective = self.method.objective(
            GoalContext(wm_run, wm, mapping, embed, self.vlm.identity, config)
        )
        key = prompt_key(prompt) + ("-from-universal" if from_universal else "")
        out = self.layout.behavior(self.reward, key, self.seed)
        resume = (out / "checkpoint").exists()
        init = None
        if from_universal and not resume:
            from founder_gym.agents.universal import universal_init

            init = universal_init(self.layout, self.reward, self.seed)
        meta = {
            "prompt": prompt if isinstance(prompt, str) else "<video>",
            "reward": self.reward,
            "vlm": self.vlm.identity,
            "from_universal": from_universal,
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
            resume=resume,
            progress=self.progress,
            init=init,
        )
        self.prompt, self.universal = meta["prompt"], False
        self._prompt_id = prompt_digest(prompt)
        parts = FounderParts(
            wm,
            learner,
            mapping,
            objective.goal,
            embed,
            config,
            wm.actions,
            objective.modules,
            out,
        )
        self._set_parts(parts)
        self._summarize_health()
        return self

    def _summarize_health(self) -> None:
        """Every stage's health in one screen, logged (and printed with ``progress``)."""
        from founder_gym.eval.doctor import summarize_run_health

        summarize_run_health(self.layout, self.progress)

    def _set_parts(self, parts: FounderParts) -> None:
        self.parts = parts
        goal_fn = None
        if self.universal:
            self._prompt_goals = PromptGoals(
                self.goal_embedding, parts.mapping, parts.behavior.goal_sample, self._grounded
            )
        else:
            goal_fn = self.method.goal_fn(
                parts.goal, parts.embedding, parts.mapping, parts.behavior
            )
        self.policy = GoalPolicy(
            parts.wm,
            parts.learner.actor,
            goal_fn,
            parts.behavior.goal_every,
            self.seed,
        )

    def _grounded(self, prompt: str | np.ndarray, seconds: float) -> None:
        shown = prompt if isinstance(prompt, str) else f"<video {prompt.shape}>"
        logging.getLogger("founder_gym").info("grounded %r in %.3f s", shown, seconds)

    def ground(self, prompt: str | np.ndarray) -> torch.Tensor:
        """``(1, F)`` the goal state ``z_g`` (mean of ``Q(z | e_g)``) of ``prompt``.

        Raises:
            RuntimeError: no learned or loaded policy (its mapping grounds the prompt).
        """
        if self.parts is None:
            raise RuntimeError("no policy yet: call learn(...) or Founder.load(...)")
        with torch.no_grad():
            return self.parts.mapping.goal(self.goal_embedding(prompt))

    # -- acting ---------------------------------------------------------------------------
    @property
    def action_spec(self) -> ActionSpec:
        """The action space the policy acts in (evaluation checks it against the env's)."""
        if self.parts is None:
            raise RuntimeError("no policy yet: call learn(...) or Founder.load(...)")
        return self.parts.actions

    def predict(
        self,
        observation: Any,
        state: PolicyState | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, PolicyState]:
        """stable-baselines3's ``predict``: ``observation`` is the env's dict (or its
        ``image``), single ``(S, S, 3)`` or batched ``(N, S, S, 3)``.

        A universal agent reads each env's prompt from the dict (``prompt``, or
        ``prompt_video`` when the text is empty), grounds a new prompt once (cached) and
        acts toward it; an env whose prompt changes mid-episode gets its new goal at once.
        A per-prompt agent acts toward the prompt it was trained for and warns, once per
        prompt, when the observation tells another (it never raises for it).
        """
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
        n = 1 if single else len(image)
        goals = None
        if self.universal:
            assert self._prompt_goals is not None
            goals = self._prompt_goals.request(observation_prompts(observation, n))
        elif self._prompt_id is not None:
            self._ignored.check(observation, n, self._prompt_id, self.prompt)
        action, state = self.policy.act(
            image[None] if single else image, state, episode_start, deterministic, goals
        )
        return (action[0] if single else action), state

    # -- persistence ----------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Save the current policy and every module it needs (safetensors + JSON; see
        :mod:`founder_gym.agents.founder_files`)."""
        if self.parts is None:
            raise RuntimeError("nothing to save: no policy learned yet")
        meta = {
            "domain": self.domain,
            "preset": self.preset,
            "reward": self.reward,
            "seed": self.seed,
            "prompt": self.prompt,
            "universal": self.universal,
            "prompt_id": self._prompt_id,
            "vlm": vlm_record(self._vlm, self._vlm_spec, self._vlm_kwargs, self.vlm_identity),
            # where it was trained (reports link the stages' logs)
            "trained_in": {"run": str(self.run)},
        }
        aligner = self._aligner_file or self.layout.aligner(self.vlm_identity)
        return write_agent(path, self.parts, meta, aligner if aligner.is_file() else None)

    @classmethod
    def load(
        cls, path: str | Path, env: str | None = None, vlm: Any = None, progress: bool = True
    ) -> Founder:
        """Load a saved agent, universal or per-prompt (``agent.kind`` says which, and the
        ``founder_gym`` logger records it).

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
        recorded = {k: v for k, v in meta["vlm"].items() if k not in ("name", "identity")}
        agent = cls(
            meta["domain"],
            vlm=vlm if vlm is not None else meta["vlm"]["name"],
            vlm_kwargs=recorded if vlm is None else None,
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
        agent.universal = bool(meta.get("universal", False))
        agent._prompt_id = meta.get("prompt_id")
        aligner = Path(path) / FILES["aligner"]
        agent._aligner_file = aligner if aligner.is_file() else None
        agent._set_parts(read_parts(path, meta))
        logging.getLogger("founder_gym").info("loaded %r from %s", agent, path)
        return agent
