"""Evaluation throughput of the experiment backends: cells per minute with 1 and 2 local workers
on the process pool and on Ray (a local loopback cluster), same run, same cells.

A tiny study on the kinematic stand-in tasks is trained once (serially); then, for every
(backend, workers) and repeat, its models are copied into a fresh output folder and only the
evaluation cells run (``energyaction.backends.execute`` on the experiment's graph). Reported:
cells per minute including the backend's start-up (the pool's spawned processes, Ray's cluster
start), the same without Ray's ``ray.init`` time, and the ratio Ray / pool at equal workers. The
machine's load average is printed with every measurement (the development machine is shared).

    python benchmarks/bench_backends.py [--cells-per-task 4] [--episodes 6] [--repeats 2]
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import _bench  # noqa: F401  (selects the installed package or the development tree)


def _study(root: Path, episodes: int, methods, seeds):
    from energyaction.experiment import ExperimentConfig
    return ExperimentConfig(out=str(root), cache=str(root.parent / "cache"), bimanual_tasks=["synthetic_bimanual_pick"],
                            unimanual_tasks=["synthetic_pick"], demos=[4], seeds=list(seeds), episodes=episodes,
                            methods=list(methods), pretrain_demos=6, pretrain_steps=60, finetune_steps=40,
                            prior_steps=40, joint_steps=40, coord_steps=40, batch_size=32, hidden=48, depth=2,
                            progress=False, setup=["energyaction.train.synthetic:register_synthetic_tasks"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=6, help="episodes per cell (default 6)")
    ap.add_argument("--seeds", type=int, default=2, help="training seeds (cells = seeds x methods)")
    ap.add_argument("--methods", default="independent,ecompose,full,full_alg2", help="evaluated methods")
    ap.add_argument("--repeats", type=int, default=2, help="repeats per configuration (default 2)")
    ap.add_argument("--workers", default="1,2", help="worker counts (default 1,2)")
    args = ap.parse_args(argv)
    from energyaction import backends as B
    from energyaction import experiment as E
    from energyaction.modelset import init_single_core_worker
    from energyaction.train.synthetic import register_synthetic_tasks
    register_synthetic_tasks()
    if not B.ray_available():
        print("ray is not installed (pip install '.[ray]'): nothing to compare")
        return 1
    tmp = Path(tempfile.mkdtemp(prefix="bench_backends_"))
    try:
        base = _study(tmp / "base", args.episodes, args.methods.split(","), range(args.seeds))
        t0 = time.perf_counter()
        E.run_experiment(base, log=lambda s: None)
        print(f"trained the models and evaluated once (serial) in {time.perf_counter() - t0:.0f}s; "
              f"{len(base.methods) * len(base.seeds)} cells x {base.episodes} episodes per measurement")
        configs = [(b, int(w)) for w in args.workers.split(",") for b in ("process", "ray")]
        rows = {c: [] for c in configs}
        for rep in range(args.repeats):
            for backend, workers in configs:
                out = tmp / f"{backend}{workers}_{rep}"
                for part in ("stage1", "stage2"):
                    shutil.copytree(Path(base.out) / part, out / part)
                cfg = _study(out, base.episodes, base.methods, base.seeds)
                graph = E.build_graph(cfg)
                done = E._cached_units(cfg, graph)
                cells = [u.key for u in graph if u.key not in done]
                assert cells and all(k.startswith("eval/") for k in cells), cells
                load = os.getloadavg()[0]
                t_init = 0.0
                t0 = time.perf_counter()
                if backend == "ray":
                    B.start_local_ray(workers)
                    t_init = time.perf_counter() - t0
                try:
                    B.execute(graph, backend, workers, done=done, initializer=init_single_core_worker,
                              initargs=(list(cfg.setup),))
                finally:
                    if backend == "ray":
                        import ray
                        ray.shutdown()
                wall = time.perf_counter() - t0
                rows[(backend, workers)].append((len(cells), wall, t_init, load))
                print(f"  {backend:<7} workers={workers} repeat {rep}: {len(cells)} cells in {wall:6.1f}s "
                      f"(ray.init {t_init:4.1f}s) = {60 * len(cells) / wall:5.1f} cells/min; load {load:.1f}")
        print("\n| backend | workers | cells/min (incl. start) | cells/min (excl. ray.init) | vs pool |")
        print("|---|---|---|---|---|")
        med = {}
        for (backend, workers), rs in rows.items():
            med[(backend, workers)] = statistics.median(60 * n / w for n, w, _, _ in rs)
            excl = statistics.median(60 * n / (w - i) for n, w, i, _ in rs)
            ratio = med[(backend, workers)] / med[("process", workers)]
            print(f"| {backend} | {workers} | {med[(backend, workers)]:.1f} | {excl:.1f} | {ratio:.2f} |")
        loads = [r[3] for v in rows.values() for r in v]
        print(f"\nmedian of {args.repeats} repeats; load average (1 min) {min(loads):.1f} to {max(loads):.1f} "
              f"on {os.cpu_count()} cores")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
