"""Fine-tune the mini VLM's text side on one domain's captions, leaving the rest as it was.

Why: the text projection of the shipped weights learned the words of the captions it was
trained on; a prompt worded otherwise ("upper left" where the captions said "top left")
can land on the wrong clips. Retraining the whole model needs every domain's datasets;
this tunes only what one domain's wording needs:

- the video tower is frozen, so every domain's clip embeddings stay exactly as they were
  (cached embeddings of other domains remain valid in meaning);
- the text projection is trained with the multi-positive InfoNCE of
  :mod:`founder_gym.vlm.train_mini` on the tuned domain's clips, with captions redrawn every
  step (:func:`~founder_gym.vlm.captions.caption_clip`, many paraphrases per meaning);
- an anchor term keeps the embeddings of every *other* domain's texts (their captions from
  states of their own datasets when given, the task table's prompts and the evaluation
  paraphrases) where the base model put them: ``anchor_weight * mean(1 - cos(new, old))``.

``founder-gym vlm tune-text DATASET... --out mini.safetensors`` runs it; the result records
its base and recipe in the safetensors metadata.
"""

from __future__ import annotations

import json
import logging
import shutil
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from founder_gym.common.training_loop import LoopSettings, TrainingLoop, gradient_step
from founder_gym.data.dataset import OfflineDataset
from founder_gym.tasks import TASKS
from founder_gym.vlm.base import weights_hash
from founder_gym.vlm.captions import caption_clip, caption_meaning
from founder_gym.vlm.holdout import Holdout
from founder_gym.vlm.mini import MiniVLMModel, load_mini_model, save_mini
from founder_gym.vlm.train_mini import (
    MAX_LOGIT_SCALE,
    CaptionedClips,
    SentenceCache,
    contrastive_loss,
)

log = logging.getLogger("founder_gym")
EMBED_CHUNK = 256


@dataclass(frozen=True)
class TextTuneConfig:
    """Recipe of a text-side fine-tune.

    Attributes:
        steps: gradient steps.
        batch_size: clips per step.
        lr: AdamW learning rate of the text projection.
        weight_decay: AdamW weight decay.
        anchor_weight: weight of the anchor term (other domains' texts kept in place).
        clips: clips of the tuned datasets embedded once by the frozen video tower.
        heldout_clips: held-out clips the accuracies before and after are measured on.
        anchor_captions: captions drawn from each anchor dataset (other domains).
        seed: seed of clip sampling and captions.
        log_every, checkpoint_every: steps between TensorBoard scalars / checkpoints.
    """

    steps: int = 1500
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-4
    anchor_weight: float = 10.0
    clips: int = 8192
    heldout_clips: int = 1024
    anchor_captions: int = 256
    seed: int = 0
    log_every: int = 25
    checkpoint_every: int = 500

    def __post_init__(self) -> None:
        for name in (
            "steps",
            "batch_size",
            "lr",
            "clips",
            "heldout_clips",
            "log_every",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"TextTuneConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.anchor_weight < 0 or self.checkpoint_every <= 0:
            raise ValueError(
                "TextTuneConfig.anchor_weight must be >= 0 and checkpoint_every > 0, got "
                f"{self.anchor_weight}, {self.checkpoint_every}"
            )


@dataclass
class EmbeddedClips:
    """Clips of the tuned datasets: frozen video embeddings ``(N, dim)``, the privileged
    states of their frames (``N`` arrays ``(F, D)``; ``D`` differs between domains) and
    their domain names."""

    video: torch.Tensor
    states: list[np.ndarray]
    domains: list[str]


def embed_clips(
    model: MiniVLMModel,
    datasets: Sequence[OfflineDataset],
    count: int,
    split: str,
    holdout: Holdout | int,
    rng: np.random.Generator,
) -> EmbeddedClips:
    """``count`` clips drawn uniformly over the episodes of ``split`` (``train`` /
    ``holdout``), embedded by the frozen video tower.

    Raises:
        ValueError: no episode of ``split`` is long enough for a clip.
    """
    frames = model.config.frames
    # The same split and length rule as the mini VLM's own training (raises when empty).
    sampler = CaptionedClips(datasets, frames, split, holdout, seed=0)
    pools = [(d, int(i)) for d, pool in enumerate(sampler.pools) for i in pool]
    picks = [pools[int(i)] for i in rng.integers(len(pools), size=count)]
    videos, states, domains = [], [], []
    cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
    batch: list[np.ndarray] = []

    def flush() -> None:
        if batch:
            with torch.no_grad():
                videos.append(model.embed_video(torch.from_numpy(np.stack(batch))))
            batch.clear()

    for d, episode in picks:
        if (d, episode) not in cache:
            data = datasets[d]
            cache[(d, episode)] = (data.images(episode), data.privileged(episode)["state"])
        images, state = cache[(d, episode)]
        start = int(rng.integers(0, len(images) + 1 - frames))
        batch.append(np.asarray(images[start : start + frames]))
        states.append(state[start : start + frames])
        domains.append(datasets[d].domain)
        if len(batch) == EMBED_CHUNK:
            flush()
    flush()
    return EmbeddedClips(torch.cat(videos), states, domains)


def anchor_texts(
    tuned: set[str],
    anchor_datasets: Sequence[OfflineDataset],
    per_dataset: int,
    frames: int,
    seed: int,
) -> list[str]:
    """Texts of the domains *not* tuned: the task table's prompts, the evaluation's
    paraphrases, and captions of clips of ``anchor_datasets`` (their own states)."""
    from founder_gym.vlm.evaluate import PARAPHRASES

    texts = [t.prompt for t in TASKS.values() if t.domain not in tuned]
    texts += [text for name, text in PARAPHRASES.items() if TASKS[name].domain not in tuned]
    rng = np.random.default_rng(seed)
    for data in anchor_datasets:
        if data.domain in tuned or not len(data):
            continue
        for _ in range(per_dataset):
            episode = int(rng.integers(len(data)))
            state = data.privileged(episode)["state"]
            start = int(rng.integers(0, max(1, len(state) - frames)))
            texts.append(caption_clip(data.domain, state[start : start + frames], rng))
    return list(dict.fromkeys(texts))


def retrieval_accuracy(
    model: MiniVLMModel, clips: EmbeddedClips, sentences: SentenceCache, seed: int
) -> float:
    """Share of held-out clips whose own caption meaning's text (a fresh paraphrase) ranks
    first among the texts of every meaning present: text-side zero-shot accuracy."""
    rng = np.random.default_rng(seed)
    meanings = [caption_meaning(d, s) for d, s in zip(clips.domains, clips.states, strict=True)]
    names = list(dict.fromkeys(meanings))
    # One fresh caption per meaning, drawn from a clip of that meaning.
    first = {m: i for i, m in reversed(list(enumerate(meanings)))}
    texts = [caption_clip(clips.domains[first[m]], clips.states[first[m]], rng) for m in names]
    with torch.no_grad():
        text = model.embed_sentence(sentences(texts))
    best = (clips.video @ text.T).argmax(1)
    truth = torch.tensor([names.index(m) for m in meanings])
    return float((best == truth).float().mean())


def tune_text(
    datasets: Sequence[OfflineDataset],
    out: str | Path,
    base: str | Path | None = None,
    config: TextTuneConfig | None = None,
    anchor_datasets: Sequence[OfflineDataset] = (),
    progress: bool = True,
    resume: bool = False,
) -> dict[str, float]:
    """Fine-tune the text projection of the mini VLM ``base`` (default: the shipped one)
    on the captioned clips of ``datasets`` and save the whole model to ``out``.

    Returns the held-out text-side accuracy before and after and the anchors' mean cosine
    to their base embeddings (also in ``out``'s metadata, ``text_tuned``). The resumable
    checkpoint and the TensorBoard logs are kept in ``out`` + ``.tune/`` (the checkpoint is
    removed once ``out`` is written).

    Raises:
        FileNotFoundError: no weights at ``base``.
        ValueError: no dataset, or datasets without a captioner.
    """
    from founder_gym.vlm.mini import SHIPPED_WEIGHTS

    config = config or TextTuneConfig()
    if not datasets:
        raise ValueError("tune_text needs at least one dataset of the domain to tune")
    base = Path(base) if base is not None else SHIPPED_WEIGHTS
    out = Path(out)
    model, metadata = load_mini_model(base)
    original, _ = load_mini_model(base)
    for p in model.parameters():
        p.requires_grad_(False)
    for p in model.text_proj.parameters():
        p.requires_grad_(True)
    tuned = {d.domain for d in datasets}
    sentences = SentenceCache()
    rng = np.random.default_rng(config.seed)
    holdout = Holdout.of_weights(metadata)  # the base's split: its held-out clips stay unseen
    train = embed_clips(model, datasets, config.clips, "train", holdout, rng)
    held = embed_clips(model, datasets, config.heldout_clips, "holdout", holdout, rng)
    frames = model.config.frames
    anchors = anchor_texts(tuned, anchor_datasets, config.anchor_captions, frames, config.seed)
    anchor_sentences = sentences(anchors)
    with torch.no_grad():
        anchor_targets = original.embed_sentence(anchor_sentences)
    before = retrieval_accuracy(model, held, sentences, config.seed)
    scale = model.log_inv_temperature.detach().exp().clamp(max=MAX_LOGIT_SCALE)
    parameters = list(model.text_proj.parameters())
    optimizer = torch.optim.AdamW(parameters, lr=config.lr, weight_decay=config.weight_decay)
    settings = LoopSettings(
        config.steps,
        config.log_every,
        config.checkpoint_every,
        "tune mini VLM text",
        "tune_text",
        postfix=("loss", "anchor"),
    )
    run = out.with_name(out.name + ".tune")
    loop = TrainingLoop(
        run, model.text_proj, optimizer, settings, progress,
        extra_state=lambda: {"recipe": asdict(config), "rng": rng.bit_generator.state},
    )  # fmt: skip
    if resume:
        state = loop.restore()
        if state["recipe"] != asdict(config):
            raise ValueError(f"{run} was tuned with {state['recipe']}, not {asdict(config)}")
        rng.bit_generator.state = state["rng"]
    else:
        loop.fresh()

    def step_fn(step: int) -> dict[str, torch.Tensor]:
        rows = rng.integers(len(train.video), size=config.batch_size)
        captions = [caption_clip(train.domains[i], train.states[i], rng) for i in rows]
        meanings = [caption_meaning(train.domains[i], train.states[i]) for i in rows]
        text = model.embed_sentence(sentences(captions))
        loss = contrastive_loss(train.video[torch.from_numpy(rows)], text, meanings, scale)
        drift = 1 - (model.embed_sentence(anchor_sentences) * anchor_targets).sum(-1).mean()
        total = loss + config.anchor_weight * drift
        gradient_step(total, parameters, optimizer, None, "mini VLM text", step)
        return {"loss": loss.detach(), "anchor": drift.detach()}

    loop.run(step_fn)
    model.eval()
    with torch.no_grad():
        kept = float((model.embed_sentence(anchor_sentences) * anchor_targets).sum(-1).mean())
    result = {
        "heldout_text_accuracy_before": before,
        "heldout_text_accuracy_after": retrieval_accuracy(model, held, sentences, config.seed),
        "anchor_cosine_to_base": kept,
        "anchors": len(anchors),
        "train_clips": len(train.video),
        "heldout_clips": len(held.video),
    }
    extra = {k: v for k, v in metadata.items() if k != "config"}
    extra["text_tuned"] = json.dumps(
        {
            "domains": sorted(tuned),
            "recipe": asdict(config),
            "base": f"mini-{weights_hash([base])}",
            **result,
        }
    )
    save_mini(model, out, extra)
    shutil.rmtree(run / "checkpoint", ignore_errors=True)
    log.info("tuned the mini VLM's text side on %s: %s", sorted(tuned), result)
    return result
