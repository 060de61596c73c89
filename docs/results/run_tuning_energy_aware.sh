#!/usr/bin/env bash
# Held-out tuning of the step defaults (docs/results/README.md, "Energy-aware denoising and the prior
# interval"): tuning task seeds 7000001 (never the tables' seeds), 25 episodes per task, the seed-0
# models at 20 demos ($M, default runs/study3/stage2/seed0_n20). Each line writes a .json and .md.
set -euo pipefail
M=${M:-runs/study3/stage2/seed0_n20}
T=coordinated_push_box,coordinated_lift_ball,dual_push_buttons
D=docs/results/tuning
S=(python -m energyaction.eval.sweep --models "$M" --tasks "$T" --episodes 25 --workers "${WORKERS:-2}")
"${S[@]}" --method full --option steps --values 5,10,20,30,50 --out $D/e25_full_steps.json
"${S[@]}" --method full --option steps --values 5,10,20,30,50 --fixed prior_until=0.5 --out $D/e25_full_steps_prior05.json
"${S[@]}" --method full_alg1 --option k_min --values 1,10,20,30 --out $D/e25_alg1_k_min.json
"${S[@]}" --method full_alg1 --option k_min --values 1,3,5 --fixed prior_until=0.5,k_max=10 --out $D/e25_alg1_k_min_prior05_kmax10.json
"${S[@]}" --method full_alg2 --option k_min --values 1,20,30,40 --fixed prior_until=0.5 --out $D/e25_alg2_k_min_prior05.json
