#!/usr/bin/env bash
# Is the 13-task table limited by the training budget? The 13-task study (run_study_13_tasks.sh) with
# every stage-2 budget multiplied (default 3x: fine-tuning 1800, prior 2400, joint 4500 steps), one
# training seed (a probe, not a ranking), the same evaluation seeds; stage 1 reused from the 3-task
# study. Compare with the seed-0 records of docs/results/study_13_tasks/results.json.
# TASKS=a,b,c OUT=... probes other tasks (the 3-task probe: docs/results/README.md); SEEDS=3 gives the
# 3-seed tables; DEMOS=1,5,20 the success-vs-demos curve; EPISODES=100 the precision table
# (docs/results/summarize_precision.py).
set -euo pipefail
OUT=${OUT:-runs/study13_budget}
X=${X:-3}
TASKS=${TASKS:-$(python3 -c "from energyaction import tasks; print(','.join(tasks.names('bimanual')))")}
if [ -e runs/study3/stage1/seed0 ] && [ ! -e "$OUT/stage1" ]; then
  mkdir -p "$OUT" && cp -r runs/study3/stage1 "$OUT/stage1"
fi
energyaction experiment --tasks "$TASKS" --demos "${DEMOS:-20}" --seeds "${SEEDS:-1}" --episodes "${EPISODES:-25}" \
  --methods joint,independent,full --pretrain-demos 20 --pretrain-steps 3000 --finetune-steps $((600 * X)) \
  --prior-steps $((800 * X)) --joint-steps $((1500 * X)) --coord-steps 400 --hidden 192 --depth 3 \
  --workers "${WORKERS:-2}" --out "$OUT" --cache runs/cache --no-progress
