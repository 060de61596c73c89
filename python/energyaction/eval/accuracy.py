"""Held-out accuracy of the samplers on composed fields (the measurement behind the step defaults).

``python -m energyaction.eval.accuracy --models runs/x/stage2/seed0_n5 --demos a.h5,b.h5 --skip 5``

For every held-out bimanual demonstration row (the demos after the first ``--skip`` of each task,
which the stage-2 models never saw) it samples the next keypose with each (method, sampler,
steps) and reports, per arm, the median TCP position error against the demonstrated keypose
(cm) and the integration error against a reference solution of the same field from the same
noise (midpoint, 64 steps; cm), plus the field evaluations per action. Noise seeds are fixed, so
the table is reproducible.
"""
from __future__ import annotations

import argparse
import sys
from typing import Dict, List, Optional, Sequence

import numpy as np
from ..defaults import GAMMA_MAX

#: (sampler, steps) pairs measured by default; midpoint costs 2 field evaluations per step.
DEFAULT_GRID = (("flow", 5), ("flow", 10), ("flow", 20), ("flow", 50), ("midpoint", 3), ("midpoint", 5),
                ("midpoint", 10), ("midpoint", 25))
METHODS = ("joint", "independent", "ecompose", "full")
REFERENCE = ("midpoint", 64)


def _field_and_cond(models, method: str, gamma_max: Optional[float]):
    if method == "joint":
        return models.field("joint"), models.joint_cond
    if method in ("independent", "ecompose"):
        return models.composed(with_prior=method == "ecompose"), models.composed_cond
    if method == "full":
        return models.guided(gamma_max=gamma_max), models.guided_cond
    raise ValueError(f"method: expected one of {METHODS}, got {method!r}")


def sampler_accuracy(models, samples: Dict[str, np.ndarray], methods: Sequence[str] = METHODS,
                     grid: Sequence = DEFAULT_GRID, noise_seeds: Sequence[int] = (0, 1),
                     gamma_max: Optional[float] = GAMMA_MAX) -> List[Dict]:
    """Rows ``{method, sampler, steps, evaluations, pos_err_cm, int_err_cm}`` (medians over held-out
    rows, both arms, every noise seed)."""
    from .. import denoise
    from ..action import BimanualCodec
    from ..policies.sampling import run_sampler
    codec = BimanualCodec()
    target = np.asarray(samples["target"], np.float64)
    n = len(target)
    out = []
    for method in methods:
        field, cond_fn = _field_and_cond(models, method, gamma_max)
        cond = np.ascontiguousarray(cond_fn(samples, samples["history"]), dtype=np.float64)
        refs, x0s = [], []
        for seed in noise_seeds:
            x0 = denoise.standard_normal(n, 20, 1000 + int(seed))
            x0s.append(x0)
            r = run_sampler(field, REFERENCE[0], REFERENCE[1], cond=cond, x0=x0)
            refs.append(np.asarray(codec.decode(np.asarray(r.samples))))
        for sampler, steps in grid:
            pos, integ, evals = [], [], 0
            for x0, ref in zip(x0s, refs):
                r = run_sampler(field, sampler, int(steps), cond=cond, x0=x0)
                a = np.asarray(codec.decode(np.asarray(r.samples)))
                evals = int(r.field_evaluations)
                for i in (0, 1):
                    pos.append(np.linalg.norm(a[:, 8 * i:8 * i + 3] - target[:, 8 * i:8 * i + 3], axis=1))
                    integ.append(np.linalg.norm(a[:, 8 * i:8 * i + 3] - ref[:, 8 * i:8 * i + 3], axis=1))
            out.append({"method": method, "sampler": sampler, "steps": int(steps), "evaluations": evals,
                        "pos_err_cm": 100 * float(np.median(np.concatenate(pos))),
                        "int_err_cm": 100 * float(np.median(np.concatenate(integ))), "rows": n})
    return out


def held_out_samples(demo_files: Sequence[str], skip: int) -> Dict[str, np.ndarray]:
    """Samples of every demonstration after the first ``skip`` of each task."""
    from ..train.data import demos_after_per_task, load_samples
    return demos_after_per_task(load_samples(demo_files), skip)


def markdown(rows: Sequence[Dict]) -> str:
    lines = ["| method | sampler | steps | field evals | held-out pos. error (cm) | integration error (cm) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['method']} | {r['sampler']} | {r['steps']} | {r['evaluations']} | "
                     f"{r['pos_err_cm']:.2f} | {r['int_err_cm']:.2f} |")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m energyaction.eval.accuracy", description=__doc__.split("\n\n")[0])
    p.add_argument("--models", required=True, help="stage-2 folder")
    p.add_argument("--demos", required=True, help="comma-separated bimanual demo files")
    p.add_argument("--skip", type=int, required=True, help="demos per task the models were trained on")
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--gamma-max", type=float, default=GAMMA_MAX)
    p.add_argument("--out", default=None, help="write rows as JSON here (and a .md beside it)")
    a = p.parse_args(argv)
    from ..modelset import ModelSet
    from .report import run_table_tool

    def compute():
        models = ModelSet.load(a.models)
        samples = held_out_samples([d for d in a.demos.split(",") if d], a.skip)
        return sampler_accuracy(models, samples, [m for m in a.methods.split(",") if m], gamma_max=a.gamma_max)

    return run_table_tool(compute, markdown, a.out)


if __name__ == "__main__":
    sys.exit(main())
