"""How far the one-step estimate x1_hat of the full guided field is from the final sample along
one 50-step Euler integration (docs/results/README.md, "Energy-aware denoising").

python docs/results/probe_x1_hat.py [models_dir] [prior_until]
(default runs/study3/stage2/seed0_n20, 1.0): for the first decision of tuning seed 7000123 on two
tasks and 3 noises, the TCP position error (max over arms, cm) of x1_hat_k against the returned
sample at k = 0, 10, 20, 30, 40, 45, 49, and E_total at k = 0, 10, 20, 30, 40, 49."""
import sys

import numpy as np

from energyaction import denoise, envs
from energyaction import energy as E
from energyaction.action import BimanualCodec
from energyaction.eval.methods import MethodOptions, _obs_batch
from energyaction.modelset import ModelSet

models = ModelSet.load(sys.argv[1] if len(sys.argv) > 1 else "runs/study3/stage2/seed0_n20")
prior_until = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
o = MethodOptions()
field = models.guided(learned=True, gamma_max=o.gamma_max, ee_weight=o.ee_weight, prior_until=prior_until)
energy = models.total_energy(learned=True)
codec = BimanualCodec()
for task in ("coordinated_push_box", "dual_push_buttons"):
    obs, _ = envs.make_env(task).reset(seed=7000123)
    ob, hist = _obs_batch(obs)
    cond = models.guided_cond(ob, hist)
    for seed in range(3):
        r = E.sample_early_stop(field, energy, cond=cond, x0=denoise.standard_normal(1, 20, seed), tau_low=-1e300,
                                k_max=50, k_min=1)
        final = codec.decode(r.samples[0])
        errors = []
        for k in (0, 10, 20, 30, 40, 45, 49):
            a = codec.decode(r.x1_hat_trace[0][k])
            errors.append(100 * max(np.linalg.norm(a[0:3] - final[0:3]), np.linalg.norm(a[8:11] - final[8:11])))
        print(f"{task} noise {seed}: x1_hat error (cm) at k=0,10,20,30,40,45,49: {np.round(errors, 1)}; "
              f"E_total at k=0,10,20,30,40,49: {np.round(np.asarray(r.energy_trace[0])[[0, 10, 20, 30, 40, 49]], 2)}")
