#!/usr/bin/env bash
# A small cheetah run to look at with `founder-gym serve`: a 10k-step dataset recorded from
# the shipped experts (stand, run) and random actions, FOUNDER's pretraining and universal
# policy at the demo's budgets, the universal agent and the random policy evaluated on both
# tasks, then a screenshot of the page (docs/serve_cheetah.png). Resumable: every step is
# skipped when done.
#
#   bash experiments/serve_cheetah.sh
#   .venv/bin/founder-gym serve runs/founder/serve-cheetah --agent runs/agents/serve-cheetah/universal
set -euo pipefail
cd "$(dirname "$0")/.."
FG=${FG:-.venv/bin/founder-gym}
PY=${PY:-.venv/bin/python}
DATA=${DATA:-runs/datasets/serve-cheetah-v0}
RUN=${RUN:-runs/founder/serve-cheetah}
AGENTS=${AGENTS:-runs/agents/serve-cheetah}
STEPS=${STEPS:-"wm=250 aligner=500 mapping=1000 distance=500 universal=300"}
EPISODES=${EPISODES:-2}
export MUJOCO_GL=${MUJOCO_GL:-egl}

# --steps is the total the dataset holds once each part is done
$FG collect cheetah --policy random --task cheetah-stand --steps 2000 --out "$DATA"
$FG collect cheetah --policy expert --task cheetah-stand --steps 6000 --out "$DATA"
$FG collect cheetah --policy expert --task cheetah-run --steps 10000 --out "$DATA"
[ -f "$AGENTS/universal/agent.json" ] ||
  # shellcheck disable=SC2086
  $FG learn cheetah --dataset "$DATA" --run "$RUN" --universal --stage-steps $STEPS \
    --out "$AGENTS/universal"
[ -f "$AGENTS/random/random.json" ] || $FG baseline random --out "$AGENTS/random"
for agent in universal random; do
  for task in cheetah-stand cheetah-run; do
    [ -f "$AGENTS/$agent/eval/$task-v0-seed0.json" ] ||
      $FG evaluate "$AGENTS/$agent" --task "$task" --episodes "$EPISODES" --seed 0
  done
done
$PY experiments/serve_screenshot.py "$RUN" --agent "$AGENTS/universal" \
  --prompt "a cheetah running forward fast" --task cheetah-run --out docs/serve_cheetah.png
