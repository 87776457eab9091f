"""Can FOUNDER's behaviour learning reach a goal the grounding cannot have missed? The
prompt is an 8-frame clip of the dataset's best episode for the task (by its privileged
return), so the goal is ``Q(clip)`` of a real clip, with no text and no aligner; the policy
is learnt on a demo run's pretraining with the demo's budgets and scored with the task's
ground-truth reward. A low score here puts a FOUNDER miss on the world model, distance or
behaviour learning, not on the prompt's grounding.

Usage (after ``make demo``, or ``experiments/demo_task_check.py``)::

    python experiments/video_goal_check.py --demo runs/demo --work runs/video-check \
        --task cheetah-stand --out results/.../video_goal.json
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from founder_gym.agents import Founder
from founder_gym.agents.kinds import load_agent
from founder_gym.data.dataset import OfflineDataset
from founder_gym.demo import DemoConfig
from founder_gym.eval.evaluate import evaluate
from founder_gym.tasks import get_task

CLIP_FRAMES = 8


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--demo", required=True, help="a demo folder (founder/, datasets/)")
    parser.add_argument("--work", required=True, help="where the copied run and agent go")
    parser.add_argument("--task", default="cheetah-stand")
    parser.add_argument("--start", type=int, default=250, help="the clip's first step")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", required=True, help="JSON record")
    args = parser.parse_args()
    demo, work = Path(args.demo), Path(args.work)
    task = get_task(args.task)
    config = DemoConfig(out_dir=work, domain=task.domain, seed=args.seed)
    if not (work / "founder").exists():  # the demo's pretraining, without its policies
        skip = shutil.ignore_patterns("behavior", "universal", "report*")
        shutil.copytree(demo / "founder", work / "founder", ignore=skip)
    data = OfflineDataset(demo / "datasets" / f"demo-{task.domain}-v0")
    key = f"reward/{task.name}"
    returns = [float(np.sum(data.privileged(i)[key])) for i in range(len(data))]
    best = int(np.argmax(returns))
    video = np.ascontiguousarray(data.images(best)[args.start : args.start + CLIP_FRAMES])
    agent = Founder(
        task.domain,
        preset=config.preset,
        run_dir=work / "founder",
        seed=args.seed,
        stage_steps=dict(config.stage_steps),
    )
    # the installed stages are kept; the bundle gives their steps as the budgets
    agent.pretrain(data, config.pretrained).learn_prompt(video)
    path = agent.save(work / "agents" / f"founder-{task.name}-video")
    policy = load_agent(path, task.env_id, config.env_kwargs)
    result = evaluate(
        policy, task.env_id, n_episodes=args.episodes, seed=args.seed, env_kwargs=config.env_kwargs
    )
    record = {
        "demo": str(demo),
        "task": task.name,
        "clip": {"episode": best, "source": data.source(best), "start": args.start},
        "episode_return_of_clip": returns[best],
        "normalized": result["normalized"],
        "mean_normalized": result["mean_normalized"],
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(record, indent=2))
    print(json.dumps(record))


if __name__ == "__main__":
    main()
