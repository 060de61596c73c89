"""Expert success rate of every task and demonstration collection speed.

    python benchmarks/bench_tasks.py [--seeds 20] [--tasks a,b] [--camera-episodes 5] [--image-size 128]

Per task: the scripted expert's success rate over seeds 0..N-1 and episodes per minute (expert
rollout + observations, the work of ``energyaction collect``). Then, for one unimanual and one
bimanual task, collection speed with the six cameras rendered at every keyframe against the same
collection without cameras measured in the same run (ratio = with / without). Cameras need EGL;
without it that part is skipped with the reason.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import _bench  # noqa: F401  (selects the installed package or the development tree)
from energyaction import collect, tasks


def expert_rate(name: str, seeds: int):
    task = tasks.make(name, seed=0)
    ok = 0
    t0 = time.perf_counter()
    for seed in range(seeds):
        task.reset(seed)
        for step in task.expert():
            task.step(step.action, cartesian=step.cartesian)
        ok += task.success()
    minutes = (time.perf_counter() - t0) / 60.0
    return ok / seeds, seeds / minutes


def collect_rate(name: str, episodes: int, cameras, image_size: int) -> float:
    with tempfile.TemporaryDirectory() as d:
        res = collect.collect(name, episodes, 0, os.path.join(d, "demos.h5"), cameras=cameras, image_size=image_size,
                              progress=False)
    return res.episodes_per_minute


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--tasks", default="", help="comma-separated task names (default: all)")
    parser.add_argument("--camera-episodes", type=int, default=5)
    parser.add_argument("--image-size", type=int, default=128)
    args = parser.parse_args(argv)
    print(_bench.describe())
    if _bench.QUICK:  # one seed of one task of each kind, one camera episode
        args.seeds, args.camera_episodes = 1, 1
        args.tasks = args.tasks or "push_button,dual_push_buttons"
    names = [n for n in args.tasks.split(",") if n] or tasks.names()
    print(f"{'task':36s} {'kind':10s} {'success':>8s} {'episodes/min':>13s}")
    worst = 1.0
    for name in names:
        rate, per_min = expert_rate(name, args.seeds)
        worst = min(worst, rate)
        print(f"{name:36s} {tasks.task_class(name).kind:10s} {rate:8.0%} {per_min:13.1f}", flush=True)
    print(f"lowest expert success rate: {worst:.0%} over {args.seeds} seeds")

    try:
        from energyaction import render
        reason = render.egl_unavailable_reason()
    except ImportError as error:
        reason = f"energyaction.render is not available ({error})"
    if reason is not None:
        print(f"camera collection skipped: {reason}")
        return 0
    for name in ("push_button",) if _bench.QUICK else ("push_button", "handover_item_easy"):
        base = collect_rate(name, args.camera_episodes, [], args.image_size)
        cams = collect_rate(name, args.camera_episodes, list(collect.CAMERAS), args.image_size)
        print(f"collect {name}: {base:.1f} episodes/min without cameras, {cams:.1f} with the six "
              f"{args.image_size}x{args.image_size} cameras (ratio {cams / base:.2f})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
