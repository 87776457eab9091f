#!/usr/bin/env bash
# FOUNDER and its baselines on cheetah stand and run at the small preset, 2 seeds,
# evaluated with the tasks' ground-truth rewards, then one comparison table.
# REWARDS picks the model-based methods (temporal_distance = FOUNDER, cosine = w/o TempD,
# wm_clip, genrl, genrl_tempd, genrl_founder_wm); TD3_STEPS, HILP_STEPS and IQL_STEPS > 0
# add offline TD3, HILP (one pretraining for every task) and IQL with VLM rewards; with
# REWARD_EVAL=1 the run's policies of each task are scored as the paper's Table 3 by every
# method's reward (experiments/pretrain_methods.py trains the stages a method adds).
#
# Every stage is resumable and skipped when done, so rerunning the script continues where
# a stopped run left off. The first agent of each reward runs alone (the first trains the
# shared pretraining stages: world model, encoding, clip embeddings, aligner, mapping,
# distance); the others then run JOBS at a time with one thread each.
#
#   bash experiments/cheetah_small.sh            # defaults below
#   STEPS="wm=2000 behavior=2000" SEEDS="0 1 2" bash experiments/cheetah_small.sh
#   REWARDS="wm_clip genrl" TD3_STEPS=300 bash experiments/cheetah_small.sh   # baselines
#   REWARDS="genrl genrl_founder_wm temporal_distance" STEPS="wm=1000 mapping=1500 \
#     distance=1000 behavior=600" HILP_STEPS=1000 IQL_STEPS=10000 REWARD_EVAL=1 \
#     RESULTS=results/issue18/cheetah_small bash experiments/cheetah_small.sh   # issue 18
set -euo pipefail
FG=${FG:-.venv/bin/founder-gym}
DATA=${DATA:-runs/datasets/cpu-small-cheetah-v0}
RUN=${RUN:-runs/founder/cheetah-small}
AGENTS=${AGENTS:-runs/agents/cheetah-small}
STEPS=${STEPS:-"wm=1000 mapping=1500 behavior=600"}
SEEDS=${SEEDS:-"0 1"}
REWARDS=${REWARDS:-"temporal_distance cosine"}
TASKS=${TASKS:-"cheetah-stand cheetah-run"}
EPISODES=${EPISODES:-5}
JOBS=${JOBS:-2}
TD3_STEPS=${TD3_STEPS:-0}
HILP_STEPS=${HILP_STEPS:-0}
IQL_STEPS=${IQL_STEPS:-0}
REWARD_EVAL=${REWARD_EVAL:-0}
export MUJOCO_GL=${MUJOCO_GL:-egl}

one() {  # reward task seed
  local out="$AGENTS/$1-$2-seed$3"
  if [ ! -f "$out/agent.json" ]; then
    # shellcheck disable=SC2086
    "$FG" learn cheetah --dataset "$DATA" --run "$RUN" --task "$2" --reward "$1" \
      --seed "$3" --stage-steps $STEPS --out "$out"
  fi
  # Evaluation episodes use env seed 0 for every agent (the same start states).
  [ -f "$out/eval/$2-v0-seed0.json" ] ||
    "$FG" evaluate "$out" --task "$2" --episodes "$EPISODES" --seed 0
}
td3() {  # task seed
  local out="$AGENTS/td3-$1-seed$2"
  [ -f "$out/td3.zip" ] ||
    "$FG" baseline td3 --dataset "$DATA" --task "$1" --seed "$2" --steps "$TD3_STEPS" --out "$out"
  [ -f "$out/eval/$1-v0-seed0.json" ] ||
    "$FG" evaluate "$out" --task "$1" --episodes "$EPISODES" --seed 0
}
model_free() {  # kind steps task seed: baseline iql|hilp (HILP's pretraining is shared)
  local out="$AGENTS/$1-$3-seed$4"
  [ -f "$out/$1.json" ] ||
    "$FG" baseline "$1" --dataset "$DATA" --task "$3" --seed "$4" --steps "$2" --out "$out"
  [ -f "$out/eval/$3-v0-seed0.json" ] ||
    "$FG" evaluate "$out" --task "$3" --episodes "$EPISODES" --seed 0
}
export -f one td3 model_free
export FG DATA RUN AGENTS STEPS EPISODES TD3_STEPS

# Each reward's first agent runs alone: it trains what its reward needs beyond the shared
# stages (WM-CLIP's reverse map, GenRL's connector), which parallel agents must not race on.
first=() rest=()
for reward in $REWARDS; do for task in $TASKS; do for seed in $SEEDS; do
  if [ "${#first[@]}" -eq 0 ] || [ "${first[-1]%% *}" != "$reward" ]; then
    first+=("$reward $task $seed")
  else
    rest+=("$reward $task $seed")
  fi
done; done; done
start=$(date +%s)
for job in "${first[@]}"; do
  # shellcheck disable=SC2086
  one $job
done
status=0
printf '%s\n' "${rest[@]}" |
  OMP_NUM_THREADS=1 xargs -P "$JOBS" -L 1 bash -c 'one "$@"' _ || status=$?
if [ "$TD3_STEPS" -gt 0 ]; then
  for task in $TASKS; do for seed in $SEEDS; do echo "$task $seed"; done; done |
    OMP_NUM_THREADS=1 xargs -P "$JOBS" -L 1 bash -c 'td3 "$@"' _ || status=$?
fi
if [ "$HILP_STEPS" -gt 0 ]; then  # one after another: the first trains the shared pretraining
  for task in $TASKS; do for seed in $SEEDS; do
    model_free hilp "$HILP_STEPS" "$task" "$seed" || status=$?
  done; done
fi
if [ "$IQL_STEPS" -gt 0 ]; then
  for task in $TASKS; do for seed in $SEEDS; do echo "iql $IQL_STEPS $task $seed"; done; done |
    OMP_NUM_THREADS=1 xargs -P "$JOBS" -L 1 bash -c 'model_free "$@"' _ || status=$?
fi
# The random policy's row, from the same evaluation protocol.
"$FG" baseline random --out "$AGENTS/random" --seed 0
for task in $TASKS; do
  [ -f "$AGENTS/random/eval/$task-v0-seed0.json" ] ||
    "$FG" evaluate "$AGENTS/random" --task "$task" --episodes "$EPISODES" --seed 0
done
"$FG" compare "$AGENTS"/*/ --tasks $TASKS --out "${RESULTS:-runs/results/cheetah-small}"
"$FG" report "$RUN" --agents "$AGENTS"/*/
if [ "$REWARD_EVAL" = 1 ]; then  # Table 3: every policy of the task's prompt, every reward
  # every method's own stages first (reverse map, connectors, stochastic distance), so that
  # no method's reward is skipped
  # shellcheck disable=SC2086
  "${PY:-.venv/bin/python}" experiments/pretrain_methods.py "$RUN" "$DATA" --stage-steps $STEPS
  for task in $TASKS; do
    "$FG" reward-eval "$RUN" --task "$task" --episodes "$EPISODES"
    [ -z "${RESULTS:-}" ] || cp "$RUN/reward_eval/$task.json" "$RUN/reward_eval/$task.md" "$RESULTS/"
  done
fi
echo "wall time: $(( $(date +%s) - start )) s"
[ "$status" -eq 0 ] || echo "some agents failed (xargs status $status): rerun to finish them" >&2
exit "$status"
