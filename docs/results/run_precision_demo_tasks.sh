#!/usr/bin/env bash
# How precise is the main table? The 3 demo tasks at 1, 5 and 20 demos, 3 training seeds, with
# 100 evaluation episodes per task and seed instead of 25 (the evaluation seeds are a prefix-stable
# stream, so the first 25 are the main table's episodes), for joint, independent and full
# EnergyAction; the study's settings (run_study_demo_tasks.sh). Writes $OUT (default runs/precision)
# and prints docs/results/summarize_precision.py's table.
set -euo pipefail
OUT=${OUT:-runs/precision}
energyaction experiment --tasks dual_push_buttons,coordinated_lift_ball,coordinated_push_box --seeds 3 --episodes 100 \
  --pretrain-demos 20 --pretrain-steps 3000 --finetune-steps 600 --prior-steps 800 --joint-steps 1500 \
  --coord-steps 400 --hidden 192 --depth 3 --workers "${WORKERS:-2}" --out "$OUT" --cache runs/cache --no-progress \
  --demos 1,5,20 --methods joint,independent,full
python "$(dirname "$0")/summarize_precision.py" "$OUT/results.json"
