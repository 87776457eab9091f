#!/bin/bash
# Issue 17's benchmarks on a CPU with AVX-512 BF16 (the session of 2026-12-20: a 2-core
# AMD EPYC with avx512_bf16, no AMX), quiet (the study's processes paused with SIGSTOP).
# "before" is the commit before the speed work at /tmp/before
# (git worktree add /tmp/before 33ab8c6); "after" is this checkout.
set -eu
cd "$(dirname "$0")/../.."
out=results/issue17/avx512bf16
mkdir -p $out
lscpu | grep -E "Model name|^CPU\(s\)|^Model:" > $out/cpu.txt
lscpu | grep -o -E "avx512_bf16|amx_bf16|avx512f|avx2" | sort -u | tr '\n' ' ' >> $out/cpu.txt
.venv/bin/python -c "from founder_gym.common.precision import resolve; print(resolve('auto').describe())" > $out/precision_auto.txt
(cd /tmp && PYTHONPATH=/tmp/before "$OLDPWD/.venv/bin/python" "$OLDPWD/benchmarks/behavior_train.py" --label before --json "$OLDPWD/$out/behavior_before.json") > $out/behavior_before.md
.venv/bin/python benchmarks/behavior_train.py --label after --precisions fp32 bf16 --json $out/behavior_after.json > $out/behavior_after.md
(cd /tmp && PYTHONPATH=/tmp/before "$OLDPWD/.venv/bin/python" "$OLDPWD/benchmarks/wm_train.py" --presets small s --precisions fp32 --steps 3) > $out/wm_train_before.md
.venv/bin/python benchmarks/wm_train.py --presets small s --precisions fp32 bf16 --bf16-presets small s --steps 3 --recompute > $out/wm_train_after.md
