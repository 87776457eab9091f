"""How an expert moves: torso height, uprightness and forward speed over its episodes.

A task's score says how much reward an expert earns, not how it earns it. This prints the
body's mean posture and speed (after the first ``--skip`` steps, the fall from the reset),
physics only, so that a hunched run and an upright one, or a walk and a run at the same
speed, are told apart. Used for issue 15's stickman and quadruped experts:

    python experiments/expert_gait.py stickman-run                       # the shipped final
    python experiments/expert_gait.py quadruped-run --expert RUN/snapshots/FILE.safetensors
    python experiments/expert_gait.py stickman-stand --stage middle --episodes 5 --json OUT

Height is the torso's centre above the floor (walker, stickman; the quadruped and the
cheetah report none), upright the cosine of the torso's tilt from vertical (1 upright; for
the cheetah, whose stand is on one end, the share of steps on its back foot with the front
foot high, by the captions' thresholds), speed the forward velocity in m/s the task's
reward reads.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import founder_gym.registry  # noqa: F401  (registers the ids)
from founder_gym.experts.load import load_expert
from founder_gym.tasks import get_task, normalized_score
from founder_gym.vlm.captions import cheetah_stands

DOMAINS = ("cheetah", "walker", "stickman", "quadruped")


def _measure(physics, domain: str) -> tuple[float, float, float]:
    """(height or nan, upright, forward speed) of one physics state."""
    if domain == "cheetah":
        feet = physics.named.data.xpos[["bfoot", "ffoot"], "z"]
        on_back, _ = cheetah_stands(np.asarray(feet))
        return float("nan"), float(on_back), float(physics.speed())
    if domain == "quadruped":
        return float("nan"), float(physics.torso_upright()), float(physics.torso_velocity()[0])
    return (
        float(physics.torso_height()),
        float(physics.torso_upright()),
        float(physics.horizontal_velocity()),
    )


def gait(task: str, expert, episodes: int, seed: int, skip: int) -> list[dict]:
    """One row per episode: return, normalized score, mean height, upright and speed, and
    the speed's 10% and 90% quantiles."""
    spec = get_task(task)
    if spec.domain not in DOMAINS:
        raise ValueError(f"{task}: gait is measured for {DOMAINS}, not {spec.domain!r}")
    env = gym.make(spec.env_id, pixels=False)
    rows = []
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=seed + episode)
            expert.reset(env, seed + episode)
            total, samples, done = 0.0, [], False
            while not done:
                obs, reward, terminated, truncated, _ = env.step(expert.act(env, obs))
                total += reward
                samples.append(_measure(env.unwrapped.physics, spec.domain))
                done = terminated or truncated
            height, upright, speed = np.asarray(samples[skip:]).T
            rows.append(
                {
                    "episode": episode,
                    "return": round(total, 1),
                    "normalized": round(normalized_score(task, total), 3),
                    "height": None if np.isnan(height).all() else round(float(height.mean()), 3),
                    "upright": round(float(upright.mean()), 3),
                    "speed": round(float(speed.mean()), 3),
                    "speed_q10": round(float(np.quantile(speed, 0.1)), 3),
                    "speed_q90": round(float(np.quantile(speed, 0.9)), 3),
                }
            )
    finally:
        env.close()
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("task")
    parser.add_argument("--expert", help="an expert .safetensors file (default: shipped)")
    parser.add_argument("--stage", default="final", help="shipped stage: early, middle, final")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--skip", type=int, default=50, help="agent steps left out at the start")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    args = parser.parse_args()
    expert = load_expert(args.task, args.stage, path=args.expert)
    rows = gait(args.task, expert, args.episodes, args.seed, args.skip)
    source = args.expert or f"shipped {args.stage}"
    for r in rows:
        print(
            f"{args.task} ({source}) episode {r['episode']}: normalized {r['normalized']:.2f}, "
            f"height {r['height']}, upright {r['upright']:.2f}, speed {r['speed']:.2f} m/s "
            f"(q10 {r['speed_q10']:.2f}, q90 {r['speed_q90']:.2f})"
        )
    if args.json:
        payload = {"task": args.task, "expert": source, "skip": args.skip, "episodes": rows}
        args.json.write_text(json.dumps(payload, indent=1))


if __name__ == "__main__":
    main()
