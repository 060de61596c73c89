"""``energyaction eval``: evaluate trained stage-2 models in closed loop on bimanual tasks.

    energyaction eval --models runs/n20 --tasks coordinated_lift_ball --methods joint,full,full_alg1 \\
        --episodes 25 --out runs/n20/eval

Writes one JSON record per (method, task) and the report (results.json, table.md, table.csv,
plots) into ``--out``; prints the table, its rows in the order of ``--methods``. The demonstration
count of each task column and the training seed come from the models' ``stage2.json`` (``--demos``
/ ``--seed`` override them). A kind swap ``full[L+R]`` loads the arm kinds its name says.
Python: :func:`energyaction.eval.evaluate` (the same call).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Optional, Sequence

from ..defaults import FLOW_STEPS, GAMMA_MAX


def _list(text: str):
    return [v.strip() for v in text.split(",") if v.strip()]


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--models", required=True, help="stage-2 folder (energyaction train --stage 2 --out ...)")
    p.add_argument("--tasks", type=_list, required=True, help="comma-separated bimanual tasks")
    p.add_argument("--methods", type=_list, default=["joint", "independent", "full", "full_alg1"],
                   help="comma-separated methods (see energyaction.eval.methods; full[L+R] for a kind swap)")
    p.add_argument("--kind", default="flow", choices=["flow", "ddpm", "ddim"], help="arm kind of the methods")
    p.add_argument("--episodes", type=int, default=25, help="episodes per task (default 25)")
    p.add_argument("--eval-seed", type=int, default=1_000_003, help="seed of the evaluation task seeds")
    p.add_argument("--demos", type=int, default=None,
                   help="label: demonstrations per task the models saw (default: from <models>/stage2.json)")
    p.add_argument("--seed", type=int, default=None,
                   help="label: training seed of the models (default: from <models>/stage2.json)")
    p.add_argument("--max-keyposes", type=int, default=None, help="episode horizon (default: the task's)")
    p.add_argument("--physics", default="default",
                   help="physics preset of the episodes (energyaction.sim.PHYSICS_PRESETS: default, fast, reference; "
                        "fast: ~3x the episodes per minute, for quick loops, not for reported tables)")
    p.add_argument("--steps", type=int, default=None,
                   help="fixed-step sampling steps (default: flow 20 joint/independent, 50 composed; else kind's)")
    p.add_argument("--gamma-max", type=float, default=GAMMA_MAX, help=f"peak coordination guidance (default {GAMMA_MAX})")
    p.add_argument("--k-max", type=int, default=FLOW_STEPS["composed"],
                   help=f"step cap of Algorithms 1-2 (default {FLOW_STEPS['composed']})")
    p.add_argument("--k-min", type=int, default=None,
                   help="fewest steps of Algorithms 1-2 (default: energyaction.defaults.ALG_K_MIN; 1 is the paper's)")
    p.add_argument("--prior-until", type=float, default=None,
                   help="composed methods use the bimanual prior for s <= this (default: energyaction.defaults.PRIOR_UNTIL)")
    p.add_argument("--ee-weight", type=float, default=None,
                   help="fixed guidance weight of the hand-clearance term E_ee (default: energyaction.defaults.EE_WEIGHT)")
    p.add_argument("--d-ee", type=float, default=None,
                   help="end-effector safety distance of E_ee, m (default: energy module's, 0.15)")
    p.add_argument("--d-joint", type=float, default=None,
                   help="joint-space safety distance of E_joint, rad (default: energy module's, 0.12)")
    p.add_argument("--uniform-weights", action="store_true", help="uniform coordination weights (no trained MLP)")
    p.add_argument("--out", default=None, help="output folder (default <models>/eval, <models>/eval-physics-<name> "
                                                "for another --physics)")
    p.add_argument("--no-progress", action="store_true")
    return p


def run(args: argparse.Namespace) -> int:
    from .api import evaluate
    # records of another physics preset do not overwrite the default ones
    default_out = "eval" if args.physics == "default" else f"eval-physics-{args.physics}"
    out = Path(args.out or Path(args.models) / default_out)
    if not Path(args.models).is_dir():
        raise ValueError(f"--models: {args.models} is not a stage-2 folder (energyaction train --stage 2 --out ...)")
    coordination = {k: v for k, v in (("d_ee", args.d_ee), ("d_joint", args.d_joint)) if v is not None}
    summary = evaluate(args.models, list(dict.fromkeys(args.methods)), args.tasks, args.episodes, kind=args.kind,
                       eval_seed=args.eval_seed, steps=args.steps, gamma_max=args.gamma_max, k_max=args.k_max,
                       learned_weights=not args.uniform_weights, coordination=coordination, ee_weight=args.ee_weight,
                       k_min=args.k_min, prior_until=args.prior_until,
                       max_keyposes=args.max_keyposes, physics=args.physics, demos=args.demos, seed=args.seed, out=out,
                       progress=not args.no_progress)
    print(summary["markdown"])
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = add_arguments(argparse.ArgumentParser(prog="energyaction eval", description=__doc__.split("\n")[0]))
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
