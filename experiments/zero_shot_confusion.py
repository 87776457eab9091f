"""Where the zero-shot classification of ``founder-gym vlm eval`` sends each task's expert
clips: a confusion table (true task x prompt chosen) and, per cell, the most common caption
meanings of its clips (the captions generated from the clips' privileged states), so a
miss can be read as "the clips look like the other task" or "the VLM confuses them".

Usage::

    python experiments/zero_shot_confusion.py runs/datasets/cpu-small-stickman-v0 \
        --model runs/vlm/mini.safetensors [--json OUT]
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

import numpy as np

from founder_gym.data.dataset import OfflineDataset
from founder_gym.tasks import tasks_of_domain
from founder_gym.vlm.captions import caption_meaning
from founder_gym.vlm.evaluate import MIN_REWARD_SHARE, expert_windows, model_holdout
from founder_gym.vlm.mini import MiniVLM

STATE_KEY = "state"
TOP_MEANINGS = 3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("dataset")
    parser.add_argument("--model", required=True, help="mini VLM weights")
    parser.add_argument("--per-task", type=int, default=32)
    parser.add_argument(
        "--min-share",
        type=float,
        default=MIN_REWARD_SHARE,
        help="only clips earning this share of the task's best clip's reward (vlm eval's)",
    )
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    data = OfflineDataset(args.dataset)
    vlm = MiniVLM(weights=args.model)
    tasks = tasks_of_domain(data.domain)
    names = [t.name for t in tasks]
    prompts = vlm.embed_text([t.prompt for t in tasks])
    windows = expert_windows(
        data,
        vlm.frames_per_clip,
        args.per_task,
        np.random.default_rng(0),
        model_holdout(vlm),
        args.min_share,
    )
    table: dict[str, dict[str, dict]] = {}
    for task, chosen in windows.items():
        frames = np.stack(
            [np.asarray(data.images(e)[t : t + vlm.frames_per_clip]) for e, t in chosen]
        )
        picks = (vlm.embed_video(frames) @ prompts.T).argmax(1).tolist()
        cells: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
        for (e, t), pick in zip(chosen, picks, strict=True):
            states = np.asarray(data.privileged(e)[STATE_KEY][t : t + vlm.frames_per_clip])
            cells[names[pick]][caption_meaning(data.domain, states)] += 1
        table[task] = {
            prompt: {"clips": sum(c.values()), "meanings": c.most_common(TOP_MEANINGS)}
            for prompt, c in cells.items()
        }
    for task, row in table.items():
        total = sum(cell["clips"] for cell in row.values())
        print(f"{task} ({total} clips)")
        for prompt, cell in sorted(row.items(), key=lambda kv: -kv[1]["clips"]):
            meanings = "; ".join(f"{m} x{n}" for m, n in cell["meanings"])
            print(f"  -> {prompt}: {cell['clips']}  [{meanings}]")
    if args.json:
        args.json.write_text(json.dumps({"model": vlm.identity, "table": table}, indent=1))


if __name__ == "__main__":
    main()
