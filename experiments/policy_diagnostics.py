"""Why a FOUNDER policy fails a task: its own reward in imagination and along real rollouts.

Two measurements, each printed as one JSON line:

- ``imagine``: for behaviour folders of one run, the mean ``-D(z_t, z_g)`` of deterministic
  imagined rollouts (``--horizons`` steps) from two sets of start states: the first rows of
  the dataset's episodes (env resets) and uniform rows (the training starts). Policies that
  succeed and fail in the env alike score near the same here when imagination cannot tell
  them apart (so choosing among seeds by imagined return would not help).
- ``rollout``: for a saved agent, real episodes of the task: the ground-truth return, the
  posterior's ``-D`` to the agent's goal (first 64 steps, all, last 100), the same reward of
  an open-loop imagination of the episode's own actions from its first state, and how much
  the actions vary over the episode (a policy stuck in one pose acts the same throughout).

Usage::

    python experiments/policy_diagnostics.py imagine --run runs/founder/cheetah-small \
        --behavior runs/founder/cheetah-small/behavior/temporal_distance-standing-*-seed0
    python experiments/policy_diagnostics.py rollout --agent runs/demo/agents/founder-cheetah-stand \
        --run runs/demo/founder --task cheetah-stand
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import founder_gym  # noqa: F401  (registers the envs)
from founder_gym.agents import Founder
from founder_gym.behavior.learner import start_states
from founder_gym.behavior.train import load_behavior
from founder_gym.grounding.train import load_distance, load_states
from founder_gym.tasks import get_task
from founder_gym.worldmodel.checkpoint import load_world_model, with_dataset_actions
from founder_gym.worldmodel.rssm import State

OPEN_LOOP = 64  # imagined steps of the open-loop check, and the "first" window of a rollout
LAST = 100  # the "last" window of a rollout


def imagine(run: Path, folders: list[str], horizons: list[int], starts: int) -> None:
    states, dataset, _ = load_states(run / "wm")
    wm = with_dataset_actions(load_world_model(run / "wm"), dataset)
    distance = load_distance(run / "wm").eval()
    uniform = torch.randint(0, len(states), (starts,), generator=torch.Generator().manual_seed(0))
    sets = {"reset": torch.from_numpy(states.starts[:starts]), "uniform": uniform}
    for folder in folders:
        learner, _, goals = load_behavior(folder, states.feat_size, wm.actions.dim)
        out: dict[str, float | str] = {"behavior": Path(folder).name}
        for name, rows in sets.items():
            goal = goals["goal"].float().expand(len(rows), -1)
            part = learner.actor.goal_part(goal)
            for horizon in horizons:
                gen = torch.Generator().manual_seed(1)
                state = start_states(states.deter[rows], states.probs[rows], gen)
                rewards = []
                for _ in range(horizon):
                    action, _, _ = learner.actor.act_split(state.feat, part, deterministic=True)
                    state = wm.rssm.img_step(state, action)
                    rewards.append(-distance(state.feat[:, None], goal[:, None])[:, 0])
                out[f"{name}_H{horizon}"] = round(float(torch.stack(rewards, 1).mean()), 3)
        print(json.dumps(out), flush=True)


def rollout(agent_dir: str, run: Path, task_name: str, episodes: int) -> None:
    agent = Founder.load(agent_dir)
    distance = load_distance(run / "wm").eval()
    goal = agent.parts.goal.float().reshape(1, -1)
    wm = agent.parts.wm
    deter = wm.config.deter
    env = gym.make(get_task(task_name).env_id)
    for episode in range(episodes):
        obs, _ = env.reset(seed=episode)
        state, first, done = None, True, False
        feats, actions, rewards = [], [], []
        while not done:
            action, state = agent.predict(obs, state, np.array([first]), deterministic=True)
            feats.append(np.concatenate([state[0][0], state[1][0]]))
            actions.append(state[2][0])
            obs, reward, terminated, truncated, _ = env.step(action)
            rewards.append(reward)
            first, done = False, terminated or truncated
        feat = torch.tensor(np.array(feats))
        real = -distance(feat[None], goal[:, None])[0]
        acts = torch.tensor(np.array(actions))
        zeros = torch.zeros(1, wm.config.stoch, wm.config.classes)
        imagined = State(feat[:1, :deter], feat[:1, deter:], zeros)
        dreamt = []
        for t in range(1, min(OPEN_LOOP, len(acts))):
            imagined = wm.rssm.img_step(imagined, acts[t - 1 : t])
            dreamt.append(imagined.feat)
        dream = -distance(torch.cat(dreamt)[None], goal[:, None])[0]
        record = {
            "agent": agent_dir,
            "episode": episode,
            "return": round(float(np.sum(rewards)), 1),
            "real_negD_first": round(float(real[1:OPEN_LOOP].mean()), 3),
            "real_negD_all": round(float(real.mean()), 3),
            "real_negD_last": round(float(real[-LAST:].mean()), 3),
            "open_loop_negD_first": round(float(dream.mean()), 3),
            "action_std_over_episode": round(float(acts.std(0).mean()), 3),
        }
        print(json.dumps(record), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("imagine")
    p.add_argument("--run", required=True, type=Path, help="the FOUNDER run (holds wm/)")
    p.add_argument("--behavior", nargs="+", required=True, help="behaviour folders of it")
    p.add_argument("--horizons", nargs="+", type=int, default=[16, 64])
    p.add_argument("--starts", type=int, default=256)
    q = sub.add_parser("rollout")
    q.add_argument("--agent", required=True, help="a saved FOUNDER agent")
    q.add_argument("--run", required=True, type=Path, help="the run its distance is in")
    q.add_argument("--task", required=True)
    q.add_argument("--episodes", type=int, default=2)
    args = parser.parse_args()
    torch.set_grad_enabled(False)
    if args.what == "imagine":
        imagine(args.run, args.behavior, args.horizons, args.starts)
    else:
        rollout(args.agent, args.run, args.task, args.episodes)


if __name__ == "__main__":
    main()
