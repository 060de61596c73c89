"""``energyaction demo`` (``make demo``): the main job with embedded defaults.

Collects (cached) expert demonstrations, pre-trains one unimanual flow-matching policy on the
unimanual tasks (20 demonstrations per task), transfers it to three bimanual tasks with 5 and with
20 demonstrations each, evaluates (25 episodes per cell) the joint baseline, independent
unimanual policies, and full EnergyAction with fixed steps (flow Euler, 50 steps for the composed
field, 20 for the others; eval.methods.FLOW_STEPS) and with Algorithm 1's adaptive step count,
prints the table and writes ``runs/demo/``
(results.json, table.md, table.csv, plots, an energy landscape of a real decision). Every stage
is cached, so a rerun only re-reads results.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Optional, Sequence

from .experiment import ExperimentConfig, run_experiment, stage2_dir

#: Preferred transfer tasks (the first three that are registered are used).
DEMO_BIMANUAL = ("dual_push_buttons", "coordinated_lift_ball", "coordinated_push_box", "handover_item_easy",
                 "bimanual_pick_plate", "coordinated_lift_tray")
DEMO_METHODS = ("joint", "independent", "full", "full_alg1")
#: Worker processes of the demo (both cores of the reference 2-core machine).
DEMO_WORKERS = max(1, min(2, os.cpu_count() or 1))


def demo_config(**overrides) -> ExperimentConfig:
    from . import tasks
    available = set(tasks.names("bimanual"))
    chosen = [t for t in DEMO_BIMANUAL if t in available][:3]
    if len(chosen) < 3:
        chosen += [t for t in tasks.names("bimanual") if t not in chosen][:3 - len(chosen)]
    base = ExperimentConfig(out="runs/demo", cache="runs/cache", bimanual_tasks=chosen, demos=[5, 20], seeds=[0],
                            episodes=25, methods=list(DEMO_METHODS), kind="flow", pretrain_demos=20,
                            pretrain_steps=3000, finetune_steps=600, prior_steps=800, joint_steps=1500,
                            coord_steps=400, batch_size=256, hidden=192, depth=3, workers=DEMO_WORKERS)
    return replace(base, **overrides)


def write_landscape(cfg: ExperimentConfig, out: Path) -> Optional[Path]:
    """Energy landscape (left-arm x/y) of the first decision of the first evaluation episode."""
    from .eval.landscape import decision_landscape
    return decision_landscape(stage2_dir(cfg, cfg.seeds[0], cfg.demos[0]), cfg.bimanual_tasks[0],
                              cfg.eval_seeds(cfg.bimanual_tasks[0])[0], out / "energy_landscape.png", kind=cfg.kind,
                              gamma_max=cfg.gamma_max)


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--out", default="runs/demo", help="output folder (default runs/demo)")
    p.add_argument("--cache", default="runs/cache", help="demonstration cache (default runs/cache)")
    p.add_argument("--episodes", type=int, default=None, help="evaluation episodes per task (default 25)")
    p.add_argument("--seeds", type=int, default=1, help="training seeds (default 1; the study in the README uses 3)")
    p.add_argument("--workers", type=int, default=DEMO_WORKERS, help=f"worker processes (default {DEMO_WORKERS})")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def run(args: argparse.Namespace) -> int:
    over = {"out": args.out, "cache": args.cache, "workers": args.workers, "progress": not args.no_progress,
            "seeds": list(range(int(args.seeds)))}
    if args.episodes is not None:
        over["episodes"] = args.episodes
    cfg = demo_config(**over)
    t0 = time.perf_counter()
    print(f"energyaction demo: pre-train on {len(cfg.unimanual())} unimanual tasks, transfer to "
          f"{', '.join(cfg.bimanual_tasks)} with {' and '.join(map(str, cfg.demos))} demos each, "
          f"{cfg.episodes} episodes per task, {len(cfg.seeds)} training seed(s)")
    summary = run_experiment(cfg, title="energyaction demo")
    out = Path(cfg.out)
    landscape = write_landscape(cfg, out)
    from .viewer.recording import record_demo_gif   # README GIF; a failure only warns
    gif = record_demo_gif(stage2_dir(cfg, cfg.seeds[0], cfg.demos[-1]), cfg.bimanual_tasks[0],
                          cfg.eval_seeds(cfg.bimanual_tasks[0])[0], out / "episode.gif")
    print()
    print(summary["markdown"])
    t = summary["meta"]["timings_s"]
    print("wall time: " + ", ".join(f"{k} {v:.1f}s" for k, v in t.items()) + f" (+ landscape; total "
          f"{time.perf_counter() - t0:.1f}s)")
    print(f"wrote {out}/results.json, table.md, table.csv, success_vs_demos.png, denoising_steps.png"
          + (f", {landscape.name}" if landscape else "") + (f", {gif.name}" if gif else ""))
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = add_arguments(argparse.ArgumentParser(prog="energyaction demo", description=__doc__.split("\n\n")[0]))
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
