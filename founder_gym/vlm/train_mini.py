"""Train the mini VLM contrastively on captioned clips of collected datasets.

Clips are 8 consecutive steps of any dataset (any domain, any camera); their captions come
from the privileged state (:mod:`founder_gym.vlm.captions`), so they are never read by
FOUNDER's own training. Loss: symmetric InfoNCE with a learned temperature, where clips
whose captions mean the same (same attributes, whatever the paraphrase) count as positives
of each other, so paraphrases are never negatives.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from founder_gym.common import distributed
from founder_gym.common.precision import autocast, check_precision
from founder_gym.common.precision import resolve as resolve_precision
from founder_gym.common.training_loop import LoopSettings, TrainingLoop, gradient_step
from founder_gym.data.dataset import OfflineDataset
from founder_gym.vlm.captions import caption_clip, caption_meaning
from founder_gym.vlm.holdout import Holdout
from founder_gym.vlm.mini import MiniConfig, MiniVLMModel, load_minilm, minilm_sentences, save_mini

log = logging.getLogger("founder_gym")
MAX_LOGIT_SCALE = 100.0
PROBE_BATCH = 8  # clips of the precision probe's step
STATE_CACHE_EPISODES = 4096
SENTENCE_CACHE = 200_000


class SentenceCache:
    """MiniLM embeddings of captions, computed once per distinct string (captions repeat)."""

    def __init__(self) -> None:
        self.encoder, self.tokenizer = load_minilm()
        self._cache: dict[str, torch.Tensor] = {}

    def __call__(self, captions: list[str]) -> torch.Tensor:
        """``(N, 384)`` embeddings of ``captions``."""
        missing = [c for c in dict.fromkeys(captions) if c not in self._cache]
        if missing:
            if len(self._cache) + len(missing) > SENTENCE_CACHE:
                self._cache.clear()
            fresh = minilm_sentences(self.encoder, self.tokenizer, missing, torch.device("cpu"))
            self._cache.update(zip(missing, fresh, strict=True))
        return torch.stack([self._cache[c] for c in captions])


@dataclass(frozen=True)
class MiniTrainConfig:
    """Training recipe of the mini VLM.

    Attributes:
        steps: gradient steps.
        batch_size: clips per step.
        lr: AdamW learning rate.
        weight_decay: AdamW weight decay.
        seed: seed of clip sampling, captions and initialisation.
        holdout_every: every n-th episode of each recipe part of each dataset is held out
            for evaluation (:class:`~founder_gym.vlm.holdout.Holdout`, rule
            ``holdout_rule``; the split is recorded in the weights).
        holdout_rule: ``per-source`` (every n-th of each part) or ``every`` (of the whole
            dataset, the rule of weights trained before 2026-12-21).
        domains_per_batch: datasets each batch is drawn from (None: all).
        checkpoint_every: steps between resumable checkpoints.
        log_every: steps between TensorBoard scalars.
        grad_clip: bound of the global gradient norm (None: no clipping, as the shipped
            weights were trained).
        precision: ``auto`` (a probe of this model's own step picks bf16 autocast only
            where it is faster here: small convolutions often are not), ``fp32`` or ``bf16``.
    """

    steps: int = 3000
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0
    holdout_every: int = 10
    holdout_rule: str = "per-source"
    domains_per_batch: int | None = 2
    checkpoint_every: int = 250
    log_every: int = 10
    grad_clip: float | None = None
    precision: str = "auto"

    def __post_init__(self) -> None:
        check_precision(self.precision, "MiniTrainConfig.precision")
        for name in ("steps", "batch_size", "lr", "holdout_every", "checkpoint_every", "log_every"):
            if getattr(self, name) <= 0:
                raise ValueError(
                    f"MiniTrainConfig.{name} must be positive, got {getattr(self, name)}"
                )
        if self.domains_per_batch is not None and self.domains_per_batch < 1:
            raise ValueError(
                f"MiniTrainConfig.domains_per_batch must be >= 1 or None, "
                f"got {self.domains_per_batch}"
            )
        Holdout(self.holdout_every, self.holdout_rule)  # raises on a bad split

    @property
    def holdout(self) -> Holdout:
        """The held-out split of this recipe."""
        return Holdout(self.holdout_every, self.holdout_rule)


class CaptionedClips:
    """Samples (clip, caption) pairs from datasets of several domains.

    Args:
        datasets: the datasets.
        frames: clip length.
        split: ``"train"`` or ``"holdout"`` episodes.
        holdout: the held-out split (an int ``n``: every n-th episode of each recipe part).
        seed: sampling seed.
    """

    def __init__(
        self,
        datasets: Sequence[OfflineDataset],
        frames: int,
        split: str,
        holdout: Holdout | int,
        seed: int,
    ) -> None:
        self.datasets = list(datasets)
        self.frames = frames
        self.rng = np.random.default_rng(seed)
        self.pools: list[np.ndarray] = []
        if not isinstance(holdout, Holdout):
            holdout = Holdout(every=holdout)
        for data in self.datasets:
            ids = np.arange(len(data))
            held = holdout.mask(data)
            chosen = ids[held] if split == "holdout" else ids[~held]
            self.pools.append(chosen[data.lengths[chosen] + 1 >= frames])
        if not any(len(p) for p in self.pools):
            raise ValueError(f"no {split} episode of at least {frames} steps in the datasets")
        self._states: dict[tuple[int, int], np.ndarray] = {}

    def _episode_states(self, d: int, episode: int) -> np.ndarray:
        key = (d, episode)
        if key not in self._states:
            if len(self._states) >= STATE_CACHE_EPISODES:
                self._states.pop(next(iter(self._states)))
            self._states[key] = self.datasets[d].privileged(episode)["state"]
        return self._states[key]

    def sample(self, count: int, domains: int | None = None) -> tuple[torch.Tensor, list[str]]:
        """``count`` clips uint8 ``(count, F, S, S, 3)`` and their captions.

        ``domains``: draw the batch from that many randomly chosen datasets only (harder
        negatives: clips of one domain must be told apart by posture and motion). The
        captions' meanings (:func:`~founder_gym.vlm.captions.caption_meaning`) are left in
        ``self.meanings``."""
        clips, captions, meanings = [], [], []
        usable = [i for i, p in enumerate(self.pools) if len(p)]
        if domains is not None and domains < len(usable):
            picked = self.rng.choice(len(usable), size=domains, replace=False)
            usable = [usable[int(i)] for i in sorted(picked)]
        for _ in range(count):
            d = usable[int(self.rng.integers(len(usable)))]
            data = self.datasets[d]
            episode = int(self.pools[d][int(self.rng.integers(len(self.pools[d])))])
            start = int(self.rng.integers(0, data.lengths[episode] + 2 - self.frames))
            clips.append(np.asarray(data.images(episode)[start : start + self.frames]))
            states = self._episode_states(d, episode)[start : start + self.frames]
            captions.append(caption_clip(data.domain, states, self.rng))
            meanings.append(caption_meaning(data.domain, states))
        self.meanings = meanings
        return torch.from_numpy(np.stack(clips)), captions


def contrastive_loss(
    video: torch.Tensor, text: torch.Tensor, labels: list[str], scale: torch.Tensor
) -> torch.Tensor:
    """Symmetric multi-positive InfoNCE over a batch: pairs with the same label (the
    captions' meaning, or the caption itself) are positives of each other."""
    logits = scale * video @ text.T
    ids = {c: i for i, c in enumerate(dict.fromkeys(labels))}
    labels = torch.tensor([ids[c] for c in labels])
    positive = (labels[:, None] == labels[None, :]).float()
    targets = positive / positive.sum(1, keepdim=True)
    return 0.5 * (
        torch.sum(-targets * F.log_softmax(logits, 1), 1).mean()
        + torch.sum(-targets * F.log_softmax(logits.T, 1), 1).mean()
    )


def checkpoint_dir(out: str | Path) -> Path:
    """Where :func:`train_mini` keeps its resumable state for the weights file ``out``."""
    out = Path(out)
    return out.with_name(out.name + ".train")


def _check_recipe(run: Path, saved: dict, recipe: dict) -> None:
    """Resume only the same datasets, model and recipe (a new step budget is allowed: the
    cosine schedule then ends at the new budget, and a warning says so)."""

    def without_steps(r: dict) -> dict:
        r = json.loads(json.dumps(r))
        old = r["train"].pop("steps")
        return {**r, "steps": old}

    old, new = without_steps(saved), without_steps(recipe)
    if {**old, "steps": 0} != {**new, "steps": 0}:
        raise ValueError(
            f"{run} was trained with {saved}, not {recipe}; resume with the same "
            "datasets and recipe or remove the folder"
        )
    if old["steps"] != new["steps"]:
        log.warning(
            "mini VLM %s: step budget %d -> %d (the new budget is honoured; the cosine "
            "learning-rate schedule now ends there)",
            run,
            old["steps"],
            new["steps"],
        )


def _cosine_lr(config: MiniTrainConfig, step: int) -> float:
    return 0.5 * config.lr * (1.0 + math.cos(math.pi * step / config.steps))


def train_mini(
    datasets: Sequence[OfflineDataset],
    out: str | Path,
    model_config: MiniConfig | None = None,
    config: MiniTrainConfig | None = None,
    progress: bool = True,
    resume: bool = False,
) -> Path:
    """Train the mini VLM and save it to ``out`` (safetensors).

    Every ``config.checkpoint_every`` steps the weights, AdamW state and sampling RNG are
    written to ``checkpoint_dir(out)``; ``resume=True`` continues from there (same datasets
    and recipe, checked), so a long run may span sessions. The folder is removed once
    ``out`` is written.

    Raises:
        FileExistsError: a checkpoint exists and ``resume`` is not set.
        CheckpointError: ``resume`` without a checkpoint.
        ValueError: ``resume`` with other datasets, model or recipe than the checkpoint's.
    """
    model_config = model_config or MiniConfig()
    config = config or MiniTrainConfig()
    run = checkpoint_dir(out)
    recipe = {
        "datasets": [str(Path(d.root).resolve()) for d in datasets],
        "episodes": [len(d) for d in datasets],
        "model": asdict(model_config),
        "train": asdict(config),
    }
    torch.manual_seed(config.seed)
    model = MiniVLMModel(model_config)
    sentences_of = SentenceCache()
    clips = CaptionedClips(datasets, model_config.frames, "train", config.holdout, config.seed)
    optimizer = torch.optim.AdamW(
        [p for p in model.parameters() if p.requires_grad],
        lr=config.lr,
        weight_decay=config.weight_decay,
    )
    settings = LoopSettings(
        config.steps,
        config.log_every,
        config.checkpoint_every,
        "train mini VLM",
        "mini_vlm",
        postfix=("loss", "temperature"),
    )
    loop = TrainingLoop(
        run,
        model,
        optimizer,
        settings,
        progress,
        lr_schedule=lambda step: _cosine_lr(config, step),
        extra_state=lambda: {"recipe": recipe, "sampler_rng": clips.rng.bit_generator.state},
    )
    if resume:
        state = loop.restore()
        _check_recipe(run, state["recipe"], recipe)
        clips.rng.bit_generator.state = state["sampler_rng"]
    else:
        loop.fresh()
    parameters = [p for p in model.parameters() if p.requires_grad]

    def forward(frames: torch.Tensor, captions: list[str]) -> torch.Tensor:
        video = model.embed_video(frames).float()
        text = model.embed_sentence(sentences_of(captions)).float()
        scale = model.log_inv_temperature.exp().clamp(max=MAX_LOGIT_SCALE)
        return contrastive_loss(video, text, clips.meanings, scale)

    def probe_step() -> None:  # a batch drawn without moving the sampler's stream
        state = clips.rng.bit_generator.state
        frames, captions = clips.sample(PROBE_BATCH, config.domains_per_batch)
        clips.rng.bit_generator.state = state
        forward(frames, captions).backward()
        optimizer.zero_grad(set_to_none=True)

    # bf16 autocast made these small convolutions 6-20x slower on one AMX CPU (measured):
    # the choice times this model's own step.
    choice = resolve_precision(config.precision, "cpu", probe_step, "mini VLM step")
    line = distributed.describe(choice.describe(), "cpu", str(config.batch_size))
    distributed.announce("train mini VLM", line)

    def step_fn(step: int) -> dict[str, torch.Tensor]:
        frames, captions = clips.sample(config.batch_size, config.domains_per_batch)
        with autocast(choice):
            loss = forward(frames, captions)
        scale = model.log_inv_temperature.exp().clamp(max=MAX_LOGIT_SCALE)
        gradient_step(loss, parameters, optimizer, config.grad_clip, "mini VLM", step)
        return {"loss": loss.detach(), "temperature": 1 / scale.detach()}

    loop.run(step_fn)
    domains = sorted({d.domain for d in datasets})
    extra = {"domains": ",".join(domains), "steps": str(config.steps)}
    path = save_mini(model.eval(), out, {**extra, **config.holdout.to_metadata()})
    shutil.rmtree(run / "checkpoint", ignore_errors=True)
    return path
