"""Run the C++ samplers on exported policies and compositions with each kind's default sampler."""
from __future__ import annotations

from typing import Optional, Sequence, Tuple

import numpy as np

from .base import DenoisingPolicy

#: Sampler preference when kinds are mixed: the most conservative one (most steps) wins.
_RANK = {"flow": 0, "ddim": 1, "ddpm": 2}


def sampler_for(policies: Sequence[DenoisingPolicy]) -> Tuple[str, int, Optional[object]]:
    """(sampler, steps, schedule) for a field built from ``policies``.

    One kind: that kind's default (flow Euler 5, DDIM 50, DDPM 100 steps). Mixed kinds (paper
    Table 4): the sampler of the kind with the most default steps (DDPM > DDIM > flow), on the
    schedule of the first policy of that kind; every field is valid in every sampler through the
    common frame."""
    if not policies:
        raise ValueError("policies: expected at least one policy")
    best = max(policies, key=lambda p: _RANK[p.default_sampler()[0]])
    name, steps = best.default_sampler()
    return name, steps, (best.config.schedule() if name != "flow" else None)


def run_sampler(field, sampler: str, steps: int, *, schedule=None, cond=None, x0=None, seed: int = 0,
                use_condition: bool = True, eta: float = 0.0, return_trajectory: bool = False):
    """``energyaction.denoise.sample_<sampler>`` on ``field``; returns its ``SampleResult``."""
    from .. import denoise
    if sampler == "flow":
        return denoise.sample_flow(field, steps, cond=cond, x0=x0, seed=seed, use_condition=use_condition,
                                   return_trajectory=return_trajectory)
    if sampler == "midpoint":
        return denoise.sample_flow_midpoint(field, steps, cond=cond, x0=x0, seed=seed, use_condition=use_condition,
                                            return_trajectory=return_trajectory)
    if schedule is None:
        raise ValueError(f"schedule: the {sampler} sampler needs a DiffusionSchedule")
    if sampler == "ddim":
        return denoise.sample_ddim(field, schedule, steps, eta=eta, cond=cond, x0=x0, seed=seed,
                                   use_condition=use_condition, return_trajectory=return_trajectory)
    if sampler == "ddpm":
        return denoise.sample_ddpm(field, schedule, steps, cond=cond, x0=x0, seed=seed, use_condition=use_condition,
                                   return_trajectory=return_trajectory)
    raise ValueError(f"sampler: expected 'flow', 'midpoint', 'ddim' or 'ddpm', got {sampler!r}")


def sample_policy(policy: DenoisingPolicy, cond: Optional[np.ndarray] = None, num_samples: Optional[int] = None,
                  seed: int = 0, steps: Optional[int] = None, field=None):
    """Sample ``policy`` with its default sampler in C++ (``field``: a cached ``policy.export()``).

    cond (B, cond_dim) for conditional policies (None: condition dropped); returns SampleResult."""
    name, default_steps = policy.default_sampler()
    field = field if field is not None else policy.export()
    from .. import denoise
    use = cond is not None and policy.config.cond_dim > 0
    rows = int(np.asarray(cond).shape[0]) if use else int(num_samples or 1)
    x0 = denoise.standard_normal(rows, policy.config.dim, seed)
    schedule = policy.config.schedule() if name != "flow" else None
    eta = getattr(policy.config, "eta", 0.0)
    return run_sampler(field, name, int(steps or default_steps), schedule=schedule, cond=cond, x0=x0, seed=seed,
                       use_condition=use, eta=eta)
