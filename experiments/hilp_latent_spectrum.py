"""Why the tiny HILP's prompted policy misses on some seeds: the spectrum of the features its
task latent is regressed on, and the policy's final distance by ridge.

For one pretraining folder of `experiments/hilp_tiny_stability.py` (the toy reach task, the
hidden bottom-right prompt of `tests/test_hilp.py`), prints the eigenvalues of the features'
second moment ``phi^T phi / N`` and, for each ridge (a share of the largest eigenvalue, as
``HILPConfig.inference_ridge``), one JSON line: the fit's R^2, the share of the latent on the
directions whose eigenvalue is under 1% of the largest, and the final distance of the
latent's policy over random's (the test asks < 0.7).

Usage::

    PYTHONPATH=. OMP_NUM_THREADS=1 FOUNDER_GYM_PRECISION=fp32 \
        python experiments/hilp_latent_spectrum.py --folder /tmp/hd/pre-tiny-seed1 \
        --seed 1 --steps 2400 --ridges 0 0.01 0.1 1
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import torch

from founder_gym.baselines.hilp import ENCODE_CHUNK, HILP, ridge_solution
from founder_gym.baselines.hilp_nets import PRESETS, to_sphere
from founder_gym.baselines.hilp_pretrain import reward_features
from founder_gym.baselines.hilp_sampler import TransitionSampler
from founder_gym.baselines.td3 import vlm_rewards
from founder_gym.data.dataset import OfflineDataset
from founder_gym.vlm import load_vlm
from tests.reach_rollouts import final_distance
from tests.test_hilp import EPISODES, HIDDEN, STEPS

ROLLOUT_SEED = 3  # the test's env seed
NARROW = 0.01  # an eigenvalue under this share of the largest is a narrow direction


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--folder", type=Path, required=True, help="a pretraining folder")
    parser.add_argument("--dataset", type=Path, default=None, help="default: FOLDER/../reach-v0")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=PRESETS["tiny"].steps)
    parser.add_argument("--ridges", type=float, nargs="+", default=[0.0, 0.01, 0.1, 1.0])
    args = parser.parse_args()
    torch.set_num_threads(1)
    data = OfflineDataset(args.dataset or args.folder.parent / "reach-v0")
    config = replace(PRESETS["tiny"], seed=args.seed, steps=args.steps)
    agent = HILP(
        "reach", vlm=load_vlm("mini"), config=config, pretrain_dir=args.folder, progress=False
    )
    agent.learn(data, HIDDEN[1])
    rewards = vlm_rewards(data.root, agent.vlm.identity, agent._embed_prompt(HIDDEN[1]))
    sampler = TransitionSampler(data, config.frames, config.discount, 0.0, seed=config.seed)
    episodes, steps = sampler.locate(config.inference_samples)
    features = []
    with torch.no_grad():
        for i in range(0, len(episodes), ENCODE_CHUNK):
            e, t = episodes[i : i + ENCODE_CHUNK], steps[i : i + ENCODE_CHUNK]
            h = agent.nets.hilbert.encode(sampler.stacks(e, t))
            h_next = agent.nets.hilbert.encode(sampler.stacks(e, t + 1))
            features.append(reward_features(agent.nets, h, h_next, config.feature_type))
    phi = torch.cat(features).double()
    r = torch.tensor([rewards[int(a)][int(b) + 1] for a, b in zip(episodes, steps, strict=True)])
    r = r.double()
    values, vectors = torch.linalg.eigh(phi.T @ phi / len(phi))
    narrow = vectors[:, values < NARROW * values[-1]]
    print(
        json.dumps({"folder": str(args.folder), "eigenvalues": values.round(decimals=4).tolist()})
    )
    random = final_distance(None, HIDDEN[0], EPISODES, STEPS, seed=ROLLOUT_SEED)
    for ridge in args.ridges:
        z = ridge_solution(phi, r, ridge)
        r2 = 1.0 - (r - phi @ z).pow(2).mean() / r.var()
        agent.z = to_sphere(z.float())
        final = final_distance(agent, HIDDEN[0], EPISODES, STEPS, seed=ROLLOUT_SEED)
        row = {"ridge": ridge, "r2": round(float(r2), 3)}
        row["narrow_share"] = round(float((narrow.T @ z).pow(2).sum() / z.pow(2).sum()), 3)
        row["ratio"] = round(final / random, 3)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
