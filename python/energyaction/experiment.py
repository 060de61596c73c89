"""The paper-style study: collect → pre-train → transfer with N demos → evaluate every method.

``energyaction experiment --tasks a,b --demos 1,5,10,20,100 --seeds 3 --episodes 25 --workers N``

Every artefact is cached under ``--out`` (and demos under ``--cache``), so an interrupted or
extended run (more seeds, more N, more methods) only does what is missing:

    <cache>/demos/<task>_s<collect seed>_n<count>.h5        expert demonstrations
    <out>/stage1/seed<s>/unimanual_<kind>.pt                 stage-1 policies
    <out>/stage2/seed<s>_n<N>/...                            stage-2 models (train/transfer.py)
    <out>/eval/seed<s>_n<N>/<method>__<task>.json            one evaluated cell
    <out>/results.json table.md table.csv *.png              the report

Work is spread over ``workers`` processes phase by phase (collection per task, stage 1 per
(seed, kind), stage 2 per (seed, N), evaluation per cell); each worker uses one thread.
Training seeds vary the network initialisation and minibatches; the demonstrations and the
evaluation episodes (task seeds disjoint from the demonstrations') are the same for every seed.
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from .eval.report import atomic_write

#: Every method the evaluation knows (see energyaction.eval.methods).
ALL_METHODS = ("joint", "independent", "ecompose", "ecompose_temporal", "ecompose_spatial", "full", "full_alg1",
               "full_alg2")
_SWAP = re.compile(r"^full\[(flow|ddpm|ddim)\+(flow|ddpm|ddim)\]$")


def method_kinds(method: str, default_kind: str) -> Tuple[str, str]:
    """(left kind, right kind) a method uses: ``full[ddpm+flow]`` → ("ddpm", "flow")."""
    m = _SWAP.match(method)
    return (m.group(1), m.group(2)) if m else (default_kind, default_kind)


def check_method(method: str) -> str:
    if method not in ALL_METHODS and not _SWAP.match(method):
        raise ValueError(f"methods: unknown method {method!r}; valid: {', '.join(ALL_METHODS)} or full[<L>+<R>] "
                         f"with kinds flow|ddpm|ddim (unimanual kind swap)")
    return method


@dataclass
class ExperimentConfig:
    """Everything a study needs (CLI flags map 1:1 onto these fields)."""

    out: str = "runs/experiment"
    cache: str = "runs/cache"
    bimanual_tasks: List[str] = field(default_factory=list)
    unimanual_tasks: Optional[List[str]] = None   # None: every registered unimanual task
    demos: List[int] = field(default_factory=lambda: [20])
    seeds: List[int] = field(default_factory=lambda: [0])
    episodes: int = 25
    methods: List[str] = field(default_factory=lambda: list(ALL_METHODS))
    kind: str = "flow"
    pretrain_demos: int = 20
    pretrain_steps: int = 3000
    finetune_steps: int = 1000
    prior_steps: int = 1500
    joint_steps: int = 2500
    coord_steps: int = 600
    batch_size: int = 256
    hidden: int = 256
    depth: int = 4
    collect_seed: int = 0
    eval_seed: int = 1_000_003
    workers: int = 1
    device: str = "auto"
    progress: bool = True
    max_keyposes: Optional[int] = None
    steps: Optional[int] = None          # fixed-step sampling steps (None: eval.methods.FLOW_STEPS / kind default)
    gamma_max: Optional[float] = 0.03    # peak coordination guidance (eval.methods.MethodOptions)
    k_max: int = 50                      # step cap of Algorithms 1-2 (eval.methods.FLOW_STEPS)
    #: "module" or "module:function" imported (and called) first in every process, e.g. to
    #: register user-defined tasks ("energyaction.train.synthetic:register_synthetic_tasks").
    setup: List[str] = field(default_factory=list)

    def __post_init__(self):
        from . import policies as P
        run_setup(self.setup)
        if self.kind not in P.KINDS:
            raise ValueError(f"kind: expected one of {P.KINDS}, got {self.kind!r}")
        self.methods = [check_method(m) for m in self.methods]
        if not self.methods:
            raise ValueError("methods: expected at least one method")
        if not self.bimanual_tasks:
            raise ValueError("bimanual_tasks: expected at least one bimanual task")
        if any(int(n) < 1 for n in self.demos) or not self.demos:
            raise ValueError(f"demos: expected positive demonstration counts, got {self.demos}")
        if not self.seeds:
            raise ValueError("seeds: expected at least one training seed")
        for name in ("episodes", "pretrain_demos", "pretrain_steps", "finetune_steps", "prior_steps", "joint_steps",
                     "coord_steps", "batch_size", "hidden", "depth", "workers"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name}: expected >= 1, got {getattr(self, name)}")
        self.demos = sorted({int(n) for n in self.demos})

    # ------------------------------------------------------------------ derived
    @property
    def arm_kinds(self) -> List[str]:
        kinds = [self.kind]
        for m in self.methods:
            for k in method_kinds(m, self.kind):
                if k not in kinds:
                    kinds.append(k)
        return kinds

    def unimanual(self) -> List[str]:
        """Pre-training tasks (an empty list: no pre-training, paper Fig. 4 at 0 tasks)."""
        from . import tasks
        return list(self.unimanual_tasks) if self.unimanual_tasks is not None else tasks.names("unimanual")

    def policy_fields(self) -> Dict:
        return {"network": {"hidden": int(self.hidden), "depth": int(self.depth)}}

    def stage2(self, seed: int):
        from .train.coordination import CoordinationTrainConfig
        from .train.transfer import Stage2Config
        return Stage2Config(finetune_steps=self.finetune_steps, prior_steps=self.prior_steps,
                            joint_steps=self.joint_steps, batch_size=self.batch_size, seed=seed, device=self.device,
                            progress=self.progress and self.workers == 1, arm_kinds=tuple(self.arm_kinds),
                            joint_kind=self.kind, joint="joint" in self.methods,
                            coordination=any(m not in ("joint", "independent", "ecompose") for m in self.methods),
                            calibrate=any(m in ("full_alg1", "full_alg2") for m in self.methods),
                            policy_fields=self.policy_fields(),
                            coord=CoordinationTrainConfig(steps=self.coord_steps, seed=seed))

    def method_options(self):
        from .eval.methods import MethodOptions
        return MethodOptions(steps=self.steps, gamma_max=self.gamma_max, k_max=self.k_max)

    def eval_seeds(self, task: str) -> List[int]:
        """Task seeds of the evaluation episodes (:func:`evaluation_seeds`)."""
        return evaluation_seeds(self.eval_seed, task, self.episodes)


def evaluation_seeds(eval_seed: int, task: str, episodes: int) -> List[int]:
    """Task seeds of ``episodes`` evaluation episodes of ``task``:
    ``episode_seed(eval_seed + crc32(task) % 1000, k)``, a stream disjoint from the
    demonstrations' ``episode_seed(collect_seed, k)``."""
    import zlib
    from .collect import episode_seed
    return [episode_seed(int(eval_seed) + zlib.crc32(task.encode()) % 1000, k) for k in range(int(episodes))]


# ---------------------------------------------------------------------- phases
def demo_path(cache: str, task: str, seed: int, count: int) -> Path:
    return Path(cache) / "demos" / f"{task}_s{seed}_n{count}.h5"


def find_demos(cache: str, task: str, seed: int, count: int) -> Optional[Path]:
    """A cached demo file of ``task`` with at least ``count`` episodes (the smallest such)."""
    best = None
    for p in glob.glob(str(Path(cache) / "demos" / f"{task}_s{seed}_n*.h5")):
        m = re.search(r"_n(\d+)\.h5$", p)
        if m and int(m.group(1)) >= count and (best is None or int(m.group(1)) < best[0]):
            best = (int(m.group(1)), Path(p))
    return best[1] if best else None


def collect_task(task: str, count: int, cache: str, seed: int, progress: bool) -> Dict:
    """Collect (or reuse) ``count`` expert demos of ``task``; returns path and rate."""
    from .collect import collect
    hit = find_demos(cache, task, seed, count)
    if hit is not None:   # keep the run's figures in results.json when resumed (issue 11, item 7)
        from .data import DemoReader
        with DemoReader(str(hit)) as reader:
            info = reader.attrs.get("collect")
        out = {"task": task, "path": str(hit), "cached": True}
        if isinstance(info, dict) and "success_rate" in info:
            out["success_rate"] = info["success_rate"]
        return out
    path = demo_path(cache, task, seed, count)
    path.parent.mkdir(parents=True, exist_ok=True)
    res = collect(task, count, seed, str(path), progress=progress, max_attempts=3 * count + 10)
    return {"task": task, "path": str(path), "cached": False, "success_rate": res.success_rate,
            "seconds": res.seconds, "episodes_per_minute": res.episodes_per_minute}


def _layout(samples):
    from . import tasks
    from .policies.features import ObservationLayout
    return ObservationLayout.from_observation(samples, num_tasks=len(tasks.names()))


def stage1_path(cfg: ExperimentConfig, seed: int, kind: str) -> Path:
    return Path(cfg.out) / "stage1" / f"seed{seed}" / f"unimanual_{kind}.pt"


def stage2_dir(cfg: ExperimentConfig, seed: int, n: int) -> Path:
    return Path(cfg.out) / "stage2" / f"seed{seed}_n{n}"


def eval_path(cfg: ExperimentConfig, seed: int, n: int, method: str, task: str) -> Path:
    return Path(cfg.out) / "eval" / f"seed{seed}_n{n}" / f"{method}__{task}.json"


def run_stage1(cfg: ExperimentConfig, seed: int, kind: str, demo_files: Sequence[str]) -> Dict:
    from .train.data import load_samples
    from .train.loop import TrainConfig
    from .train.stages import checkpoint_done, pretrain_unimanual, untrained_unimanual
    path = stage1_path(cfg, seed, kind)
    if checkpoint_done(path, cfg.pretrain_steps):   # resumed: the checkpoint keeps final_loss and rows
        from .train.checkpoint import load_checkpoint
        extra = load_checkpoint(path).get("extra") or {}
        out = {"seed": seed, "kind": kind, "cached": True}
        out.update({k: extra[k] for k in ("final_loss", "rows") if extra.get(k) is not None})
        if load_checkpoint(path)["config"].get("role") == "untrained":
            out["rows"] = 0
        return out
    t0 = time.perf_counter()
    if not demo_files:     # no pre-training tasks: the arms start from a fresh initialisation
        from . import tasks
        from .policies.features import ObservationLayout
        from .tasks.base import NUM_SLOTS, PROPRIO_DIM, SLOT_FEATURES
        layout = ObservationLayout(NUM_SLOTS, SLOT_FEATURES, PROPRIO_DIM, len(tasks.names()))
        untrained_unimanual(layout, kind, {**cfg.policy_fields(), "init_seed": seed}, path)
        return {"seed": seed, "kind": kind, "cached": False, "seconds": time.perf_counter() - t0, "rows": 0}
    samples = load_samples(demo_files)
    train = TrainConfig(steps=cfg.pretrain_steps, batch_size=cfg.batch_size, seed=seed, device=cfg.device,
                        progress=cfg.progress and cfg.workers == 1, desc=f"pretrain {kind} seed {seed}",
                        warmup=min(200, cfg.pretrain_steps // 10))
    tp = pretrain_unimanual(samples, _layout(samples), kind, {**cfg.policy_fields(), "init_seed": seed}, train, path)
    return {"seed": seed, "kind": kind, "cached": False, "seconds": time.perf_counter() - t0,
            "final_loss": tp.result.final_loss, "rows": int(len(samples["target"]))}


def run_stage2_cell(cfg: ExperimentConfig, seed: int, n: int, demo_files: Sequence[str]) -> Dict:
    from .train.data import first_demos_per_task, load_samples
    from .train.stages import load_policy
    from .train.transfer import run_stage2
    out = stage2_dir(cfg, seed, n)
    if (out / "stage2.json").exists():
        from .data import read_json
        return {"seed": seed, "demos": n, "cached": True, **read_json(out / "stage2.json")}
    t0 = time.perf_counter()
    samples = first_demos_per_task(load_samples(demo_files), n)
    pretrained = {k: load_policy(stage1_path(cfg, seed, k)) for k in cfg.arm_kinds}
    summary = run_stage2(pretrained, samples, _layout(samples), out, cfg.stage2(seed))
    return {"seed": seed, "demos": n, "cached": False, "seconds_total": time.perf_counter() - t0, **summary}


def run_eval_cell(cfg: ExperimentConfig, seed: int, n: int, method: str, task: str) -> Dict:
    from .eval.methods import build_actor
    from .eval.models import ModelSet
    from .eval.rollout import evaluate_actor, record_from_episodes
    path = eval_path(cfg, seed, n, method, task)
    if path.exists():
        from .data import read_json
        return read_json(path)
    from .envs import make_env
    t0 = time.perf_counter()
    models = ModelSet.load(stage2_dir(cfg, seed, n), kinds=method_kinds(method, cfg.kind))
    actor = build_actor(method, models, cfg.method_options())
    episodes = evaluate_actor(lambda: make_env(task, max_keyposes=cfg.max_keyposes), actor, cfg.eval_seeds(task),
                              progress=cfg.progress and cfg.workers == 1, desc=f"{method} {task} n={n} s={seed}")
    rec = record_from_episodes(method, task, n, seed, episodes)
    rec["seconds"] = time.perf_counter() - t0
    atomic_write(path, json.dumps(rec))
    return rec


def run_setup(setup: Sequence[str]) -> None:
    """Import each "module" / "module:function" of ``setup`` and call the function."""
    import importlib
    for entry in setup:
        module, _, func = str(entry).partition(":")
        try:
            mod = importlib.import_module(module)
        except ImportError as e:
            raise ValueError(f"setup: cannot import {module!r} ({e})") from None
        if func:
            fn = getattr(mod, func, None)
            if not callable(fn):
                raise ValueError(f"setup: {module!r} has no function {func!r}")
            fn()


def _init_worker(setup: Sequence[str]):
    import torch
    from .eval import models
    torch.set_num_threads(1)
    models.COMPOSE_PARALLEL = False   # one core per worker: no helper thread in composed fields
    run_setup(setup)


def _map(cfg: ExperimentConfig, fn: Callable, jobs: Sequence[tuple]) -> List:
    """Run ``fn(*job)`` for every job, in ``cfg.workers`` processes when > 1."""
    if cfg.workers <= 1 or len(jobs) <= 1:
        return [fn(*j) for j in jobs]
    import multiprocessing as mp
    with ProcessPoolExecutor(max_workers=min(cfg.workers, len(jobs)), mp_context=mp.get_context("spawn"),
                             initializer=_init_worker, initargs=(list(cfg.setup),)) as pool:
        futures = [pool.submit(fn, *j) for j in jobs]
        return [f.result() for f in futures]


def run_experiment(cfg: ExperimentConfig, log: Callable[[str], None] = print, title: str = "EnergyAction study") -> Dict:
    """Run (or resume) the whole study and write the report into ``cfg.out``."""
    from .eval.report import write_report
    timings: Dict[str, float] = {}
    t_all = time.perf_counter()
    uni = cfg.unimanual()   # may be empty: no pre-training (the arms are trained on the bimanual demos only)

    t0 = time.perf_counter()
    jobs = [(t, cfg.pretrain_demos, cfg.cache, cfg.collect_seed, cfg.progress and cfg.workers == 1) for t in uni]
    jobs += [(t, max(cfg.demos), cfg.cache, cfg.collect_seed, cfg.progress and cfg.workers == 1)
             for t in cfg.bimanual_tasks]
    collected = _map(cfg, collect_task, jobs)
    timings["collect"] = time.perf_counter() - t0
    files = {c["task"]: c["path"] for c in collected}
    log(f"[collect] {len(collected)} demo files ({sum(not c['cached'] for c in collected)} new) "
        f"in {timings['collect']:.1f}s")

    t0 = time.perf_counter()
    s1 = _map(cfg, run_stage1, [(cfg, s, k, [files[t] for t in uni]) for s in cfg.seeds for k in cfg.arm_kinds])
    timings["stage1"] = time.perf_counter() - t0
    log(f"[stage 1] {len(s1)} unimanual policies in {timings['stage1']:.1f}s")

    t0 = time.perf_counter()
    bi_files = [files[t] for t in cfg.bimanual_tasks]
    s2 = _map(cfg, run_stage2_cell, [(cfg, s, n, bi_files) for s in cfg.seeds for n in cfg.demos])
    timings["stage2"] = time.perf_counter() - t0
    log(f"[stage 2] {len(s2)} transfer sets in {timings['stage2']:.1f}s")

    t0 = time.perf_counter()
    cells = [(cfg, s, n, m, t) for s in cfg.seeds for n in cfg.demos for m in cfg.methods for t in cfg.bimanual_tasks]
    records = _map(cfg, run_eval_cell, cells)
    timings["eval"] = time.perf_counter() - t0
    log(f"[eval] {len(records)} cells x {cfg.episodes} episodes in {timings['eval']:.1f}s")
    timings["total"] = time.perf_counter() - t_all
    meta = {"config": asdict(cfg), "timings_s": timings, "collect": collected, "stage1": s1,
            "stage2": [{k: v for k, v in s.items() if k != "config"} for s in s2]}
    summary = write_report(records, cfg.out, meta=meta, title=title)
    return summary


# ---------------------------------------------------------------------- command line
def _int_list(text: str) -> List[int]:
    return [int(v) for v in text.split(",") if v.strip()]


def _str_list(text: str) -> List[str]:
    return [v.strip() for v in text.split(",") if v.strip()]


def add_arguments(p: argparse.ArgumentParser, defaults: Optional[ExperimentConfig] = None) -> argparse.ArgumentParser:
    d = {f.name: getattr(defaults, f.name) for f in fields(ExperimentConfig)} if defaults else \
        {f.name: (f.default_factory() if callable(f.default_factory) else f.default) for f in fields(ExperimentConfig)}
    p.add_argument("--tasks", type=_str_list, default=d["bimanual_tasks"] or None, required=not d["bimanual_tasks"],
                   help="comma-separated bimanual tasks (energyaction.tasks.names('bimanual'))")
    p.add_argument("--unimanual-tasks", type=lambda t: [] if t.strip().lower() == "none" else _str_list(t),
                   default=d["unimanual_tasks"],
                   help="pre-training tasks (default: every unimanual task)")
    p.add_argument("--demos", type=_int_list, default=d["demos"], help="bimanual demos per task, e.g. 1,5,10,20,100")
    p.add_argument("--seeds", type=int, default=len(d["seeds"]), help="number of training seeds (0..S-1)")
    p.add_argument("--episodes", type=int, default=d["episodes"], help="evaluation episodes per task and seed")
    p.add_argument("--methods", type=_str_list, default=d["methods"],
                   help=f"comma-separated: {','.join(ALL_METHODS)}, or full[L+R] (kind swap, e.g. full[ddpm+flow])")
    p.add_argument("--kind", default=d["kind"], choices=["flow", "ddpm", "ddim"], help="arm/joint policy kind")
    p.add_argument("--workers", type=int, default=d["workers"], help="worker processes")
    p.add_argument("--out", default=d["out"], help="output folder (resumable)")
    p.add_argument("--cache", default=d["cache"], help="demonstration cache folder")
    for name in ("pretrain_demos", "pretrain_steps", "finetune_steps", "prior_steps", "joint_steps", "coord_steps",
                 "batch_size", "hidden", "depth", "collect_seed"):
        p.add_argument("--" + name.replace("_", "-"), type=int, default=d[name], help=f"(default {d[name]})")
    p.add_argument("--eval-seed", type=int, default=d["eval_seed"],
                   help=f"base of the evaluation task seeds (default {d['eval_seed']}; tune on another value)")
    p.add_argument("--max-keyposes", type=int, default=d["max_keyposes"], help="episode horizon (default: task's)")
    p.add_argument("--steps", type=int, default=d["steps"], help="fixed-step sampling steps (default: flow 20 joint/independent, 50 composed)")
    p.add_argument("--gamma-max", type=float, default=d["gamma_max"], help=f"peak guidance (default {d['gamma_max']})")
    p.add_argument("--k-max", type=int, default=d["k_max"], help=f"step cap of Alg. 1/2 (default {d['k_max']})")
    p.add_argument("--device", default=d["device"], help="auto (CUDA when available, else CPU) | cpu | cuda")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--setup", type=_str_list, default=d["setup"],
                   help="comma-separated module[:function] to import/call first in every process "
                        "(e.g. to register your own tasks)")
    return p


def config_from_args(args: argparse.Namespace, base: Optional[ExperimentConfig] = None) -> ExperimentConfig:
    kw = asdict(base) if base else {}
    kw.update(out=args.out, cache=args.cache, bimanual_tasks=args.tasks, unimanual_tasks=args.unimanual_tasks,
              demos=args.demos, seeds=list(range(args.seeds)), episodes=args.episodes, methods=args.methods,
              kind=args.kind, workers=args.workers, device=args.device, progress=not args.no_progress,
              max_keyposes=args.max_keyposes, setup=args.setup, steps=args.steps, gamma_max=args.gamma_max,
              k_max=args.k_max, eval_seed=args.eval_seed)
    for name in ("pretrain_demos", "pretrain_steps", "finetune_steps", "prior_steps", "joint_steps", "coord_steps",
                 "batch_size", "hidden", "depth", "collect_seed"):
        kw[name] = getattr(args, name)
    return ExperimentConfig(**kw)


def run(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    summary = run_experiment(cfg)
    print(summary["markdown"])
    print(f"wrote {cfg.out}/results.json, table.md, table.csv, success_vs_demos.png, denoising_steps.png")
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = add_arguments(argparse.ArgumentParser(prog="energyaction experiment", description=__doc__.split("\n")[0]))
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
