#!/usr/bin/env bash
# Paper Fig. 4 analogue at 0 pre-training tasks: the arm policies start from a fresh initialisation
# and see only the 20 bimanual demos per task (same stage-2 settings, seeds and evaluation episodes
# as the 3-task study, whose joint policy is the comparison: it does not depend on pre-training).
# From-scratch arms get the joint policy's step budget (1500) instead of the fine-tuning budget (600).
set -euo pipefail
energyaction experiment --tasks dual_push_buttons,coordinated_lift_ball,coordinated_push_box --unimanual-tasks none \
  --demos 20 --seeds 3 --episodes 25 --methods independent,full --finetune-steps 1500 --prior-steps 800 \
  --coord-steps 400 --hidden 192 --depth 3 --workers "${WORKERS:-2}" --out runs/fig4_none --cache runs/cache \
  --no-progress
