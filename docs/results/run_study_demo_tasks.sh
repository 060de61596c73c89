#!/usr/bin/env bash
# The 3-task study behind docs/results/README.md (3 training seeds, 25 episodes per cell).
# Part 1: main methods at 1, 5, 10 and 20 demos. Part 2: the Table 2 ablation and Alg. 2 at 20 demos,
# on the same models (everything cached under $OUT, default runs/study3). Each part writes its own
# report folder under $OUT. Defaults of the evaluated methods: energyaction.eval.methods.MethodOptions
# (hand-clearance guidance weight EE_WEIGHT, gamma_max 0.03), modelset.SANDBOX_COORDINATION.
set -euo pipefail
OUT=${OUT:-runs/study3}
COMMON=(--tasks dual_push_buttons,coordinated_lift_ball,coordinated_push_box --seeds 3 --episodes 25
        --pretrain-demos 20 --pretrain-steps 3000 --finetune-steps 600 --prior-steps 800 --joint-steps 1500
        --coord-steps 400 --hidden 192 --depth 3 --workers "${WORKERS:-2}" --out "$OUT" --cache runs/cache
        --no-progress)
energyaction experiment "${COMMON[@]}" --demos "${DEMOS:-1,5,10,20}" --methods joint,independent,full,full_alg1
mkdir -p "$OUT/report_main" && cp "$OUT"/{results.json,table.md,table.csv,*.png} "$OUT/report_main/"
energyaction experiment "${COMMON[@]}" --demos 20 --methods ecompose,ecompose_temporal,ecompose_spatial,full,full_alg2
mkdir -p "$OUT/report_ablation" && cp "$OUT"/{results.json,table.md,table.csv,*.png} "$OUT/report_ablation/"
