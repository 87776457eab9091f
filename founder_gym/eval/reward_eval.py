"""Table 3 of the paper: how well each method's reward agrees with the ground truth on the
test buffers of behaviour learning.

The protocol of the paper's section "Evaluation of the Learned Reward Function" and its
appendix "Evaluation Metrics":

1. the trajectories are all methods' test episodes of one prompt: every trained policy of a
   FOUNDER run for that prompt (``RUN/behavior/{reward}-{prompt}-seed{k}/``, one per method
   and seed) is rolled out in the real env (:mod:`founder_gym.eval.policy_rollouts`), its
   pixels filtered by the world model's posterior into latent trajectories, the simulator's
   ground-truth reward recorded per step;
2. every method's reward scores every trajectory toward the prompt's goal: per-state
   rewards (FOUNDER's ``-D(z_t, z_g)``, the cosine, WM-CLIP's) step by step, GenRL's and
   GenRL-TempD's sequence rewards over the whole trajectory at once (their best alignment of
   the target sequence is chosen over all its steps);
3. both sides are averaged per trajectory, and RankCorr, Spearman, Regret@1 (in mean reward
   per step) and the K-means classifier's precision, recall and F1 are computed across the
   trajectories (:mod:`founder_gym.eval.reward_metrics`).

``founder-gym reward-eval RUN --task TASK`` writes ``RUN/reward_eval/{task}.json`` and
``{task}.md``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from founder_gym.behavior.config import BehaviorConfig
from founder_gym.eval.policy_rollouts import (
    BehaviorPolicy,
    LatentTrajectory,
    RolloutConfig,
    encode_trajectory,
    load_behavior_policy,
    roll_out,
)
from founder_gym.eval.reward_metrics import step_consistency
from founder_gym.methods import METHODS, check_method

RewardFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
EMBEDDING_TOLERANCE = 1e-5  # the policies of one prompt share its embedding
PROTOCOL = (
    "FOUNDER paper, Table 3 and appendix 'Evaluation Metrics': every policy's test "
    "episodes, per-trajectory means of ground-truth and pseudo rewards, Regret@1 in mean "
    "reward per step"
)


@dataclass(frozen=True)
class RewardEvalConfig:
    """What ``reward-eval`` scores.

    Attributes:
        rollout: each policy's test episodes.
        methods: the rewards scored (default every registered method; one whose modules
            the run lacks is skipped, with the reason recorded).
        env_kwargs: passed to ``gym.make`` (the world model's ``image_size`` is the default).
    """

    rollout: RolloutConfig = field(default_factory=RolloutConfig)
    methods: tuple[str, ...] = tuple(METHODS)
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.methods:
            raise ValueError("RewardEvalConfig.methods is empty")
        for name in self.methods:
            check_method(name)


@dataclass(frozen=True)
class MethodReward:
    """One method's reward toward the prompt: ``reward(feat (N, T, F), goal (N, G)) -> (N, T)``,
    its ``(1, G)`` goal and the kind of world model whose states it scores."""

    name: str
    reward: RewardFn
    goal: torch.Tensor
    world_model: str = "founder"


@torch.no_grad()
def score_trajectory(method: MethodReward, feat: torch.Tensor) -> np.ndarray:
    """``(T,)`` the method's rewards of ``z_1 .. z_T`` of a ``(T + 1, F)`` trajectory: one
    call over the whole trajectory, so a sequence reward aligns its target over all of it."""
    if feat.ndim != 2 or len(feat) < 2:
        raise ValueError(f"a latent trajectory is (T + 1, F) with T >= 1, got {tuple(feat.shape)}")
    rewards = method.reward(feat[None, 1:], method.goal.to(feat.dtype))
    return rewards[0].double().numpy()


def consistency_table(
    true_steps: Sequence[np.ndarray], pseudo_steps: dict[str, Sequence[np.ndarray]]
) -> dict[str, dict[str, Any]]:
    """Each method's metrics (:func:`~founder_gym.eval.reward_metrics.step_consistency`)
    from per-step ground truth and its per-step rewards of the same trajectories."""
    rows = {}
    for name, steps in pseudo_steps.items():
        rows[name] = {"title": METHODS[name].title, **step_consistency(true_steps, steps).as_dict()}
    return rows


def find_behaviors(run: str | Path, prompt: str) -> list[Path]:
    """The trained behaviour folders of ``run`` whose prompt is ``prompt``, sorted.

    Raises:
        FileNotFoundError: none (the message lists the prompts there are).
    """
    from founder_gym.common.run_layout import RunLayout
    from founder_gym.common.training_state import CHECKPOINT_DIR, read_run_config

    root = RunLayout(run).behaviors
    found, prompts = [], set()
    for folder in sorted(root.glob("*")) if root.is_dir() else []:
        if not (folder / CHECKPOINT_DIR).is_dir():
            continue
        recorded = read_run_config(folder, "behaviour").get("prompt")
        prompts.add(str(recorded))
        if recorded == prompt:
            found.append(folder)
    if not found:
        raise FileNotFoundError(
            f"{root}: no trained policy for the prompt {prompt!r}; prompts there: "
            f"{sorted(prompts) or 'none'} (train one with `founder-gym learn`)"
        )
    return found


def method_rewards(
    run: str | Path,
    models: dict[str, Any],
    embedding: torch.Tensor,
    vlm_identity: str,
    behavior: BehaviorConfig,
    methods: Sequence[str],
) -> tuple[list[MethodReward], dict[str, str]]:
    """The rewards of ``methods`` toward the prompt of ``(1, E)`` ``embedding``, each on its
    own world model (``models``: kind -> loaded world model; GenRL's family has its own,
    grounded by that world model's mapping of ``vlm_identity``), and ``{method: why}`` for
    those whose world model or trained modules the run lacks."""
    from founder_gym.common.errors import CheckpointError
    from founder_gym.common.run_layout import RunLayout
    from founder_gym.grounding.train import load_mapping
    from founder_gym.methods import get_method
    from founder_gym.methods.base import GoalContext

    layout = RunLayout(run)
    rewards, skipped = [], {}
    for name in methods:
        method = get_method(name)
        kind = method.world_model
        if kind not in models:
            skipped[name] = f"no {layout.world_model(kind).root.name}/ world model in {run}"
            continue
        wm_run = layout.world_model(kind)
        try:
            mapping = load_mapping(wm_run.root, vlm_identity)
            context = GoalContext(wm_run, models[kind], mapping, embedding, vlm_identity, behavior)
            objective = method.objective(context)
        except CheckpointError as error:
            skipped[name] = str(error)
            continue
        rewards.append(MethodReward(name, objective.reward, objective.goal.detach(), kind))
    return rewards, skipped


def _check_same_prompt(policies: list[BehaviorPolicy]) -> None:
    first = policies[0]
    for other in policies[1:]:
        if other.meta.get("vlm") != first.meta.get("vlm"):
            raise ValueError(
                f"{other.folder} is grounded in VLM {other.meta.get('vlm')!r}, {first.folder} "
                f"in {first.meta.get('vlm')!r}: score one VLM's policies at a time"
            )
        same = other.embedding.shape == first.embedding.shape and torch.allclose(
            other.embedding, first.embedding, atol=EMBEDDING_TOLERANCE
        )
        if not same:
            raise ValueError(
                f"{other.folder} and {first.folder} hold different prompt embeddings "
                "(another aligner or prompt): they are not one prompt's test buffers"
            )


def reward_eval(
    run: str | Path,
    task: str,
    prompt: str | None = None,
    behaviors: Sequence[str | Path] | None = None,
    config: RewardEvalConfig | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Table 3 for one prompt of a FOUNDER run (see the module docstring).

    Args:
        run: the FOUNDER run (holds ``wm/``, GenRL's ``wm-genrl/`` where trained, and
            ``behavior/``).
        task: whose env and ground-truth reward the policies are tested on.
        prompt: the prompt whose policies are tested (default: the task's).
        behaviors: the behaviour folders to test, in place of those of ``prompt``.
        config: episodes, methods, env arguments.

    Returns:
        ``task``, ``prompt``, ``protocol``, ``policies`` (folder, reward, mean ground-truth
        reward per step), ``methods`` (each scored method's metrics), ``skipped`` (method ->
        why), ``trajectories`` (per trajectory: its policy, steps, the ground-truth mean
        and each method's mean).

    Raises:
        FileNotFoundError: no policy of the prompt.
        ValueError: policies of different VLMs or prompt embeddings, or no method left.
    """
    from founder_gym.common.run_layout import WORLD_MODEL_DIRS, RunLayout
    from founder_gym.grounding.train import load_mapping
    from founder_gym.methods import get_method
    from founder_gym.tasks import get_task
    from founder_gym.worldmodel.checkpoint import load_world_model

    config = config or RewardEvalConfig()
    spec = get_task(task)
    prompt = prompt or spec.prompt
    folders = [Path(b) for b in behaviors] if behaviors else find_behaviors(run, prompt)
    layout = RunLayout(run)
    models = {
        wm.root.name: load_world_model(wm.root)
        for wm in layout.world_models()
        if (wm.root / "checkpoint").is_dir()
    }
    models = {kind: models[d] for kind, d in WORLD_MODEL_DIRS.items() if d in models}
    policies, kinds, mappings = [], [], {}
    for folder in folders:
        identity = _recorded_vlm(folder)
        method = get_method(_recorded_reward(folder))
        kind = method.world_model
        if kind not in models:
            raise FileNotFoundError(
                f"{folder}: trained on the {kind!r} world model, which {run} does not hold"
            )
        if (kind, identity) not in mappings:
            mappings[kind, identity] = load_mapping(layout.world_model(kind).root, identity)
        policies.append(
            load_behavior_policy(
                folder, models[kind], mappings[kind, identity], method, config.rollout.seed
            )
        )
        kinds.append(kind)
    _check_same_prompt(policies)
    first = policies[0]
    rewards, skipped = method_rewards(
        run, models, first.embedding, str(first.meta["vlm"]), first.config, config.methods
    )
    if not rewards:
        raise ValueError(f"{run}: no method's reward can be scored: {skipped}")
    if len(policies) * config.rollout.episodes < 2:
        raise ValueError(
            f"{len(policies)} policy x {config.rollout.episodes} episode: the metrics compare "
            "at least 2 test trajectories (raise episodes)"
        )
    size = next(iter(models.values())).config.image_size
    env_kwargs = {"image_size": size, **config.env_kwargs}
    buffers: list[list[LatentTrajectory]] = [
        roll_out(behavior, spec.name, config.rollout, env_kwargs)
        for behavior in tqdm(policies, desc="test episodes", unit="policy", disable=not progress)
    ]
    trajectories = [t for buffer in buffers for t in buffer]
    owners = [kind for kind, buffer in zip(kinds, buffers, strict=True) for _ in buffer]
    true_steps = [t.rewards for t in trajectories]
    pseudo: dict[str, list[np.ndarray]] = {m.name: [] for m in rewards}
    needed = {m.world_model for m in rewards}
    for t, owner in tqdm(
        list(zip(trajectories, owners, strict=True)),
        desc="pseudo rewards",
        unit="trajectory",
        disable=not progress,
    ):
        # each method scores the episode as its own world model sees it
        feats = {k: t.feat if k == owner else encode_trajectory(models[k], t) for k in needed}
        for m in rewards:
            pseudo[m.name].append(score_trajectory(m, feats[m.world_model]))
    return {
        "task": spec.name,
        "prompt": prompt,
        "protocol": PROTOCOL,
        "config": {**asdict(config), "methods": [m.name for m in rewards]},
        "policies": [
            {
                "folder": str(p.folder),
                "reward": p.meta.get("reward"),
                "mean_true_reward": float(np.mean([t.rewards.mean() for t in buffer])),
            }
            for p, buffer in zip(policies, buffers, strict=True)
        ],
        "methods": consistency_table(true_steps, pseudo),
        "skipped": skipped,
        "trajectories": [
            {
                "policy": t.policy,
                "reward": t.reward,
                "episode": t.episode,
                "steps": t.steps,
                "true_mean": float(t.rewards.mean()),
                "pseudo_mean": {name: float(np.mean(v[k])) for name, v in pseudo.items()},
            }
            for k, t in enumerate(trajectories)
        ],
    }


def _recorded_reward(folder: Path) -> str:
    from founder_gym.common.training_state import read_run_config

    return check_method(str(read_run_config(folder, "behaviour").get("reward")))


def _recorded_vlm(folder: Path) -> str:
    from founder_gym.common.training_state import read_run_config

    return str(read_run_config(folder, "behaviour").get("vlm"))


METRIC_COLUMNS = (
    ("rank_corr", "Corr"),
    ("regret_at_1", "Regret@1"),
    ("precision", "Precision"),
    ("recall", "Recall"),
    ("f1", "F1"),
    ("spearman", "Spearman"),
)


def to_markdown(result: dict[str, Any]) -> str:
    """The result as the paper's Table 3 (one row per method) with the tested policies."""
    rows = result["methods"]
    n = next(iter(rows.values()))["trajectories"] if rows else 0
    lines = [
        f"# Reward consistency: {result['task']}, prompt {result['prompt']!r}",
        "",
        f"{n} trajectories. Protocol: {result['protocol']}.",
        "",
        "| Method | " + " | ".join(title for _, title in METRIC_COLUMNS) + " |",
        "|---|" + "---:|" * len(METRIC_COLUMNS),
    ]
    for row in rows.values():
        cells = " | ".join(f"{row[key]:.2f}" for key, _ in METRIC_COLUMNS)
        lines.append(f"| {row['title']} | {cells} |")
    for name, why in result.get("skipped", {}).items():
        lines.append(f"| {METHODS[name].title} | not scored: {why} |" + " |" * 5)
    truths = {round(t["true_mean"], 12) for t in result.get("trajectories", ())}
    if len(truths) == 1:
        lines += [
            "",
            f"Every trajectory's ground-truth reward per step is {truths.pop():.3f}: with no "
            "spread to rank, Corr and Spearman are undefined (nan) and the other columns "
            "say nothing about the rewards.",
        ]
    if result["policies"]:
        lines += ["", "| Policy | Trained with | Mean true reward per step |", "|---|---|---:|"]
    for p in result["policies"]:
        lines.append(f"| {Path(p['folder']).name} | {p['reward']} | {p['mean_true_reward']:.3f} |")
    return "\n".join(lines) + "\n"


def write_reward_eval(result: dict[str, Any], json_path: str | Path) -> tuple[Path, Path]:
    """Write ``result`` as JSON at ``json_path`` and as Markdown beside it (``.md``)."""
    import json

    out = Path(json_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    table = out.with_suffix(".md")
    table.write_text(to_markdown(result))
    return out, table
