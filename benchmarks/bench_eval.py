"""Evaluation throughput of the demo's tasks: episodes per minute per core, with success and collisions.

Closed-loop evaluation (``energyaction eval``) spends its time in the environment, not the policy:
per decision one ``Task.step`` (the keypose executor: IK, physics until the arms settle, gripper
actions) and one observation; per episode one ``Task.reset``. This benchmark runs the scripted
experts (``Task.expert``) on seeds 0..N-1 of dual_push_buttons, coordinated_lift_ball and
coordinated_push_box and reports, per task:

- success rate and arm-arm collision rate (episodes with any arm-arm contact event), with their
  standard errors, so that executor/physics changes can be checked against the same seeds;
- episodes per minute per core of the *evaluation work* (CPU time of reset + step + observation of
  the benchmark's thread, the expert's own planning excluded), and of the whole expert episode;
- physics steps per keypose and CPU µs per physics step.

``--physics NAME`` picks the measured preset (``energyaction.sim.PHYSICS_PRESETS``: ``default``,
``fast``, ``reference``), ``--set exec.NAME=VALUE`` / ``scene.NAME=VALUE`` overrides single options.
Baselines in the same run (unless ``--no-baseline``): the same episodes under the ``reference``
preset (the settings before the throughput work; the ratio against it is the issue's figure) and,
when another preset is measured, under ``default``. ``--profile FILE`` writes a cProfile of the
measured configuration (sorted by cumulative time).

    python benchmarks/bench_eval.py [--seeds 25] [--tasks a,b] [--physics fast] [--no-baseline] [--profile prof.txt]

(installed package; EA_BENCH_DEV=1: development tree; BENCH_QUICK=1: one seed of one task.)
"""
from __future__ import annotations

import argparse
import cProfile
import io
import math
import os
import pstats
import sys
import time

import _bench  # noqa: F401  (selects the installed package or the development tree)
from energyaction import tasks

DEMO_TASKS = ("dual_push_buttons", "coordinated_lift_ball", "coordinated_push_box")


def parse_overrides(items):
    """``--set`` items ``exec.NAME=VALUE`` / ``scene.NAME=VALUE`` -> (scene options, executor options)."""
    scene, executor = {}, {}
    for item in items:
        key, sep, value = item.partition("=")
        where, dot, name = key.partition(".")
        if not sep or not dot or where not in ("exec", "scene"):
            raise ValueError(f"--set: expected exec.NAME=VALUE or scene.NAME=VALUE, got {item!r}")
        v = float(value) if any(c in value for c in ".e") else int(value)
        (scene if where == "scene" else executor)[name] = v
    return scene, executor


def make_task(name: str, physics: str = "default", overrides=None):
    """A task instance under the physics preset ``physics`` (``sim.PHYSICS_PRESETS``) with
    ``overrides`` = (scene options, executor options) on top, or None."""
    scene, executor = overrides if overrides is not None else ({}, {})
    return tasks.make(name, seed=0, physics=physics, scene_options=scene or None, executor_options=executor or None)


def run_task(task, seeds):
    """Per-episode results of the expert on ``seeds`` with CPU-time accounting."""
    clock = time.thread_time
    out = {"success": [], "collided": [], "keyposes": 0, "steps": 0, "env_cpu": 0.0, "total_cpu": 0.0,
           "phases": [0, 0, 0]}
    for seed in seeds:
        t_start = clock()
        t0 = clock()
        task.reset(seed)
        env = clock() - t0
        collided = False
        for step in task.expert():
            t0 = clock()
            report = task.step(step.action, cartesian=step.cartesian)
            task.observation()
            env += clock() - t0
            collided |= int(report.get("arm_contacts", 0)) > 0
            out["keyposes"] += 1
            out["steps"] += int(report.get("steps", 0))
            for k, n in enumerate(report.get("phase_steps", ())):  # move, settle, gripper
                out["phases"][k] += int(n)
        out["success"].append(bool(task.success()))
        out["collided"].append(collided)
        out["env_cpu"] += env
        out["total_cpu"] += clock() - t_start
    return out


def rate_with_se(flags):
    n = len(flags)
    p = sum(flags) / n
    return p, math.sqrt(max(p * (1 - p), 0.0) / n)


def describe(name, label, r, n):
    s, s_se = rate_with_se(r["success"])
    c, c_se = rate_with_se(r["collided"])
    epm = 60.0 * n / r["env_cpu"]
    epm_all = 60.0 * n / r["total_cpu"]
    spk = r["steps"] / max(r["keyposes"], 1)
    us_step = 1e6 * r["env_cpu"] / max(r["steps"], 1)
    print(f"  {name:22s} {label:9s} success {s:5.0%} ± {s_se:4.0%}  collided {c:5.0%} ± {c_se:4.0%}  "
          f"{epm:7.1f} eval episodes/min/core ({epm_all:6.1f} with the expert's planning)  "
          f"{spk:6.1f} steps/keypose  {us_step:6.0f} µs CPU per step", flush=True)
    if sum(r["phases"]):
        k = max(r["keyposes"], 1)
        print(f"  {'':22s} {'':9s} steps/keypose: move {r['phases'][0] / k:.1f}, settle {r['phases'][1] / k:.1f}, "
              f"gripper {r['phases'][2] / k:.1f}")
    return epm


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=25)
    ap.add_argument("--tasks", default=",".join(DEMO_TASKS))
    ap.add_argument("--no-baseline", action="store_true", help="skip the reference configuration")
    ap.add_argument("--physics", default="default",
                    help="physics preset measured (energyaction.sim.PHYSICS_PRESETS: default, fast, reference)")
    ap.add_argument("--set", action="append", default=[], metavar="exec.NAME=VALUE",
                    help="override an executor (exec.) or physics (scene.) option of the measured configuration")
    ap.add_argument("--profile", default="", help="write a cProfile (cumulative) of the default configuration here")
    args = ap.parse_args(argv)
    print(_bench.describe())
    if args.seeds < 1:
        raise ValueError(f"--seeds: expected >= 1, got {args.seeds}")
    names = [n for n in args.tasks.split(",") if n]
    if _bench.QUICK:
        args.seeds, names = 1, names[:1]
    seeds = list(range(args.seeds))
    overrides = parse_overrides(args.set) if args.set else None
    label = args.physics + ("+set" if overrides else "")
    # same-run baselines on the same seeds: the reference settings (before the throughput work) and,
    # when another preset is measured, the default settings
    baselines = [] if args.no_baseline else [b for b in ("default", "reference") if b != label]
    load0 = os.getloadavg()[0]
    print(f"experts on seeds 0..{args.seeds - 1}; CPU time of this thread (the machine is shared)")
    ratios = []
    profiler = cProfile.Profile() if args.profile else None
    for name in names:
        if profiler:
            profiler.enable()
        r_new = run_task(make_task(name, args.physics, overrides), seeds)
        if profiler:
            profiler.disable()
        epm_new = describe(name, label, r_new, len(seeds))
        for base in baselines:
            epm_base = describe(name, base, run_task(make_task(name, base), seeds), len(seeds))
            print(f"  {name:22s} throughput ratio {label} / {base}: {epm_new / epm_base:.2f}x")
            if base == "reference":
                ratios.append(epm_new / epm_base)
    if ratios:
        print(f"evaluation throughput ratio {label} / reference (min over tasks): {min(ratios):.2f}x (goal >= 3x)")
    if profiler:
        s = io.StringIO()
        pstats.Stats(profiler, stream=s).sort_stats("cumulative").print_stats(40)
        tmp = args.profile + ".tmp"
        with open(tmp, "w") as f:
            f.write(s.getvalue())
        os.replace(tmp, args.profile)
        print(f"profile written to {args.profile}")
    print(f"load average (1 min): {load0:.2f} before, {os.getloadavg()[0]:.2f} after, on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
