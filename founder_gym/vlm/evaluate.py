"""``founder-gym vlm eval``: how well a VLM grounds language in the project's domains.

- Retrieval: held-out clips with their captions; for each distinct caption meaning, are
  clips of that meaning among the top 1 / top 5 clips by similarity (recall@1, recall@5)?
- Zero-shot task classification: the clips of each task's expert runs where the task's
  ground-truth reward is highest (the expert runs are training runs: early clips do not
  show the task) are ranked against the domain's task prompts, the paper's and our
  paraphrases; accuracy = the clip's own task ranks first.
- Prompt precision: what FOUNDER's goal for a prompt is grounded in. Every step's clip of
  the held-out episodes (random, exploration and every expert's) is ranked by similarity
  to each task's prompt; precision = the share of the nearest ``top`` fraction that comes
  from the task's own expert episodes (chance: that expert's share of the steps).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from founder_gym.data.dataset import OfflineDataset
from founder_gym.tasks import tasks_of_domain
from founder_gym.vlm.base import VideoLanguageModel
from founder_gym.vlm.holdout import Holdout
from founder_gym.vlm.train_mini import CaptionedClips

LATE_FRACTION = 0.3  # the last 30% of an expert run's episodes (when no reward is recorded)
MAX_CLIPS_PER_EPISODE = 4
# A clip shows its task when it earns at least this share of the reward of the task's best
# clip among the episodes scored: the expert runs are training runs, and their early
# checkpoints' clips may not perform the task at all (cheetah stand's middle stage of
# 2026-12-21 scored 0.01 normalized; 15 of its 24 "stand" clips showed no stand).
MIN_REWARD_SHARE = 0.5
PROMPT_TOP = 0.01  # prompt precision counts the nearest 1% of step clips

PARAPHRASES: dict[str, str] = {
    "cheetah-stand": "the robot balances upright on its back leg",
    "cheetah-run": "the robot sprints forward quickly",
    "cheetah-flip": "the robot spins around head over heels",
    "walker-stand": "a biped stays upright without moving",
    "walker-walk": "a biped strolls forward",
    "walker-run": "a biped dashes ahead",
    "walker-flip": "a biped somersaults",
    "stickman-stand": "a stick figure stays on its feet",
    "stickman-walk": "a stick figure strolls forward",
    "stickman-run": "a stick figure dashes ahead",
    "stickman-flip": "a stick figure somersaults",
    "quadruped-stand": "a four-legged robot stays upright",
    "quadruped-walk": "a four-legged robot strolls forward",
    "quadruped-run": "a four-legged robot dashes ahead",
    "kitchen-light": "the lamp switch gets turned on",
    "kitchen-slide": "the upper sliding door is pushed aside",
    "kitchen-microwave": "the microwave gets opened",
    "kitchen-burner": "a stove knob is twisted",
    "kitchen-kettle": "the kettle is shoved forward",
    "crafter-hunt-cow": "the player kills a cow for food",
    "crafter-chop-trees": "the player cuts down trees",
    "crafter-drink-water": "the player drinks from a lake",
    "crafter-collect-sapling": "the player picks up a young plant",
    "crafter-place-table": "the player builds a workbench",
    "crafter-defeat-zombie": "the player fights off a zombie",
    "reach-top-left": "go to the upper left corner",
    "reach-top-right": "go to the upper right corner",
    "reach-bottom-left": "go to the lower left corner",
    "reach-bottom-right": "go to the lower right corner",
    "reach-center": "go to the middle",
}


@dataclass
class RetrievalResult:
    """Text-to-video retrieval on held-out clips of one domain."""

    domain: str
    queries: int
    recall_at_1: float
    recall_at_5: float


@dataclass
class ZeroShotResult:
    """Zero-shot task classification of expert clips of one domain."""

    domain: str
    clips: int
    accuracy_paper: float
    accuracy_paraphrase: float
    per_task: dict[str, float]


@dataclass
class PromptPrecisionResult:
    """Prompt -> dataset-clip retrieval of one domain (see the module doc)."""

    domain: str
    steps: int
    top: int
    per_task: dict[str, float]
    chance: dict[str, float]

    @property
    def mean(self) -> float:
        return float(np.mean(list(self.per_task.values()))) if self.per_task else float("nan")


def model_holdout(vlm: VideoLanguageModel) -> Holdout:
    """The held-out split ``vlm`` was trained under: the one its weights record (the mini
    VLM), else the default (a model trained elsewhere saw none of these datasets)."""
    metadata = getattr(vlm, "metadata", None)
    return Holdout.of_weights(metadata) if metadata is not None else Holdout()


def retrieval(
    vlm: VideoLanguageModel,
    dataset: OfflineDataset,
    clips: int = 256,
    seed: int = 0,
    holdout: Holdout | None = None,
) -> RetrievalResult:
    """Recall@1/@5 of caption -> clip retrieval on held-out episodes (``holdout``'s split;
    default: the one ``vlm`` was trained under, :func:`model_holdout`).

    One query per distinct meaning among the clips (its first sampled caption, so the
    wording is one of the paraphrases); a retrieved clip is a hit when its caption means
    the same (:func:`~founder_gym.vlm.captions.caption_meaning`)."""
    holdout = holdout or model_holdout(vlm)
    sampler = CaptionedClips([dataset], vlm.frames_per_clip, "holdout", holdout, seed)
    frames, captions = sampler.sample(clips)
    meanings = sampler.meanings
    video = vlm.embed_video(frames.numpy())
    unique = list(dict.fromkeys(meanings))
    queries = [captions[meanings.index(m)] for m in unique]
    text = vlm.embed_text(queries)
    labels = np.array([unique.index(m) for m in meanings])
    order = torch.argsort(text @ video.T, dim=1, descending=True).numpy()
    hits1 = [labels[order[q, 0]] == q for q in range(len(unique))]
    hits5 = [np.any(labels[order[q, :5]] == q) for q in range(len(unique))]
    return RetrievalResult(
        dataset.domain, len(unique), float(np.mean(hits1)), float(np.mean(hits5))
    )


def expert_windows(
    dataset: OfflineDataset,
    frames: int,
    per_task: int,
    rng: np.random.Generator,
    holdout: Holdout | None = None,
    min_share: float = MIN_REWARD_SHARE,
) -> dict[str, list[tuple[int, int]]]:
    """``per_task`` clips ``(episode, start)`` of each task from its expert runs, where the
    task is done best.

    The expert runs of a reward-free dataset are training runs, so many of their clips do
    not show the task yet: clips are ranked by the task's ground-truth reward (recorded in
    the privileged infos, never seen by FOUNDER) averaged over the clip, and the best
    non-overlapping ones are kept (at most ``MAX_CLIPS_PER_EPISODE`` per episode, so one
    lucky episode does not fill the set), among those earning at least ``min_share`` of the
    best clip's reward when that is positive (fewer than ``per_task`` when fewer do; 0
    keeps every clip). Without recorded rewards the clips come from the
    late part of the runs, where the expert is best. With ``holdout`` only the held-out
    episodes of that split (the mini VLM's: :func:`model_holdout`) are used.
    """
    if not 0 <= min_share < 1:
        raise ValueError(f"min_share must be in [0, 1), got {min_share}")
    held = None if holdout is None else holdout.mask(dataset)
    by_task: dict[str, list[int]] = {}
    for i in range(len(dataset)):
        if held is not None and not held[i]:
            continue
        source = dataset.source(i)
        if source.get("policy") == "expert":
            by_task.setdefault(source["task"], []).append(i)
    out = {}
    for task, episodes in by_task.items():
        key = f"reward/{task}"
        scored: list[tuple[float, int, int]] = []
        for e in episodes:
            infos = dataset.privileged(e)
            if key not in infos:
                break
            reward = np.asarray(infos[key], np.float64)
            if len(reward) < frames:
                continue
            window = np.convolve(reward, np.ones(frames) / frames, mode="valid")
            starts = np.arange(0, len(window), frames)  # non-overlapping clips
            scored += [(float(window[t]), e, int(t)) for t in starts]
        if scored and len(scored) >= per_task:
            scored.sort(key=lambda x: -x[0])
            best = scored[0][0]
            # a share of a reward is only meaningful above 0 (reach's rewards are negative)
            floor = min_share * best if min_share > 0 and best > 0 else -np.inf
            chosen, per_episode = [], {}
            for reward, e, t in scored:
                if reward < floor:
                    break
                if per_episode.get(e, 0) < MAX_CLIPS_PER_EPISODE:
                    chosen.append((e, t))
                    per_episode[e] = per_episode.get(e, 0) + 1
                if len(chosen) == per_task:
                    break
        else:
            late = episodes[int(len(episodes) * (1 - LATE_FRACTION)) :] or episodes
            chosen = []
            for _ in range(per_task):
                e = late[int(rng.integers(len(late)))]
                chosen.append((e, int(rng.integers(0, dataset.lengths[e] + 2 - frames))))
        out[task] = chosen
    return out


def expert_clips(
    dataset: OfflineDataset,
    frames: int,
    per_task: int,
    rng: np.random.Generator,
    holdout: Holdout | None,
    min_share: float = MIN_REWARD_SHARE,
) -> dict[str, np.ndarray]:
    """uint8 ``(N, F, S, S, 3)`` clips (``N <= per_task``) of :func:`expert_windows` per
    task."""
    windows = expert_windows(dataset, frames, per_task, rng, holdout, min_share)
    return {
        task: np.stack([np.asarray(dataset.images(e)[t : t + frames]) for e, t in chosen])
        for task, chosen in windows.items()
        if chosen
    }


def zero_shot(
    vlm: VideoLanguageModel,
    dataset: OfflineDataset,
    per_task: int = 32,
    seed: int = 0,
    aligner: torch.nn.Module | None = None,
    holdout: Holdout | None = None,
    min_share: float = MIN_REWARD_SHARE,
) -> ZeroShotResult:
    """Classify expert clips of each task against the domain's task prompts (with
    ``holdout``, clips of its held-out episodes only; clips that earn less than
    ``min_share`` of the task's best clip's reward are left out: see
    :func:`expert_windows`)."""
    rng = np.random.default_rng(seed)
    clips = expert_clips(dataset, vlm.frames_per_clip, per_task, rng, holdout, min_share)
    if not clips:
        raise ValueError(f"{dataset.root}: no expert episodes to classify")
    tasks = [t.name for t in tasks_of_domain(dataset.domain)]

    def prompts_embedding(texts: Sequence[str]) -> torch.Tensor:
        text = vlm.embed_text(list(texts))
        if aligner is not None:
            with torch.no_grad():
                text = aligner(text)
        return text

    paper = prompts_embedding([t.prompt for t in tasks_of_domain(dataset.domain)])
    para = prompts_embedding([PARAPHRASES[t] for t in tasks])
    correct_paper, correct_para, per_task_acc, total = 0, 0, {}, 0
    for task, frames in clips.items():
        video = vlm.embed_video(frames)
        truth = tasks.index(task)
        hits = (video @ paper.T).argmax(1) == truth
        correct_paper += int(hits.sum())
        correct_para += int(((video @ para.T).argmax(1) == truth).sum())
        per_task_acc[task] = float(hits.float().mean())
        total += len(frames)
    return ZeroShotResult(
        dataset.domain, total, correct_paper / total, correct_para / total, per_task_acc
    )


def prompt_precision(
    vlm: VideoLanguageModel,
    dataset: OfflineDataset,
    top: float = PROMPT_TOP,
    aligner: torch.nn.Module | None = None,
    holdout: Holdout | None = None,
) -> PromptPrecisionResult:
    """For each task with expert episodes in ``dataset``, the share of the ``top`` fraction
    of step clips nearest its paper prompt that come from its expert episodes (with
    ``holdout``, the clips of its held-out episodes only).

    Raises:
        ValueError: ``top`` outside ``(0, 1]``, or no expert episodes in the dataset.
    """
    if not 0 < top <= 1:
        raise ValueError(f"top must be in (0, 1], got {top}")
    held = None if holdout is None else holdout.mask(dataset)
    episodes = [i for i in range(len(dataset)) if held is None or held[i]]
    labels: list[str] = []
    chunks = []
    for i in episodes:
        source = dataset.source(i)
        label = source["task"] if source.get("policy") == "expert" else ""
        clips = vlm.embed_steps(np.asarray(dataset.images(i)))  # (N + 1, dim)
        chunks.append(torch.nn.functional.normalize(clips.float(), dim=-1))
        labels += [label] * len(clips)
    tasks = [t for t in tasks_of_domain(dataset.domain) if t.name in set(labels)]
    if not tasks:
        raise ValueError(f"{dataset.root}: no expert episodes for prompt precision")
    clips = torch.cat(chunks)  # (steps, dim)
    truth = np.asarray(labels)
    text = vlm.embed_text([t.prompt for t in tasks])
    if aligner is not None:
        with torch.no_grad():
            text = aligner(text)
    text = torch.nn.functional.normalize(text.float(), dim=-1)  # (tasks, dim)
    k = max(1, int(top * len(clips)))
    near = torch.topk(clips @ text.T, k, dim=0).indices.numpy()  # (k, tasks)
    per_task = {t.name: float((truth[near[:, j]] == t.name).mean()) for j, t in enumerate(tasks)}
    chance = {t.name: float((truth == t.name).mean()) for t in tasks}
    return PromptPrecisionResult(dataset.domain, len(clips), k, per_task, chance)
