#!/bin/bash
# Issue 15's last step, once every DMC expert is shipped: rebuild the seven cpu-small-*
# datasets from the shipped experts, summarise them, retrain the mini VLM on them, tune its
# text projection on reach captions, and score it (zero-shot with the paper's prompts on
# held-out episodes). Every step resumes or is skipped when done: rerun the script after an
# interruption. The new VLM is written to $OUT_VLM (default runs/vlm/mini.safetensors);
# copy it to founder_gym/vlm/weights/mini.safetensors once its scores are checked: zero-shot
# and prompt precision (both in the vlm eval output), then the demo on the cheetah bundle
# regrounded in it (`Founder.pretrain(data, pretrained=BUNDLE, reground=True)` and
# `founder-gym pretrain export`). A retrain with good zero-shot scores once grounded the
# cheetah's stand prompt in still, level clips (results/issue15/README.md, 18th session).
#
#   bash experiments/rebuild_datasets.sh
#   DOMAINS="cheetah walker" WORKERS=1 bash experiments/rebuild_datasets.sh  # some datasets only
set -euo pipefail
cd "$(dirname "$0")/.."
FG=${FG:-.venv/bin/founder-gym}
PY=${PY:-.venv/bin/python}
DATA=${DATA:-runs/datasets}
ALL_DOMAINS="reach crafter kitchen cheetah walker stickman quadruped"
DOMAINS=${DOMAINS:-$ALL_DOMAINS}
RESULTS=${RESULTS:-results/issue15}
BASE=${BASE:-runs/vlm/mini-base.safetensors}
OUT_VLM=${OUT_VLM:-runs/vlm/mini.safetensors}
export MUJOCO_GL=${MUJOCO_GL:-egl}
# The VLM steps below run alone and take every core (VLM_THREADS). Count the cores before
# setting OMP_NUM_THREADS: GNU nproc reports OMP_NUM_THREADS when it is set.
VLM_THREADS=${VLM_THREADS:-$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc)}
# One thread per collection worker: with two workers on two cores, more threads only
# contend.
export OMP_NUM_THREADS=1

# Only the asked domains' RL experts must be shipped: a domain whose experts are done is
# collected while another's still train.
missing=$($PY -c '
import sys
from founder_gym.experts.config import TASK_STOP
from founder_gym.experts.store import shipped_dir
domains = sys.argv[1].split()
print(" ".join(t for t in TASK_STOP if t.split("-")[0] in domains
               and not (shipped_dir() / f"{t}-final.safetensors").is_file()))' "$DOMAINS")
if [ -n "$missing" ]; then
  echo "experts not shipped yet: $missing (train and export them first)" >&2
  exit 1
fi
for domain in $DOMAINS; do
  $FG collect "$domain" --recipe "cpu-small-$domain" --out "$DATA/cpu-small-$domain-v0" \
    --workers "${WORKERS:-2}"
done
collected=()
for domain in $DOMAINS; do collected+=("$DATA/cpu-small-$domain-v0"); done
$PY experiments/dataset_summary.py "${collected[@]}" --out "$RESULTS/datasets${SUMMARY_TAG:-}"
if [ "$DOMAINS" != "$ALL_DOMAINS" ]; then
  echo "collected: $DOMAINS; the VLM retrain needs all seven domains: rerun without DOMAINS"
  exit 0
fi
all=()
for domain in cheetah walker stickman quadruped kitchen crafter reach; do
  all+=("$DATA/cpu-small-$domain-v0")
done
resume=()
# resume only from a written checkpoint (a run killed before its first has none)
[ -f "$BASE.train/checkpoint/state.json" ] && resume=(--resume)
[ -f "$BASE" ] || OMP_NUM_THREADS=$VLM_THREADS $FG vlm train "${all[@]}" --out "$BASE" "${resume[@]}"
[ -d "$DATA/reach-captions-v0" ] || $FG collect reach --policy random --steps 20000 \
  --out "$DATA/reach-captions-v0" --seed 7
[ -f "$OUT_VLM" ] || OMP_NUM_THREADS=$VLM_THREADS $FG vlm tune-text "$DATA/reach-captions-v0" --base "$BASE" \
  --out "$OUT_VLM" --steps 1500
$FG vlm eval "${all[@]}" --model "$OUT_VLM" | tee "$RESULTS/vlm_eval.txt"
