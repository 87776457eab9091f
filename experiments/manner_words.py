"""How much a prompt's manner words move a mini VLM's zero-shot choice.

The paper's locomotion prompts carry words that name no motion ("run fast *clean* like a
human"). This classifies each task's held-out expert clips (those ``vlm eval`` scores)
against the domain's prompts in three wordings: the paper's, each prompt with one word of
manner appended (``--word``, by default words the captions never use), and the paper's with
its manner words taken out. A text tower that ignores manner gives the three the same
accuracy.

Usage::

    python experiments/manner_words.py runs/datasets/cpu-small-walker-v0 \
        --model H=runs/vlm/mini-h.safetensors --model I=runs/vlm/mini-i.safetensors
"""

from __future__ import annotations

import argparse
import re

import numpy as np

from founder_gym.data.dataset import OfflineDataset
from founder_gym.tasks import tasks_of_domain
from founder_gym.vlm.captions import MANNER_WORDS
from founder_gym.vlm.evaluate import MIN_REWARD_SHARE, expert_clips, model_holdout
from founder_gym.vlm.mini import MiniVLM

# Manner words the captions never carry: robustness to them is learned, not memorised.
HELD_OUT_WORDS = ("beautifully", "expertly", "elegantly", "precisely", "with style")
# Words of the paper's prompts that name no motion, taken out in the "stripped" wording.
PROMPT_MANNER = ("clean",)


def accuracy(vlm: MiniVLM, clips: dict[str, np.ndarray], names: list[str], prompts: list[str]):
    """Share of all clips, and per task, whose nearest prompt is their task's."""
    text = vlm.embed_text(prompts)
    hits, per_task = 0, {}
    total = 0
    for task, frames in clips.items():
        right = (vlm.embed_video(frames) @ text.T).argmax(1) == names.index(task)
        per_task[task] = float(right.float().mean())
        hits += int(right.sum())
        total += len(frames)
    return hits / total, per_task


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("dataset")
    parser.add_argument("--model", action="append", required=True, help="NAME=weights")
    parser.add_argument("--word", action="append", help="manner words to append")
    parser.add_argument("--per-task", type=int, default=32)
    args = parser.parse_args()
    data = OfflineDataset(args.dataset)
    tasks = tasks_of_domain(data.domain)
    names = [t.name for t in tasks]
    paper = [t.prompt for t in tasks]
    stripped = [re.sub(rf"\s*\b({'|'.join(PROMPT_MANNER)})\b", "", p).strip() or p for p in paper]
    words = args.word or list(HELD_OUT_WORDS)
    seen = sorted(set(words) & set(MANNER_WORDS))
    print(
        f"{data.domain}; appended words {words}" + (f" (in the captions: {seen})" if seen else "")
    )
    for spec in args.model:
        name, _, weights = spec.partition("=")
        if not weights:
            raise SystemExit(f"--model takes NAME=weights, got {spec!r}")
        vlm = MiniVLM(weights=weights)
        clips = expert_clips(
            data,
            vlm.frames_per_clip,
            args.per_task,
            np.random.default_rng(0),
            model_holdout(vlm),
            MIN_REWARD_SHARE,
        )
        base, per_task = accuracy(vlm, clips, names, paper)
        strip, _ = accuracy(vlm, clips, names, stripped)
        added = [accuracy(vlm, clips, names, [f"{p} {w}" for p in paper])[0] for w in words]
        tasks_text = ", ".join(f"{t} {a:.2f}" for t, a in per_task.items())
        print(
            f"{name} ({vlm.identity}): paper {base:.2f} [{tasks_text}]; stripped {strip:.2f}; "
            f"appended mean {np.mean(added):.2f} (min {min(added):.2f}, max {max(added):.2f})"
        )


if __name__ == "__main__":
    main()
