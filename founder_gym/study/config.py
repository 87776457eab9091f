"""What a domain's study runs (:class:`StudyConfig`) and its presets.

One study is the paper's comparison on one domain: one shared pretraining (world model,
encodings, clip embeddings, aligner, mapping, distance; GenRL's own world model for its
family), then every method on every task with the paper's prompts, ``seeds`` seeds each,
the universal policy zero-shot, the model-free baselines, and the random policy, all
evaluated with ``episodes`` episodes of the task's ground-truth reward. Every method gets
the same budgets: ``stage_steps`` for the model-based ones (one ``behavior`` budget), and
``td3_steps`` / ``hilp_steps`` for the model-free ones. TD3 and HILP need continuous actions;
on a discrete-action domain (Crafter, MineDojo) the model-free baseline is the paper's
Minecraft one, IQL on clip embeddings with the prompt-probability reward (``iql_steps``).

Presets: ``tiny`` (the toy task in tests, seconds to minutes), ``small`` (2 CPU cores: a
domain in about 8-10 core-hours, resumable across sessions), ``paper`` (the paper's budgets, for a GPU).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from founder_gym.tasks import DISCRETE_ACTION_DOMAINS, tasks_of_domain

# The paper's model-based methods (founder_gym.methods names), FOUNDER first.
PAPER_METHODS: tuple[str, ...] = ("temporal_distance", "cosine", "wm_clip", "genrl", "genrl_tempd")
# The paper's tasks per domain (its task table; every other domain: all of its tasks).
PAPER_TASKS: dict[str, tuple[str, ...]] = {
    "cheetah": ("stand", "run", "flip"),
    "walker": ("stand", "walk", "run", "flip"),
    "stickman": ("stand", "walk", "run", "flip"),
    "quadruped": ("stand", "walk", "run"),
}


@dataclass(frozen=True)
class StudyConfig:
    """One domain's study.

    Attributes:
        domain: the domain (``cheetah``, ``walker``, ..., ``reach``).
        tasks: task names (``cheetah-run``); empty: :func:`default_tasks`.
        methods: model-based reward methods (``founder_gym.methods`` names).
        universal: also the universal policy, zero-shot on every task.
        td3_steps, hilp_steps: model-free baselines' gradient steps (0: left out; both 0 on a
            domain of :data:`~founder_gym.tasks.DISCRETE_ACTION_DOMAINS`).
        iql_steps: gradient steps of IQL on clip embeddings (0: left out), the paper's
            baseline for discrete actions.
        seeds: seeds of every learnt agent.
        episodes: evaluation episodes per agent and task (env seeds ``0 .. episodes-1``).
        preset: FOUNDER's and the baselines' network preset (``tiny``, ``small``, ``paper``).
        stage_steps: gradient steps per FOUNDER stage (``wm``, ``mapping``, ``distance``,
            ``aligner``, ``behavior``, ``universal``), replacing the preset's.
        recipe: the dataset recipe collected when ``dataset`` is not given.
        dataset: an existing dataset folder (default: ``runs/datasets/{recipe}-v0``).
        workers: collection workers.
        jobs: agents trained side by side once the shared pretraining is done.
        reward_eval: run the reward-consistency table (the paper's Table 3) per task.
        vlm_weights: the mini VLM's weights file (default: the shipped one).
        prompt_sets: prompt-set kinds (``cross-embodiment``, ``cross-view``) whose videos
            targeting the study's tasks are each a prompt of ``video_methods`` (the paper's
            cross-domain video study), in a table of their own.
        video_methods: the methods prompted with those videos.
    """

    domain: str
    tasks: tuple[str, ...] = ()
    methods: tuple[str, ...] = PAPER_METHODS
    universal: bool = True
    # TD3 and HILP cost about 1.9 s per gradient step on 2 CPU cores (batch 256 through the
    # DrQ-v2 encoder; the demo's TD3 measurement): 300 steps is about 10 min an agent.
    td3_steps: int = 300
    hilp_steps: int = 300
    iql_steps: int = 0
    seeds: tuple[int, ...] = (0, 1)
    episodes: int = 10
    preset: str = "small"
    # 3000 world-model steps (about 40 min on 2 cores): at 1000 the cheetah world model was
    # still learning fast and a prompt's outcome depended on the behaviour seed; at 3000
    # stand held on every seed (results/issue19/README.md, twelfth session).
    stage_steps: dict[str, int] = field(
        default_factory=lambda: {"wm": 3000, "mapping": 1500, "distance": 1000, "behavior": 600}
    )
    recipe: str | None = None
    dataset: str | None = None
    workers: int = 2
    jobs: int = 2
    reward_eval: bool = True
    vlm_weights: str | None = None
    prompt_sets: tuple[str, ...] = ()
    video_methods: tuple[str, ...] = ("temporal_distance", "genrl")

    def __post_init__(self) -> None:
        from founder_gym.agents.stages import STAGES
        from founder_gym.methods import METHODS

        names = [t.name for t in tasks_of_domain(self.domain)]  # raises for a bad domain
        unknown = [t for t in self.tasks if t not in names]
        if unknown:
            raise ValueError(f"tasks {unknown} are not tasks of {self.domain}; known: {names}")
        from founder_gym.eval.prompt_sets import KINDS

        bad_sets = [k for k in self.prompt_sets if k not in KINDS]
        if bad_sets:
            raise ValueError(f"unknown prompt sets {bad_sets}; known: {KINDS}")
        bad = [m for m in (*self.methods, *self.video_methods) if m not in METHODS]
        if bad:
            raise ValueError(f"unknown methods {bad}; known: {sorted(METHODS)}")
        bad_stages = [s for s in self.stage_steps if s not in STAGES]
        if bad_stages:
            raise ValueError(f"unknown stages {bad_stages} in stage_steps; stages: {STAGES}")
        for name in ("episodes", "workers", "jobs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"StudyConfig.{name} must be a positive int, got {value!r}")
        for name in ("td3_steps", "hilp_steps", "iql_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"StudyConfig.{name} must be an int >= 0, got {value!r}")
        if self.domain in DISCRETE_ACTION_DOMAINS and (self.td3_steps or self.hilp_steps):
            raise ValueError(
                f"TD3 and HILP need continuous actions and {self.domain}'s are discrete: "
                f"td3_steps and hilp_steps must be 0, got {self.td3_steps} and "
                f"{self.hilp_steps} (iql_steps runs IQL, the discrete-action baseline)"
            )
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"StudyConfig.seeds must be distinct seeds, got {self.seeds}")
        baselines = self.td3_steps or self.hilp_steps or self.iql_steps
        if not (self.methods or self.universal or baselines):
            raise ValueError("the study has no method: give methods, universal or baselines")

    @property
    def task_names(self) -> tuple[str, ...]:
        """The study's tasks (the given ones, else the domain's defaults)."""
        return self.tasks or default_tasks(self.domain)

    @property
    def dataset_dir(self) -> Path:
        """The dataset folder the study reads (and collects when it is a recipe's)."""
        if self.dataset is not None:
            return Path(self.dataset)
        return Path("runs/datasets") / f"{self.recipe_name}-v0"

    @property
    def recipe_name(self) -> str:
        return self.recipe or f"cpu-small-{self.domain}"

    def to_json(self) -> dict:
        """The config as plain JSON values (with the resolved tasks)."""
        return {**dataclasses.asdict(self), "tasks": list(self.task_names)}


def default_tasks(domain: str) -> tuple[str, ...]:
    """The paper's tasks of ``domain`` (every task of a domain the paper has no subset of)."""
    if domain in PAPER_TASKS:
        return tuple(f"{domain}-{t}" for t in PAPER_TASKS[domain])
    return tuple(t.name for t in tasks_of_domain(domain))


PRESETS: dict[str, dict] = {
    # The toy task in tests: one method, one seed, minutes.
    "tiny": {
        "preset": "tiny",
        "methods": ("temporal_distance",),
        "td3_steps": 0,
        "hilp_steps": 0,
        "seeds": (0,),
        "episodes": 2,
        "stage_steps": {
            "wm": 40,
            "mapping": 40,
            "distance": 40,
            "aligner": 40,
            "behavior": 10,
            "universal": 10,
        },
        "reward_eval": False,
    },
    # 2 CPU cores: StudyConfig's own budgets (world model 3000 steps, behaviour 600).
    "small": {},
    # The paper's budgets (a GPU): the stages' own paper presets.
    "paper": {"preset": "paper", "stage_steps": {}, "td3_steps": 500_000, "hilp_steps": 500_000},
}


# A discrete-action domain's model-free baseline per preset: IQL in place of TD3 and HILP.
# At the small preset 20000 IQL steps (about 34 steps/s on one contended core, clip
# embeddings through 256-wide MLPs) take about 10 min, a TD3 agent's 300 steps' wall time.
DISCRETE_PRESETS: dict[str, dict] = {
    "tiny": {"td3_steps": 0, "hilp_steps": 0},
    "small": {"td3_steps": 0, "hilp_steps": 0, "iql_steps": 20_000},
    "paper": {"td3_steps": 0, "hilp_steps": 0, "iql_steps": 1_000_000},
}


def study_preset(name: str, domain: str, **overrides: object) -> StudyConfig:
    """The study of ``domain`` at preset ``name`` with the fields of ``overrides`` that are
    not None replaced (on a discrete-action domain, IQL in place of TD3 and HILP).

    Raises:
        ValueError: an unknown preset or field, or a bad value (see :class:`StudyConfig`).
    """
    if name not in PRESETS:
        raise ValueError(f"unknown study preset {name!r}; known: {', '.join(PRESETS)}")
    given = {k: v for k, v in overrides.items() if v is not None}
    known = {f.name for f in dataclasses.fields(StudyConfig)} - {"domain"}
    unknown = sorted(set(given) - known)
    if unknown:
        raise ValueError(f"unknown study options {unknown}; known: {', '.join(sorted(known))}")
    discrete = DISCRETE_PRESETS[name] if domain in DISCRETE_ACTION_DOMAINS else {}
    return StudyConfig(domain, **{**PRESETS[name], **discrete, **given})
