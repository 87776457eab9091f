#!/bin/bash
# Train every shipped DMC expert, two at a time (one per core), resumably: rerun it after an
# interruption and each run continues from its last checkpoint (a finished one returns at once).
# Then export the stages:  for t in ...; do founder-gym expert export "$t"; done
# Usage: experiments/train_experts.sh [LOG_DIR]
set -u
cd "$(dirname "$0")/.."
logs=${1:-runs/experts/logs}
mkdir -p "$logs"
lane() {
  for task in "$@"; do
    echo "=== $(date -u +%FT%TZ) start $task" >> "$logs/lanes.log"
    .venv/bin/founder-gym expert train "$task" >> "$logs/$task.log" 2>&1
    echo "=== $(date -u +%FT%TZ) end $task rc=$?" >> "$logs/lanes.log"
  done
}
lane cheetah-stand walker-stand quadruped-stand stickman-stand quadruped-walk stickman-walk walker-walk &
lane cheetah-run walker-run quadruped-run stickman-run &
wait
