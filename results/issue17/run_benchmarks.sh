#!/bin/bash
# Issue 17's before/after benchmarks on one quiet machine (the expert-training lanes paused
# with SIGSTOP meanwhile). "before" is the commit before the speed work, checked out at
# /tmp/before (git worktree add /tmp/before 33ab8c6); "after" is this checkout.
set -eu
cd "$(dirname "$0")/../.."
out=results/issue17
lscpu | grep -E "Model name|^CPU\(s\)" > $out/cpu.txt
(cd /tmp && PYTHONPATH=/tmp/before "$OLDPWD/.venv/bin/python" "$OLDPWD/benchmarks/behavior_train.py" --label before --json "$OLDPWD/$out/behavior_before.json") > $out/behavior_before.md
.venv/bin/python benchmarks/behavior_train.py --label after --json $out/behavior_after.json > $out/behavior_after.md
(cd /tmp && PYTHONPATH=/tmp/before "$OLDPWD/.venv/bin/python" "$OLDPWD/benchmarks/wm_train.py" --presets small s --precisions fp32 --steps 3) > $out/wm_train_before.md
.venv/bin/python benchmarks/wm_train.py --presets small s --precisions fp32 --steps 3 --recompute > $out/wm_train_after.md
.venv/bin/python -c "from founder_gym.common.precision import resolve; print(resolve('auto').describe())" > $out/precision_auto.txt
