"""How fast each expert part of a dataset moves, clip by clip, and what its captions call it.

The mini VLM tells gaits apart only as its captions do (:mod:`founder_gym.vlm.captions`: the
Froude number of the clip's mean forward speed). This prints, per expert part (task and
checkpoint stage), the 10/50/90% quantiles and the maximum of the 8-step clips' mean forward
speed and the most common motion words of their captions, so that "the runner's clips are
captioned as brisk walking" is a measurement. Used for issue 15 (twenty-first session):

    python experiments/clip_speeds.py runs/datasets/cpu-small-stickman-v0 [--json OUT]
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

import numpy as np

from founder_gym.data.dataset import OfflineDataset
from founder_gym.vlm.captions import SPEED_COLUMN, caption_meaning, forward_speed

FRAMES = 8
SKIP = 50  # agent steps left out at the start of an episode (the fall from the reset)
TOP = 4


def clip_speeds(data: OfflineDataset) -> dict[str, dict]:
    """Per expert part ``task/stage``: clip count, speed quantiles and motion words."""
    if data.domain not in SPEED_COLUMN:
        raise ValueError(f"{data.root}: speeds are read for {sorted(SPEED_COLUMN)}")
    speeds: dict[str, list[float]] = collections.defaultdict(list)
    words: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for i in range(len(data)):
        source = data.source(i)
        if source.get("policy") != "expert":
            continue
        part = f"{source['task']}/{source.get('stage', '')}"
        state = np.asarray(data.privileged(i)["state"])
        for start in range(SKIP, len(state) - FRAMES, FRAMES):
            clip = state[start : start + FRAMES]
            speeds[part].append(forward_speed(data.domain, clip))
            words[part][caption_meaning(data.domain, clip).split(", ")[-1]] += 1
    out = {}
    for part in sorted(speeds):
        v = np.asarray(speeds[part])
        q10, q50, q90 = np.quantile(v, [0.1, 0.5, 0.9])
        out[part] = {
            "clips": len(v),
            "speed_q10": round(float(q10), 2),
            "speed_median": round(float(q50), 2),
            "speed_q90": round(float(q90), 2),
            "speed_max": round(float(v.max()), 2),
            "motion": dict(words[part].most_common(TOP)),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("dataset")
    parser.add_argument("--json", type=Path, help="also write the table here")
    args = parser.parse_args()
    table = clip_speeds(OfflineDataset(args.dataset))
    for part, row in table.items():
        print(
            f"{part}: {row['clips']} clips, speed q10 {row['speed_q10']:.2f} median "
            f"{row['speed_median']:.2f} q90 {row['speed_q90']:.2f} max {row['speed_max']:.2f} "
            f"m/s; {row['motion']}"
        )
    if args.json:
        args.json.write_text(json.dumps({"dataset": args.dataset, "parts": table}, indent=1))


if __name__ == "__main__":
    main()
