#!/usr/bin/env bash
# Pre-training budget: success at 20 bimanual demos on the 3 demo tasks against the number of
# unimanual demonstrations per pre-training task (14 tasks), 3 training seeds x 25 episodes, the
# make-demo / 3-task-study settings otherwise (stage 1: 3000 steps; stage 2 at 1x). The 20-demo point
# is the 3-task study's folder (runs/study3, run_study_demo_tasks.sh: cached models and cells); the
# others train their own stage 1. The joint policy needs no pre-training: its cells are the control
# (the same seeds give the same joint policy at every point). Then:
#   python docs/results/plot_pretrain_demos.py   (table + docs/results/pretrain_demos/*.png)
set -euo pipefail
for P in ${POINTS:-5 20 50 100}; do
  OUT="runs/pretrain_p$P"
  [ "$P" = 20 ] && [ -e runs/study3/stage1/seed0 ] && OUT=runs/study3
  energyaction experiment --tasks dual_push_buttons,coordinated_lift_ball,coordinated_push_box --demos 20 \
    --seeds 3 --episodes 25 --methods joint,independent,full --pretrain-demos "$P" --pretrain-steps 3000 \
    --finetune-steps 600 --prior-steps 800 --joint-steps 1500 --coord-steps 400 --hidden 192 --depth 3 \
    --workers "${WORKERS:-2}" --out "$OUT" --cache runs/cache --no-progress
  mkdir -p "docs/results/pretrain_demos/p$P"
  cp "$OUT/results.json" "$OUT/table.md" "docs/results/pretrain_demos/p$P/"
done
