#!/usr/bin/env bash
# All 13 bimanual tasks at 20 demos (docs/results/README.md, "13 tasks"). SEEDS=3 for a ranked
# table; the committed table used SEEDS=1 (time), so it is preliminary. Stage 1 has the same
# settings as the 3-task study, so its cached seed-0 policy is reused when present.
set -euo pipefail
TASKS=$(python3 -c "from energyaction import tasks; print(','.join(tasks.names('bimanual')))")
if [ -f runs/study3/stage1/seed0/unimanual_flow.pt ] && [ ! -e runs/study13/stage1 ]; then
  mkdir -p runs/study13 && cp -r runs/study3/stage1 runs/study13/stage1
fi
energyaction experiment --tasks "$TASKS" --demos 20 --seeds "${SEEDS:-1}" --episodes 25 \
  --methods joint,independent,full --pretrain-demos 20 --pretrain-steps 3000 --finetune-steps 600 \
  --prior-steps 800 --joint-steps 1500 --coord-steps 400 --hidden 192 --depth 3 --workers "${WORKERS:-2}" \
  --out runs/study13 --cache runs/cache --no-progress
