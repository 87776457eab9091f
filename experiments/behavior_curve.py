"""Issue 17: behaviour learning before and after the speed work, on one fixed seed.

    git worktree add /tmp/before <commit before the change>
    founder-gym collect reach --policy random --steps 20000 --out DS
    python experiments/behavior_curve.py DS /tmp/before runs/curve results/issue17/behavior_curve

1. Pretrains one FOUNDER run on the reach dataset with the *before* checkout (``tiny``
   preset, shipped mini VLM): world model, mapping, distance. Its files are readable by both
   checkouts (the later one only adds optional config fields).
2. Copies the run twice and learns the same prompt's policy (seed 0, the preset's steps) in
   each copy, once with the before checkout and once with this one (``PYTHONPATH``).
3. Plots both reward curves (``metrics.jsonl``) and evaluates both policies on the task with
   the same 5 episodes; writes ``OUT.png`` and ``OUT.json``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

TASK = "founder/reach-top-left-v0"
PROMPT = "head for the upper left corner"
EPISODES, SEED = 5, 11

# Run in a child interpreter: ``which`` checkout is first on sys.path there.
PRETRAIN = """
import sys
from founder_gym.agents import Founder
Founder(sys.argv[1], vlm="mini", preset="tiny", run_dir=sys.argv[2], progress=False).pretrain(sys.argv[3])
"""
LEARN = """
import json, sys, time
import founder_gym
from founder_gym.agents import Founder
agent = Founder(sys.argv[1], vlm="mini", preset="tiny", run_dir=sys.argv[2], progress=False)
start = time.time()
agent.learn(dataset=sys.argv[3], prompt=sys.argv[4])
wall = time.time() - start
result = founder_gym.evaluate(agent, sys.argv[1], n_episodes=int(sys.argv[5]), seed=int(sys.argv[6]))
print(json.dumps({"wall_s": wall, "mean_normalized": result["mean_normalized"],
                  "package": founder_gym.__file__}))
"""


def child(code: str, checkout: str | None, *args: str) -> str:
    """Run ``code`` with ``checkout``'s founder_gym (this repository's when None); the
    interpreter starts in that checkout, since ``python -c`` puts its cwd first on sys.path."""
    env = dict(os.environ)
    cwd = cwd_of_this_repo()
    if checkout:
        env["PYTHONPATH"] = checkout
        cwd = Path(checkout)
    done = subprocess.run(
        [sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, cwd=cwd
    )
    if done.returncode:
        raise RuntimeError(done.stderr[-3000:])
    return done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ""


def cwd_of_this_repo() -> Path:
    return Path(__file__).resolve().parent.parent


def rewards(run: Path) -> tuple[list[int], list[float]]:
    files = sorted(run.glob("behavior/**/metrics.jsonl"))
    if len(files) != 1:
        raise FileNotFoundError(f"expected one behaviour metrics file under {run}, got {files}")
    rows = [json.loads(x) for x in files[0].read_text().splitlines() if x.strip()]
    return [r["step"] for r in rows], [r["reward"] for r in rows]


def main(dataset: str, before: str, runs: str, out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root, dataset = Path(runs).resolve(), str(Path(dataset).resolve())
    before = str(Path(before).resolve())
    base = root / "pretrained"
    if not (base / "founder.json").exists():
        child(PRETRAIN, before, TASK, str(base), dataset)
    results = {}
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for label, checkout in (("before", before), ("after", None)):
        run = root / label
        shutil.rmtree(run, ignore_errors=True)
        shutil.copytree(base, run)
        line = child(LEARN, checkout, TASK, str(run), dataset, PROMPT, str(EPISODES), str(SEED))
        results[label] = json.loads(line)
        expected = Path(checkout or cwd_of_this_repo()) / "founder_gym" / "__init__.py"
        if Path(results[label]["package"]).resolve() != expected.resolve():
            raise RuntimeError(f"{label} ran {results[label]['package']}, not {expected}")
        steps, reward = rewards(run)
        results[label]["reward_curve"] = {"step": steps, "reward": reward}
        ax.plot(steps, reward, label=f"{label} ({results[label]['wall_s']:.0f} s)")
    ax.set_xlabel("behaviour step")
    ax.set_ylabel("imagined reward -D(z_t, z_g)")
    ax.set_title(f"{TASK}, seed 0, tiny preset")
    ax.legend()
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(f"{out}.png", dpi=120)
    Path(f"{out}.json").write_text(json.dumps(results, indent=2))
    for label, r in results.items():
        print(f"{label}: normalized {r['mean_normalized']:.3f}, learn {r['wall_s']:.0f} s")


if __name__ == "__main__":
    main(*sys.argv[1:5])
