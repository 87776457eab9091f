"""What cheetah-stand's prompt is grounded to, against what the dataset's stand shows.

Writes a picture (top row: the world model's decoding of ``Q(e)`` for each prompt; bottom
row: dataset frames of the stand expert's pose and of the back-foot stand, where the dataset
has one) and a JSON of the dataset's stand poses: the share of rows whose back foot, or
front foot, is the high one with the other on the floor (the captions' thresholds,
``vlm.captions.cheetah_stands``).

Usage::

    python experiments/stand_grounding.py --agent runs/demo/agents/founder-universal \
        --dataset runs/demo/datasets/demo-cheetah-v0 --out results/issue19/stand_grounding
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from founder_gym.agents import Founder
from founder_gym.data.dataset import OfflineDataset
from founder_gym.tasks import get_task
from founder_gym.vlm.captions import cheetah_feet_heights, cheetah_stands
from founder_gym.vlm.evaluate import PARAPHRASES
from founder_gym.worldmodel.rssm import State

TILE = 128  # pixels per picture tile


def decode(agent: Founder, goal: torch.Tensor) -> np.ndarray:
    """uint8 ``(S, S, 3)`` decoding of one goal feature ``(1, F)``."""
    wm = agent.parts.wm
    d, c = wm.config.deter, wm.config
    state = State(goal[:, :d], goal[:, d:], torch.zeros(1, c.stoch, c.classes))
    image = wm.decode(state)
    image = image.reshape(-1, *image.shape[-3:])[0].numpy() + 0.5
    return (np.clip(image, 0, 1) * 255).astype(np.uint8)


def stand_rows(data: OfflineDataset) -> tuple[dict[str, float], dict[str, tuple[int, int]]]:
    """Shares of rows on one foot (back low / front low), and one (episode, step) of each."""
    examples: dict[str, tuple[int, int]] = {}
    counts, total = {"back_stand": 0, "handstand": 0}, 0
    for episode in range(len(data)):
        feet = cheetah_feet_heights(data.privileged(episode)["state"])
        poses = dict(zip(("back_stand", "handstand"), cheetah_stands(feet), strict=True))
        for name, rows in poses.items():
            counts[name] += int(rows.sum())
            where = np.flatnonzero(rows)
            if len(where) and name not in examples:
                examples[name] = (episode, int(where[len(where) // 2]))
        total += len(feet)
    shares = {name: round(n / total, 4) for name, n in counts.items()}
    return {**shares, "rows": total}, examples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--agent", required=True, help="a saved FOUNDER agent (universal or not)")
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--out", required=True, help="path stem: writes .png and .json")
    args = parser.parse_args()
    torch.set_grad_enabled(False)
    agent = Founder.load(args.agent)
    prompts = [
        get_task("cheetah-stand").prompt,
        PARAPHRASES["cheetah-stand"],
        get_task("cheetah-run").prompt,
    ]
    top = [decode(agent, agent.ground(p).float().reshape(1, -1)) for p in prompts]
    data = OfflineDataset(args.dataset)
    shares, examples = stand_rows(data)
    bottom = [data.images(e)[s] for e, s in examples.values()]
    size = top[0].shape[0]
    blank = np.zeros((size, size, 3), np.uint8)
    bottom = [np.asarray(Image.fromarray(b).resize((size, size))) for b in bottom]
    bottom += [blank] * (len(top) - len(bottom))
    grid = np.concatenate([np.concatenate(top, 1), np.concatenate(bottom[: len(top)], 1)], 0)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    picture = Image.fromarray(grid).resize((TILE * len(top), 2 * TILE), Image.NEAREST)
    picture.save(out.with_suffix(".png"))
    record = {
        "agent": args.agent,
        "dataset": args.dataset,
        "top_row_prompts": prompts,
        "bottom_row_frames": {name: list(where) for name, where in examples.items()},
        "dataset_poses": shares,
    }
    out.with_suffix(".json").write_text(json.dumps(record, indent=2))
    print(json.dumps(record))


if __name__ == "__main__":
    main()
