"""Where a FOUNDER run keeps each stage: the one place that spells a run's paths.

A FOUNDER run ``RUN`` (:class:`RunLayout`)::

    RUN/founder.json                         domain, preset, VLM, dataset of the pretraining
    RUN/wm/                                  the world-model run (:class:`WorldModelRun`)
    RUN/wm-genrl/                            GenRL's world model (observation-only posterior),
                                             trained when a GenRL-family method is asked for
    RUN/aligner-{vlm}.safetensors            text -> video embedding aligner of a VLM
    RUN/aligner-{vlm}.diagnostic.json        its held-out text-to-clip cosine gain
    RUN/behavior/{reward}-{prompt}-seed{k}/  one policy per reward, prompt and seed
    RUN/universal/{reward}-seed{k}/          the universal policy (every prompt) of a reward
    RUN/reward_eval/{task}.json, .md         Table 3: reward consistency on the policies'
                                             test episodes ({task}-dataset-episodes.*: on
                                             the dataset's episodes)
    RUN/report.md, RUN/report/               the run's report and its pictures

A world-model run ``WM`` (:class:`WorldModelRun`; ``RUN/wm`` or any ``pretrain wm --out``)::

    WM/config.json, WM/checkpoint/, WM/tb/, WM/videos/, WM/eval.json
    WM/encoded/{dataset name}/               posterior states of a dataset
    WM/grounding/mapping-{vlm}/              Q(z | e) of a VLM
    WM/grounding/distance/                   D(z_t, z_g)
    WM/grounding/distance-stoch/             D over stochastic states (GenRL-TempD)
    WM/grounding/reverse-{vlm}/              WM-CLIP's reverse map
    WM/grounding/connector-{vlm}/            GenRL's connector
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

ENCODED_DIR = "encoded"
GROUNDING_DIR = "grounding"
# The world models a run can hold, by the kind a reward method asks for: FOUNDER's
# (DreamerV3's h-conditioned posterior) and GenRL's (a posterior on the observation alone).
WORLD_MODEL_DIRS = {"founder": "wm", "genrl": "wm-genrl"}
REWARD_EVAL_SOURCES = ("test-episodes", "dataset-episodes")


@dataclass(frozen=True)
class WorldModelRun:
    """The paths of a world-model run and of the stages trained on it."""

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    @property
    def grounding(self) -> Path:
        return self.root / GROUNDING_DIR

    def encoded(self, dataset_root: str | Path) -> Path:
        """Encodings of the dataset at ``dataset_root`` (keyed by its folder name)."""
        return self.root / ENCODED_DIR / Path(dataset_root).resolve().name

    def mapping(self, vlm_identity: str) -> Path:
        return self.grounding / f"mapping-{vlm_identity}"

    def distance(self, stoch_only: bool = False) -> Path:
        return self.grounding / ("distance-stoch" if stoch_only else "distance")

    def reverse(self, vlm_identity: str) -> Path:
        return self.grounding / f"reverse-{vlm_identity}"

    def connector(self, vlm_identity: str) -> Path:
        return self.grounding / f"connector-{vlm_identity}"

    @property
    def quality(self) -> Path:
        """Held-out quality written at the end of training."""
        return self.root / "eval.json"

    @property
    def videos(self) -> Path:
        return self.root / "videos"


@dataclass(frozen=True)
class RunLayout:
    """The paths of a FOUNDER run (see the module docstring)."""

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    @property
    def meta(self) -> Path:
        return self.root / "founder.json"

    @property
    def wm(self) -> WorldModelRun:
        """FOUNDER's world model (the one every method but GenRL's family uses)."""
        return self.world_model("founder")

    def world_model(self, kind: str) -> WorldModelRun:
        """The world model of ``kind`` (a key of :data:`WORLD_MODEL_DIRS`).

        Raises:
            ValueError: an unknown kind.
        """
        if kind not in WORLD_MODEL_DIRS:
            raise ValueError(
                f"unknown world-model kind {kind!r}; kinds: {sorted(WORLD_MODEL_DIRS)}"
            )
        return WorldModelRun(self.root / WORLD_MODEL_DIRS[kind])

    def world_models(self) -> list[WorldModelRun]:
        """The world models this run holds (the folders that exist)."""
        return [self.world_model(k) for k in WORLD_MODEL_DIRS if self.world_model(k).root.is_dir()]

    def aligner(self, vlm_identity: str) -> Path:
        return self.root / f"aligner-{vlm_identity}.safetensors"

    def aligner_diagnostic(self, vlm_identity: str) -> Path:
        """The held-out diagnostic of :meth:`aligner` (its stage health)."""
        return self.root / f"aligner-{vlm_identity}.diagnostic.json"

    @property
    def behaviors(self) -> Path:
        return self.root / "behavior"

    def behavior(self, reward: str, prompt_key: str, seed: int) -> Path:
        return self.behaviors / f"{reward}-{prompt_key}-seed{seed}"

    @property
    def universals(self) -> Path:
        return self.root / "universal"

    def universal(self, reward: str, seed: int) -> Path:
        return self.universals / f"{reward}-seed{seed}"

    def reward_eval(self, task: str, source: str = "test-episodes") -> Path:
        """The JSON of ``reward-eval`` (its Markdown table has the same name, ``.md``):
        ``source`` ``test-episodes`` (the paper's protocol) or ``dataset-episodes``.

        Raises:
            ValueError: another source.
        """
        if source not in REWARD_EVAL_SOURCES:
            raise ValueError(
                f"reward-eval source must be one of {REWARD_EVAL_SOURCES}, got {source!r}"
            )
        name = task if source == REWARD_EVAL_SOURCES[0] else f"{task}-{source}"
        return self.root / "reward_eval" / f"{name}.json"

    @property
    def report(self) -> Path:
        return self.root / "report.md"

    @property
    def report_pictures(self) -> Path:
        return self.root / "report"
