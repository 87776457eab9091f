#!/bin/bash
# Train every shipped DMC expert, two at a time (one per core), resumably: rerun it after an
# interruption and each run continues from its last checkpoint (a finished one returns at once).
# A task whose shipped final expert (founder_gym/experts/weights) reaches its target score
# (experts.config.TASK_TARGET) is skipped unless RETRAIN=1; a shipped one below it (a
# partial export) starts the task's next run. Then export the stages:
#   for t in ...; do founder-gym expert export "$t"; done   (--partial for unfinished runs)
# Usage: experiments/train_experts.sh [LOG_DIR]
set -u
cd "$(dirname "$0")/.."
logs=${1:-runs/experts/logs}
mkdir -p "$logs"
lane() {
  for task in "$@"; do
    if [ "${RETRAIN:-0}" != 1 ] && .venv/bin/python -c "
import json, sys
from founder_gym.experts.config import TASK_TARGET
from founder_gym.experts.store import shipped_path
path = shipped_path('$task').with_suffix('.json')
sys.exit(0 if path.is_file() and json.loads(path.read_text())['eval_normalized'] >= TASK_TARGET['$task'] else 1)"; then
      echo "=== $(date -u +%FT%TZ) skip $task (shipped at its target)" >> "$logs/lanes.log"
      continue
    fi
    echo "=== $(date -u +%FT%TZ) start $task" >> "$logs/lanes.log"
    .venv/bin/founder-gym expert train "$task" >> "$logs/$task.log" 2>&1
    rc=$?  # before the date below resets it
    echo "=== $(date -u +%FT%TZ) end $task rc=$rc" >> "$logs/lanes.log"
  done
}
# Shortest budgets first in each lane, so the most experts finish in a bounded session
# (a run that does not finish within the session is lost with it: runs/ does not survive);
# the quadruped last: at 125-150k SAC steps it had not learnt to roll off its back.
# stickman-run comes after quadruped-walk: its evaluations levelled off at 0.29-0.30
# normalized from 150k to 250k steps (results/issue15), so the lane's time goes first to
# the task that still climbs.
lane cheetah-stand walker-stand walker-walk stickman-stand quadruped-walk stickman-run &
lane cheetah-run walker-run stickman-walk quadruped-stand quadruped-run &
wait
