#!/usr/bin/env bash
# Paper Fig. 4 analogue: success at 20 demos against the number of unimanual pre-training tasks.
# 0 tasks: run_fig4_no_pretraining.sh (arms from a fresh initialisation). 4 and 8 tasks: the first 4
# / 8 unimanual tasks of energyaction.tasks.names('unimanual'), otherwise the 3-task study's settings
# (14 tasks = that study; its joint policy, which needs no pre-training, is the comparison).
set -euo pipefail
for K in ${POINTS:-4 8}; do
  UNI=$(python3 -c "from energyaction import tasks; print(','.join(tasks.names('unimanual')[:$K]))")
  energyaction experiment --tasks dual_push_buttons,coordinated_lift_ball,coordinated_push_box --unimanual-tasks "$UNI" \
    --demos 20 --seeds 3 --episodes 25 --methods independent,full --pretrain-demos 20 --pretrain-steps 3000 \
    --finetune-steps 600 --prior-steps 800 --coord-steps 400 --hidden 192 --depth 3 --workers "${WORKERS:-2}" \
    --out "runs/fig4_u$K" --cache runs/cache --no-progress
done
