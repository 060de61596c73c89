#!/usr/bin/env bash
# The "fast" physics preset against the default on the same models and episodes (docs/results/README.md,
# "Physics presets"): the 3 demo tasks at 20 demos, 3 training seeds (the study's settings,
# run_study_demo_tasks.sh), each preset on two sets of 25 evaluation seeds per task and seed: A (the
# study's, base 1000003) and B (base 2000003). The models are trained once, in $OUT/A; $OUT/B links
# to them. Each cell records its seconds (model loading + episodes, one worker each). Each experiment
# call rewrites $OUT/<set>/results.json and table.md (they end up holding the last, `fast`, run);
# the comparison is the summary printed at the end, from the per-cell records under eval/.
set -euo pipefail
OUT=${OUT:-runs/physics_presets}
COMMON=(--tasks dual_push_buttons,coordinated_lift_ball,coordinated_push_box --seeds 3 --episodes 25
        --pretrain-demos 20 --pretrain-steps 3000 --finetune-steps 600 --prior-steps 800 --joint-steps 1500
        --coord-steps 400 --hidden 192 --depth 3 --workers "${WORKERS:-2}" --cache runs/cache --no-progress
        --demos 20 --methods joint,independent,full)
mkdir -p "$OUT/B"
for set in A B; do
  base=$([ "$set" = A ] && echo 1000003 || echo 2000003)
  for physics in default fast; do
    energyaction experiment "${COMMON[@]}" --out "$OUT/$set" --eval-seed "$base" --physics "$physics"
    # after the first run has trained the models, B shares them
    [ -e "$OUT/B/stage1" ] || { ln -s ../A/stage1 "$OUT/B/stage1"; ln -s ../A/stage2 "$OUT/B/stage2"; }
  done
done
python "$(dirname "$0")/summarize_physics_presets.py" "$OUT/A" "$OUT/B"
