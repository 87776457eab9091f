"""How the cheetah-stand expert stands: the share of its steps on the back foot (the other
foot high: a stand like a human's) and on the front foot (a handstand), over 5 episodes.
Both score 1 with the task's reward.

Usage::

    python experiments/stand_pose.py [STAGE] [--folder DIR]   # STAGE: final (default), ...
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

import founder_gym.registry  # noqa: F401  (registers the envs)
from founder_gym.experts.load import load_expert
from founder_gym.tasks import get_task
from founder_gym.vlm.captions import cheetah_feet_heights, cheetah_stands

EPISODES = 5


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("stage", nargs="?", default="final")
    parser.add_argument("--folder", help="experts folder (default: the shipped ones)")
    args = parser.parse_args()
    expert = load_expert("cheetah-stand", args.stage, folder=args.folder)
    env = gym.make(get_task("cheetah-stand").env_id, pixels=False)
    back = hand = steps = 0
    for episode in range(EPISODES):
        obs, _ = env.reset(seed=episode)
        expert.reset(env, episode)
        states, done = [], False
        while not done:
            obs, _, terminated, truncated, _ = env.step(expert.act(env, obs))
            states.append(obs["state"])
            done = terminated or truncated
        on_back, on_front = cheetah_stands(cheetah_feet_heights(np.stack(states)))
        back, hand, steps = back + on_back.sum(), hand + on_front.sum(), steps + len(states)
    record = {
        "expert": f"cheetah-stand-{args.stage}",
        "folder": args.folder,
        "episodes": EPISODES,
        "steps": steps,
        "back_foot_stand_share": round(float(back / steps), 3),
        "handstand_share": round(float(hand / steps), 3),
    }
    print(json.dumps(record))


if __name__ == "__main__":
    main()
