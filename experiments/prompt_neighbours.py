"""Which dataset clips a text prompt lands nearest to, on the VLM side of the grounding.

For each prompt, the aligned text embedding ``e_g`` (what the mapping function is given) is
compared with every step's clip embedding of the dataset; of the nearest ``--top`` share of
steps it reports where they come from (policy/task of their episode; also for the raw text
embedding, without the aligner: ``raw_text_sources``) and, for the cheetah, what pose they
show (the captions' stand test, ``vlm.captions.cheetah_stands``). A prompt
that is grounded well has its nearest clips in its task's expert episodes and, for stand,
on the back foot.

Usage::

    python experiments/prompt_neighbours.py --agent runs/demo/agents/founder-universal \
        --dataset runs/demo/datasets/demo-cheetah-v0 --out results/issue19/prompt_neighbours.json
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np
import torch

from founder_gym.agents import Founder
from founder_gym.data.dataset import OfflineDataset
from founder_gym.tasks import tasks_of_domain
from founder_gym.vlm.captions import cheetah_feet_heights, cheetah_stands
from founder_gym.vlm.embed import embed_dataset, load_embeddings
from founder_gym.vlm.evaluate import PARAPHRASES


def step_labels(data: OfflineDataset) -> tuple[list[str], np.ndarray]:
    """Per step (``N + 1`` per episode, as the embeddings): its episode's source and, for
    the cheetah, its pose (``back_stand``, ``handstand`` or ``other``)."""
    sources, poses = [], []
    for episode in range(len(data)):
        src = data.source(episode)
        n = int(data.lengths[episode]) + 1
        sources += [f"{src.get('policy', '?')}/{src.get('task', '?')}"] * n
        if data.domain == "cheetah":  # the privileged state has N + 1 rows too
            back, front = cheetah_stands(cheetah_feet_heights(data.privileged(episode)["state"]))
            poses.append(np.where(back, "back_stand", np.where(front, "handstand", "other")))
        else:
            poses.append(np.full(n, "-"))
    return sources, np.concatenate(poses)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--agent", required=True, help="a saved FOUNDER agent (its VLM, aligner)")
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--prompts", nargs="*", help="default: the domain's paper prompts")
    parser.add_argument("--top", type=float, default=0.01, help="share of steps counted")
    parser.add_argument("--out", required=True, help="a JSON file")
    args = parser.parse_args()
    if not 0 < args.top <= 1:
        parser.error(f"--top must be in (0, 1], got {args.top}")
    torch.set_grad_enabled(False)
    agent = Founder.load(args.agent)
    data = OfflineDataset(args.dataset)
    embed_dataset(data.root, agent.vlm)
    clips = torch.nn.functional.normalize(
        torch.cat(load_embeddings(data.root, agent.vlm.identity)), dim=-1
    )
    sources, poses = step_labels(data)
    kinds = [str(p) for p in np.unique(poses)]  # sorted: the JSON's keys in a fixed order
    prompts = args.prompts or [t.prompt for t in tasks_of_domain(data.domain) if t.prompt]
    if not args.prompts and data.domain == "cheetah":
        prompts.append(PARAPHRASES["cheetah-stand"])
    k = max(1, int(args.top * len(clips)))
    base_sources = Counter(sources)
    record: dict = {
        "agent": args.agent,
        "dataset": args.dataset,
        "vlm": agent.vlm.identity,
        "steps": len(clips),
        "top": k,
        "dataset_sources": {s: round(n / len(sources), 4) for s, n in base_sources.items()},
        "dataset_poses": {p: round(float((poses == p).mean()), 4) for p in kinds},
        "prompts": {},
    }
    for prompt in prompts:
        goal = agent.goal_embedding(prompt).float().reshape(-1)
        cosine = clips @ goal
        near = torch.topk(cosine, k).indices.numpy()
        near_sources = Counter(sources[i] for i in near)
        record["prompts"][prompt] = {
            "cosine_top_mean": round(float(cosine[near].mean()), 4),
            "cosine_mean": round(float(cosine.mean()), 4),
            "sources": {s: round(n / k, 3) for s, n in near_sources.most_common()},
            "poses": {p: round(float((poses[near] == p).mean()), 3) for p in kinds},
            "pose_mean_cosine": {
                p: round(float(cosine[torch.from_numpy(poses == p)].mean()), 4) for p in kinds
            },
        }
        # the same without the aligner: the raw text embedding's nearest clips (the
        # modality gap shifts every cosine, not the ranking of clips for one prompt)
        raw = torch.nn.functional.normalize(agent.vlm.embed_text([prompt]).float(), dim=-1)
        raw_near = torch.topk(clips @ raw.reshape(-1), k).indices.numpy()
        record["prompts"][prompt]["raw_text_sources"] = {
            s: round(n / k, 3) for s, n in Counter(sources[i] for i in raw_near).most_common()
        }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=2))
    print(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
