"""The rebuilt datasets in numbers: composition, size, collection time and, per expert
part, how its best episodes compare with the expert itself.

Usage::

    python experiments/dataset_summary.py runs/datasets/cpu-small-*-v0 --out results/issue15/datasets

Writes ``OUT.json`` and ``OUT.md``. The expert's score is ``founder-gym expert eval``'s
(10 episodes of the shipped final expert, no noise); a part passes when its best 10% of
episodes are within 0.1 of it (or above).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.inspect import expert_coverage
from founder_gym.data.storage import steps_by_source
from founder_gym.experts.evaluate import evaluate_expert
from founder_gym.experts.load import load_expert

TOLERANCE = 0.1
EXPERT_EPISODES = 10


def summarise(root: Path, expert_scores: dict[str, float]) -> dict:
    """One dataset's summary (experts evaluated once, cached in ``expert_scores``)."""
    data = OfflineDataset(root)
    log = root / "collect_runs.jsonl"
    runs = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    parts = []
    for row in expert_coverage(data):
        task = row["task"]
        if task not in expert_scores:
            expert_scores[task] = evaluate_expert(load_expert(task), task, EXPERT_EPISODES).value
        gap = expert_scores[task] - row["best"]
        parts.append({**row, "expert": expert_scores[task], "gap": gap, "ok": gap <= TOLERANCE})
    return {
        "dataset": root.name,
        "domain": data.domain,
        "episodes": len(data),
        "steps": int(data.total_steps),
        "mib": round(data.disk_bytes() / 2**20, 1),
        "collection_seconds": round(sum(r["seconds"] for r in runs), 1),
        "sources": {f"{p}/{t}": n for (p, t), n in sorted(steps_by_source(root).items())},
        "expert_parts": parts,
    }


def markdown(rows: list[dict]) -> str:
    """The summaries as two Markdown tables."""
    lines = [
        "| dataset | episodes | steps | MiB | collection | sources (steps) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        sources = ", ".join(f"{k} {v}" for k, v in r["sources"].items())
        minutes = r["collection_seconds"] / 60
        lines.append(
            f"| {r['dataset']} | {r['episodes']} | {r['steps']} | {r['mib']} | {minutes:.1f} min | {sources} |"
        )
    lines += [
        "",
        "| task | metric | episodes | mean | best 10% | expert | within 0.1 |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        for p in r["expert_parts"]:
            metric = "normalized" if p["metric"] == "return" else "success"
            lines.append(
                f"| {p['task']} | {metric} | {p['episodes']} | {p['mean']:.2f} | {p['best']:.2f} | "
                f"{p['expert']:.2f} | {'yes' if p['ok'] else 'no'} |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("datasets", nargs="+")
    parser.add_argument("--out", required=True, help="path without suffix")
    args = parser.parse_args()
    cache: dict[str, float] = {}
    rows = [summarise(Path(d), cache) for d in args.datasets]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    out.with_suffix(".md").write_text(markdown(rows))
    print(markdown(rows))


if __name__ == "__main__":
    main()
