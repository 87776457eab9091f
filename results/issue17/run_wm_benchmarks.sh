#!/bin/bash
# The world-model rows of issue 17's before/after benchmarks (peak RSS from a training-only
# child), on a quiet machine; "before" is /tmp/before (git worktree add /tmp/before 33ab8c6).
set -eu
cd "$(dirname "$0")/../.."
out=results/issue17
(cd /tmp && PYTHONPATH=/tmp/before "$OLDPWD/.venv/bin/python" "$OLDPWD/benchmarks/wm_train.py" --presets small s --precisions fp32 --steps 3) > $out/wm_train_before.md
.venv/bin/python benchmarks/wm_train.py --presets small s --precisions fp32 --steps 3 --recompute > $out/wm_train_after.md
