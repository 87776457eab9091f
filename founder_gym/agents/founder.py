"""The FOUNDER agent: ``learn`` on an offline dataset and a prompt, ``predict`` like SB3.

    agent = Founder("cheetah", vlm="mini", preset="small")
    agent.learn("runs/datasets/cpu-small-cheetah-v0", prompt="running like a quadruped")
    action, state = agent.predict(obs, state, episode_start, deterministic=True)
    agent.save("runs/agents/cheetah-run"); Founder.load("runs/agents/cheetah-run")

``learn`` runs every stage that is not done yet (world model, encoding, clip embeddings,
aligner, mapping, distance, behaviour for the prompt); one pretraining serves many prompts.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from founder_gym.agents.stages import (
    FounderConfig,
    aligner_path,
    founder_config,
    pretrain_grounding,
    pretrain_world_model,
    with_stage_steps,
)
from founder_gym.behavior.config import BehaviorConfig
from founder_gym.behavior.policy import GoalPolicy, PolicyState
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.storage import DatasetError

REWARDS = ("temporal_distance", "cosine", "wm_clip", "genrl", "genrl_tempd")
GENRL = ("genrl", "genrl_tempd")
AGENT_FILE = "agent.json"


def resolve_domain(env_id_or_domain: str) -> str:
    """The domain of an env id, task name or domain name.

    Raises:
        ValueError: none of them.
    """
    from founder_gym.tasks import get_task, tasks_of_domain

    try:
        tasks_of_domain(env_id_or_domain)
        return env_id_or_domain
    except (KeyError, ValueError):
        pass
    try:
        return get_task(env_id_or_domain).domain
    except (KeyError, ValueError) as error:
        raise ValueError(
            f"{env_id_or_domain!r} is neither a domain, a task nor an env id"
        ) from error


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
        reward: ``temporal_distance`` (FOUNDER), ``cosine`` (FOUNDER w/o TempD) or
            ``wm_clip`` (the WM-CLIP baseline: a reverse map to the VLM space, the prompt
            embedding as the policy's goal), ``genrl`` (GenRL: a connector from the prompt
            embedding to an 8-step target sequence of stochastic states, best-aligned
            cosine reward) or ``genrl_tempd`` (GenRL with a temporal distance over
            stochastic states in place of the cosine).
        run_dir: where stages are stored (default ``runs/founder/{domain}-{preset}``).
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
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
        self.domain = resolve_domain(env_id_or_domain)
        self.preset, self.reward, self.seed, self.progress = preset, reward, seed, progress
        founder_config(preset)  # validates the preset name
        self._config = config
        self.stage_steps = dict(stage_steps or {})
        with_stage_steps(founder_config(preset), self.stage_steps)  # validates the names
        self._vlm_spec = vlm
        self._vlm_kwargs = dict(vlm_kwargs or {})
        self._vlm: Any = None if isinstance(vlm, str) else vlm
        self.run = Path(run_dir or f"runs/founder/{self.domain}-{preset}")
        self.policy: GoalPolicy | None = None
        self.prompt: str | None = None
        self._parts: dict[str, Any] = {}

    # -- stages ---------------------------------------------------------------------------
    @property
    def vlm_identity(self) -> str:
        """The VLM's identity (without loading it when the agent was loaded from disk)."""
        return getattr(self, "_identity", None) or self.vlm.identity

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
        return with_stage_steps(
            founder_config(self.preset, image_size, self.seed), self.stage_steps
        )

    def pretrain(self, dataset: str | Path | OfflineDataset) -> Founder:
        """Run the pretraining stages that are not done yet (resuming partial ones)."""
        data = dataset if isinstance(dataset, OfflineDataset) else OfflineDataset(dataset)
        if data.domain != self.domain:
            raise DatasetError(
                f"{data.root}: dataset of domain {data.domain!r}, the agent's is {self.domain!r}"
            )
        config = self.config(data.image_size)
        self.run.mkdir(parents=True, exist_ok=True)
        self._write_meta(data)
        pretrain_world_model(self.run, data, config, self.progress)
        pretrain_grounding(self.run, data, self.vlm, config, self.progress, self.reward)
        self._parts.clear()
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
            aligner = load_aligner(aligner_path(self.run, self.vlm), self.vlm.identity)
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
        from dataclasses import replace

        from founder_gym.behavior.train import make_reward, train_behavior
        from founder_gym.grounding.train import load_distance, load_mapping, load_states
        from founder_gym.worldmodel.checkpoint import load_world_model

        wm_dir = self.run / "wm"
        wm = load_world_model(wm_dir)
        states, dataset, _ = load_states(wm_dir)
        mapping = load_mapping(wm_dir, self.vlm.identity)
        embed = self.goal_embedding(prompt)
        with torch.no_grad():
            goal = mapping.goal(embed)
        config: BehaviorConfig = self.config(wm.config.image_size).behavior
        if total_steps is not None:
            config = replace(config, steps=total_steps)
        distance = load_distance(wm_dir) if self.reward == "temporal_distance" else None
        reverse = None
        if self.reward == "wm_clip":
            from founder_gym.grounding.train import load_reverse

            reverse = load_reverse(wm_dir, self.vlm.identity)
            goal = embed  # WM-CLIP's policy is conditioned on the prompt embedding
        if self.reward in GENRL:
            from founder_gym.grounding.connector import genrl_reward
            from founder_gym.grounding.train_genrl import load_connector

            target = load_connector(wm_dir, self.vlm.identity).sequence(embed)
            stoch_distance = (
                load_distance(wm_dir, stoch_only=True) if self.reward == "genrl_tempd" else None
            )
            if stoch_distance is not None:
                from founder_gym.behavior.learner import freeze

                freeze(stoch_distance)
            genrl = genrl_reward(target, wm.config.deter, stoch_distance)
            goal = target.mean(1)  # the policy is conditioned on the target's mean state
        out = self.run / "behavior" / f"{self.reward}-{prompt_key(prompt)}-seed{self.seed}"
        resume = (out / "checkpoint").exists()
        discrete = dataset.discrete
        meta = {
            "prompt": prompt if isinstance(prompt, str) else "<video>",
            "reward": self.reward,
            "vlm": self.vlm.identity,
            "discrete": discrete,
        }
        goal_fn = self._goal_fn(goal, embed, mapping, config)
        learner, _ = train_behavior(
            out,
            wm,
            states,
            goal_fn,
            genrl if self.reward in GENRL else make_reward(self.reward, distance, reverse),
            config,
            meta,
            {"goal": goal, "embedding": embed},
            resume=resume,
            progress=self.progress,
        )
        self.prompt = meta["prompt"]
        self._set_policy(wm, learner.actor, goal, embed, mapping, config, discrete)
        self._parts.update(
            wm=wm,
            learner=learner,
            mapping=mapping,
            distance=distance,
            goal=goal,
            embedding=embed,
            behavior_config=config,
            discrete=discrete,
            behavior_dir=out,
        )
        return self

    def _goal_fn(self, goal, embed, mapping, config: BehaviorConfig):
        """Goals per rollout: samples of Q(z | e_g) when ``goal_sample`` (FOUNDER's own
        goal states only), else the fixed ``goal``."""
        from founder_gym.behavior.train import fixed_goal

        if config.goal_sample and self.reward in ("temporal_distance", "cosine"):
            return _sampled_goal(mapping, embed)
        return fixed_goal(goal)

    def _set_policy(self, wm, actor, goal, embed, mapping, config, discrete) -> None:
        goal_fn = self._goal_fn(goal, embed, mapping, config)
        self.policy = GoalPolicy(wm, actor, goal_fn, config.goal_every, discrete, self.seed)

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
        later agents of any reward and seed must match its domain, preset and VLM)."""
        meta = {
            "domain": self.domain,
            "preset": self.preset,
            "vlm": self.vlm.identity,
            "dataset": str(data.root.resolve()),
            "pretraining_seed": self.seed,
        }
        path = self.run / "founder.json"
        if path.exists():
            old = json.loads(path.read_text())
            for key in ("domain", "preset", "vlm"):
                if old.get(key) != meta[key]:
                    raise ValueError(
                        f"{path}: the run was made with {key}={old.get(key)!r}, this agent has {meta[key]!r}; use another run_dir"
                    )
            return
        path.write_text(json.dumps(meta, indent=2))

    def save(self, path: str | Path) -> Path:
        """Save the current policy and every module it needs (safetensors + JSON)."""
        if self.policy is None:
            raise RuntimeError("nothing to save: no policy learned yet")
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        p = self._parts
        wm = p["wm"]
        save_file(
            {k: v.contiguous() for k, v in wm.state_dict().items()},
            str(tmp / "world_model.safetensors"),
        )
        save_file(
            {k: v.contiguous() for k, v in p["learner"].state_dict().items()},
            str(tmp / "behavior.safetensors"),
        )
        save_file(
            {k: v.contiguous() for k, v in p["mapping"].state_dict().items()},
            str(tmp / "mapping.safetensors"),
        )
        save_file(
            {"goal": p["goal"].detach().clone(), "embedding": p["embedding"].detach().clone()},
            str(tmp / "goal.safetensors"),
        )
        from dataclasses import asdict

        meta = {
            "format": 1,
            "domain": self.domain,
            "preset": self.preset,
            "reward": self.reward,
            "seed": self.seed,
            "prompt": self.prompt,
            "vlm": {
                "name": self._vlm_spec
                if isinstance(self._vlm_spec, str)
                else type(self.vlm).__name__,
                "identity": self.vlm_identity,
            },
            "world_model": {"model": asdict(wm.config), "action_dim": wm.action_dim},
            "mapping": {"embed_dim": p["mapping"].embed_dim, "config": asdict(p["mapping"].config)},
            "behavior": asdict(p["behavior_config"]),
            "discrete": p["discrete"],
            "feat_size": wm.config.feat_size,
            # where it was trained (reports link the stages' logs); absent after a reload
            "trained_in": {
                "run": str(self.run),
                "behavior": str(p["behavior_dir"]) if "behavior_dir" in p else None,
            },
        }
        (tmp / AGENT_FILE).write_text(json.dumps(meta, indent=2))
        if path.exists():
            shutil.rmtree(path)
        tmp.rename(path)
        return path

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
            ValueError: the domain or the VLM identity does not match.
        """
        from founder_gym.behavior.learner import ImaginationLearner
        from founder_gym.grounding.config import MappingConfig
        from founder_gym.grounding.mapping import MappingFunction
        from founder_gym.worldmodel.config import model_config_from_dict
        from founder_gym.worldmodel.model import WorldModel

        path = Path(path)
        meta_path = path / AGENT_FILE
        if not meta_path.is_file():
            raise FileNotFoundError(f"{path} is not a saved FOUNDER agent ({meta_path} is missing)")
        meta = json.loads(meta_path.read_text())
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
            run_dir=meta.get("trained_in", {}).get("run"),
        )
        if vlm is not None and agent.vlm.identity != meta["vlm"]["identity"]:
            raise ValueError(
                f"{path}: agent grounded in VLM {meta['vlm']['identity']!r}, the given VLM is {agent.vlm.identity!r}"
            )
        wm = WorldModel(
            model_config_from_dict(meta["world_model"]["model"]),
            int(meta["world_model"]["action_dim"]),
        )
        wm.load_state_dict(load_file(str(path / "world_model.safetensors")))
        config = BehaviorConfig(**meta["behavior"])
        goals = load_file(str(path / "goal.safetensors"))
        learner = ImaginationLearner(
            int(meta["feat_size"]),
            wm.action_dim,
            bool(meta["discrete"]),
            config,
            int(goals["goal"].shape[-1]),
        )
        learner.load_state_dict(load_file(str(path / "behavior.safetensors")))
        m = meta["mapping"]
        mapping = MappingFunction(int(m["embed_dim"]), wm.config, MappingConfig(**m["config"]))
        mapping.load_state_dict(load_file(str(path / "mapping.safetensors")))
        agent._identity = meta["vlm"]["identity"]
        agent.prompt = meta["prompt"]
        agent._set_policy(
            wm.eval(),
            learner.actor,
            goals["goal"],
            goals["embedding"],
            mapping.eval(),
            config,
            bool(meta["discrete"]),
        )
        agent._parts.update(
            wm=wm,
            learner=learner,
            mapping=mapping,
            goal=goals["goal"],
            embedding=goals["embedding"],
            behavior_config=config,
            discrete=bool(meta["discrete"]),
        )
        return agent


def _sampled_goal(mapping: Any, embed: torch.Tensor):
    def fn(batch: int, generator: torch.Generator) -> torch.Tensor:
        with torch.no_grad():
            return mapping.goal(embed.expand(batch, -1), sample=True)

    return fn
