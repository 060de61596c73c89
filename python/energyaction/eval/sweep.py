"""Closed-loop sweeps of one method option on tuning seeds (how the defaults were chosen).

``python -m energyaction.eval.sweep --models runs/tune/stage2/seed0_n20 --tasks a,b --method full
--option gamma_max --values 0,0.03,0.1,0.3 --episodes 10 --eval-seed 7000001 --workers 2``

Tuning seeds must differ from the evaluation seeds of the reported tables (``--eval-seed`` here
defaults to 7000001; the study's default is 1000003), so that defaults are never tuned on the
episodes they are ranked on. Prints success and arm-arm collision counts per value and task.
Options: any :class:`energyaction.eval.methods.MethodOptions` field (``gamma_max``, ``steps``,
``k_max``, ``k_min``, ``tau_low_quantile``, ``ee_weight``), or ``d_ee`` / ``d_joint`` / ``joint_mode`` / ``ee_mode`` / ``d_hand``
(coordination parameters).
"""
from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import fields
from typing import Dict, List, Optional, Sequence

_COORD = ("d_ee", "d_joint", "joint_mode", "ee_mode", "d_hand")


def _parse(option: str, text: str):
    if option in ("joint_mode", "ee_mode"):
        return text
    if option in ("steps", "k_max", "k_min"):
        return int(text)
    return float(text)


def run_cell(models_dir: str, method: str, option: str, value, task: str, seeds: Sequence[int],
             fixed: Optional[Dict] = None) -> Dict:
    """Evaluate ``method`` with ``option = value`` (and the ``fixed`` options) on ``task`` over ``seeds``."""
    from ..envs import make_env
    from .. import modelset as M
    from .methods import MethodOptions, build_actor
    from .rollout import evaluate_actor
    chosen = {**(fixed or {}), option: value}
    coord = {k: v for k, v in chosen.items() if k in _COORD}
    opts = MethodOptions(**{k: v for k, v in chosen.items() if k not in _COORD})
    models = M.ModelSet.load(models_dir, coordination=coord)
    eps = evaluate_actor(lambda: make_env(task), build_actor(method, models, opts), seeds)
    steps = [s for e in eps for s in e.steps]
    return {"task": task, "option": option, "value": value, "episodes": len(eps),
            "successes": int(sum(e.success for e in eps)), "collisions": int(sum(e.collided for e in eps)),
            "mean_steps": float(sum(steps) / max(1, len(steps)))}


def sweep(models_dir: str, method: str, option: str, values: Sequence, tasks: Sequence[str], episodes: int,
          eval_seed: int, workers: int = 1, fixed: Optional[Dict] = None) -> List[Dict]:
    from .rollout import evaluation_seeds
    from .methods import MethodOptions
    valid = {f.name for f in fields(MethodOptions)}
    if option not in valid and option not in _COORD:
        raise ValueError(f"option: expected one of {sorted(valid | set(_COORD))}, got {option!r}")
    jobs = []
    for v in values:
        for t in tasks:
            jobs.append((models_dir, method, option, v, t, evaluation_seeds(eval_seed, t, episodes), dict(fixed or {})))
    if workers <= 1:
        return [run_cell(*j) for j in jobs]
    import multiprocessing as mp
    from ..modelset import init_single_core_worker   # one thread per worker, no helper thread
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"), initializer=init_single_core_worker,
                             initargs=([],)) as pool:
        return list(pool.map(run_cell, *zip(*jobs)))


def markdown(rows: Sequence[Dict], method: str) -> str:
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    values = list(dict.fromkeys(r["value"] for r in rows))
    head = f"| {method}: {rows[0]['option']} | " + " | ".join(tasks) + " | mean success % | collision % | mean steps |"
    lines = [head, "|" + "---|" * (len(tasks) + 4)]
    for v in values:
        rs = [r for r in rows if r["value"] == v]
        n = sum(r["episodes"] for r in rs)
        cells = [f"{r['successes']}/{r['episodes']} ({r['collisions']} coll.)" for r in rs]
        lines.append(f"| {v} | " + " | ".join(cells) + f" | {100 * sum(r['successes'] for r in rs) / n:.1f} | "
                     f"{100 * sum(r['collisions'] for r in rs) / n:.1f} | "
                     f"{sum(r['mean_steps'] for r in rs) / len(rs):.1f} |")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m energyaction.eval.sweep", description=__doc__.split("\n\n")[0])
    p.add_argument("--models", required=True)
    p.add_argument("--tasks", required=True)
    p.add_argument("--method", default="full")
    p.add_argument("--option", required=True)
    p.add_argument("--values", required=True)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--eval-seed", type=int, default=7_000_001)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--fixed", default="", help="other options held fixed, e.g. gamma_max=0.1,joint_mode=link_distance")
    p.add_argument("--out", default=None, help="write rows as JSON here (and a .md beside it)")
    a = p.parse_args(argv)

    def compute():
        values = [_parse(a.option, v) for v in a.values.split(",") if v]
        fixed = {}
        for item in [x for x in a.fixed.split(",") if x]:
            k, sep, v = item.partition("=")
            if not sep:
                raise ValueError(f"fixed: expected key=value, got {item!r}")
            fixed[k] = _parse(k, v)
        return sweep(a.models, a.method, a.option, values, [t for t in a.tasks.split(",") if t], a.episodes,
                     a.eval_seed, a.workers, fixed)

    from .report import run_table_tool
    return run_table_tool(compute, lambda rows: markdown(rows, a.method), a.out)


if __name__ == "__main__":
    sys.exit(main())
