"""How well two mini VLMs' prompt-probability rewards (MineCLIP-IQL's, the IQL baseline's
logit scale) rank reach clips: per reach task, the mean reward, the share of clips with a
reward, and the Spearman correlation with the task's ground-truth reward. Usage::

    python experiments/reach_prompt_reward.py runs/datasets/reach-captions-v0 \
        --model C=founder_gym/vlm/weights/mini.safetensors --model H=runs/vlm/mini-h.safetensors
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from scipy.stats import spearmanr

from founder_gym.baselines.iql import IQLConfig
from founder_gym.baselines.prompt_reward import default_negatives, prompt_probability_reward
from founder_gym.data.dataset import OfflineDataset
from founder_gym.tasks import get_task
from founder_gym.vlm.mini import MiniVLM

TASKS = ("reach-top-left", "reach-bottom-right")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("dataset")
    parser.add_argument("--model", action="append", required=True, help="NAME=weights")
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--stride", type=int, default=4, help="steps between clip starts")
    args = parser.parse_args()
    data = OfflineDataset(args.dataset)
    episodes = np.random.default_rng(0).choice(len(data), args.episodes, replace=False)
    scale = IQLConfig().logit_scale
    for item in args.model:
        name, _, weights = item.partition("=")
        vlm = MiniVLM(weights=weights)
        frames = vlm.frames_per_clip
        for task in TASKS:
            prompt = get_task(task).prompt
            p = torch.as_tensor(vlm.embed_text([prompt]))
            n = torch.as_tensor(vlm.embed_text(default_negatives("reach", prompt)))
            rewards, truth = [], []
            for e in episodes:
                images = np.asarray(data.images(e))
                task_reward = np.asarray(data.privileged(e)[f"reward/{task}"])
                starts = np.arange(0, len(images) - frames, args.stride)
                clips = np.stack([images[t : t + frames] for t in starts])
                r = prompt_probability_reward(torch.as_tensor(vlm.embed_video(clips)), p, n, scale)
                rewards += r.tolist()
                truth += [task_reward[t : t + frames].mean() for t in starts]
            rewards_a, truth_a = np.array(rewards), np.array(truth)
            rho = spearmanr(rewards_a, truth_a)[0]
            print(
                f"{name} {task} mean reward {rewards_a.mean():.3f} share>0 "
                f"{(rewards_a > 0).mean():.2f} spearman(reward, task reward) {rho:.3f}"
            )


if __name__ == "__main__":
    main()
