"""The paper-style study: collect → pre-train → transfer with N demos → evaluate every method.

``energyaction experiment --tasks a,b --demos 1,5,10,20,100 --seeds 3 --episodes 25 --workers N``

Every artefact is cached under ``--out`` (and demos under ``--cache``), so an interrupted or
extended run (more seeds, more N, more methods) only does what is missing:

    <cache>/demos/<task>_s<collect seed>_n<count>.h5        expert demonstrations
    <out>/stage1/seed<s>/unimanual_<kind>.pt                 stage-1 policies
    <out>/stage2/seed<s>_n<N>/...                            stage-2 models (train/transfer.py)
    <out>/eval/seed<s>_n<N>/<method>__<task>.json            one evaluated cell
    <out>/results.json table.md table.csv *.png              the report

The work is a dependency graph of units (collection per task, stage 1 per (seed, kind), stage 2
per (seed, N), evaluation per cell; :func:`build_graph`, :mod:`energyaction.backends`) run in this
process (``--workers 1``), on ``--workers`` local processes, or on a Ray cluster
(``--backend ray [--ray-address ADDR]``); a unit starts as soon as its inputs exist and each
worker uses one thread. ``--dry-run`` lists the units that would run with their estimated cost.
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
from collections import OrderedDict
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

from . import methods as method_registry
from .defaults import FLOW_STEPS, GAMMA_MAX
from .backends import run_setup
from .config import dataclass_from_mapping, read_config_file
from .eval.rollout import evaluation_seeds
from .methods import check_method, method_kinds
from .modelset import init_single_core_worker

#: Every method the evaluation knows, in table order (the registry: energyaction.methods).
ALL_METHODS = method_registry.names()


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
    methods: List[str] = field(default_factory=lambda: list(method_registry.names()))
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
    #: "local" (serial for workers == 1, else a process pool) or "ray" (energyaction.backends).
    backend: str = "local"
    ray_address: Optional[str] = None    # existing Ray cluster ("host:port" / "auto"); None: local loopback one
    #: Where cell records live and what counts as done: None (a directory, backends.LocalStore on
    #: ``out``) or "module:callable" called with ``out`` (backends.load_store). Model files are
    #: files under ``out`` either way (a directory every worker sees).
    store: Optional[str] = None
    device: str = "auto"
    progress: bool = True
    max_keyposes: Optional[int] = None
    #: Physics preset of the evaluation episodes (energyaction.sim.PHYSICS_PRESETS); cells of a
    #: preset other than "default" are stored apart (eval/seed<s>_n<N>/physics-<name>/).
    physics: str = "default"
    steps: Optional[int] = None          # fixed-step sampling steps (None: eval.methods.FLOW_STEPS / kind default)
    gamma_max: Optional[float] = GAMMA_MAX  # peak coordination guidance (energyaction.defaults)
    k_max: int = FLOW_STEPS["composed"]  # step cap of Algorithms 1-2 (energyaction.defaults)
    k_min: Optional[int] = None          # fewest steps of Algorithms 1-2 (None: energyaction.defaults.ALG_K_MIN)
    prior_until: Optional[float] = None  # prior interval of the composed methods (None: energyaction.defaults.PRIOR_UNTIL)
    ee_weight: Optional[float] = None    # fixed guidance weight of the ee term (None: energyaction.defaults.EE_WEIGHT)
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
        if self.backend not in ("local", "ray"):
            raise ValueError(f"backend: expected 'local' or 'ray', got {self.backend!r}")
        if self.backend == "ray":
            from .backends import ray_available
            if not ray_available():
                raise ValueError("backend: 'ray' needs the ray package: pip install '.[ray]' (or pip install ray)")
        elif self.ray_address:
            raise ValueError("ray_address: only used with backend='ray'")
        from .sim import physics_preset
        physics_preset(self.physics)  # ValueError naming physics and the presets
        artefact_store(self)   # fails early on a bad plug-in

    @property
    def unit_progress(self) -> bool:
        """Per-unit progress bars (only when every unit runs in this process)."""
        return bool(self.progress and self.workers == 1 and self.backend == "local")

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
        specs = [method_registry.get(m) for m in self.methods]
        return Stage2Config(finetune_steps=self.finetune_steps, prior_steps=self.prior_steps,
                            joint_steps=self.joint_steps, batch_size=self.batch_size, seed=seed, device=self.device,
                            progress=self.unit_progress, arm_kinds=tuple(self.arm_kinds),
                            joint_kind=self.kind, joint=any(s.needs_joint for s in specs),
                            coordination=any(s.needs_coordination for s in specs),
                            calibrate=any(s.needs_calibration for s in specs),
                            policy_fields=self.policy_fields(),
                            coord=CoordinationTrainConfig(steps=self.coord_steps, seed=seed))

    def method_options(self):
        from .eval.methods import MethodOptions
        extra = {} if self.ee_weight is None else {"ee_weight": self.ee_weight}
        if self.k_min is not None:
            extra["k_min"] = self.k_min
        if self.prior_until is not None:
            extra["prior_until"] = self.prior_until
        return MethodOptions(steps=self.steps, gamma_max=self.gamma_max, k_max=self.k_max, **extra)

    def eval_seeds(self, task: str) -> List[int]:
        """Task seeds of the evaluation episodes (:func:`evaluation_seeds`)."""
        return evaluation_seeds(self.eval_seed, task, self.episodes)


def load_experiment_config(path, **overrides):
    """:class:`ExperimentConfig` from a config file (:func:`energyaction.config.read_config_file`;
    ``seeds`` may be a count); ``overrides`` replace file values."""
    data = dict(read_config_file(path))
    data.update(overrides)
    if isinstance(data.get("seeds"), int) and not isinstance(data.get("seeds"), bool):
        if data["seeds"] < 1:
            raise ValueError(f"seeds: expected a positive count or a list of seeds, got {data['seeds']}")
        data["seeds"] = list(range(data["seeds"]))
    try:
        return dataclass_from_mapping(ExperimentConfig, data)
    except ValueError as e:
        raise ValueError(f"{e} (config {path})") from None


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
    return Path(cfg.out) / eval_key(seed, n, method, task, cfg.physics)


def run_stage1(cfg: ExperimentConfig, seed: int, kind: str, demo_files: Sequence[str]) -> Dict:
    from .train.data import first_demos_per_task, load_samples
    from .train.loop import TrainConfig
    from .train.stages import checkpoint_done, pretrain_unimanual, untrained_unimanual
    path = stage1_path(cfg, seed, kind)
    if checkpoint_done(path, cfg.pretrain_steps):   # resumed: the checkpoint keeps final_loss and rows
        from .checkpoint import load_checkpoint
        ck = load_checkpoint(path)
        check_stage1_settings(cfg, path, ck)
        extra = ck.get("extra") or {}
        out = {"seed": seed, "kind": kind, "cached": True}
        out.update({k: extra[k] for k in ("final_loss", "rows") if extra.get(k) is not None})
        if ck["config"].get("role") == "untrained":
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
    # The cache may hold more demonstrations per task than asked for (a file with at least that many).
    samples = first_demos_per_task(load_samples(demo_files), cfg.pretrain_demos)
    train = TrainConfig(steps=cfg.pretrain_steps, batch_size=cfg.batch_size, seed=seed, device=cfg.device,
                        progress=cfg.unit_progress, desc=f"pretrain {kind} seed {seed}",
                        warmup=min(200, cfg.pretrain_steps // 10))
    tp = pretrain_unimanual(samples, _layout(samples), kind, {**cfg.policy_fields(), "init_seed": seed}, train, path,
                            extra={"pretrain_demos": int(cfg.pretrain_demos)})
    return {"seed": seed, "kind": kind, "cached": False, "seconds": time.perf_counter() - t0,
            "final_loss": tp.result.final_loss, "rows": int(len(samples["target"]))}


#: Stage2Config fields that decide the trained weights: a stage-2 folder trained with other values
#: is an error, never silently reused (adding models to it, e.g. the joint policy, is fine).
STAGE2_TRAINING_FIELDS = ("finetune_steps", "prior_steps", "joint_steps", "batch_size", "lr", "finetune_lr", "seed",
                          "prior_kind", "joint_kind", "policy_fields", "coord", "calibration_samples", "q_low", "q_high")


def _settings_mismatch(where: Path, differences: Mapping[str, Tuple[object, object]]) -> ValueError:
    diff = "; ".join(f"{k}: trained with {a!r}, this run asks {b!r}" for k, (a, b) in differences.items())
    return ValueError(f"out: {where} was trained with other settings ({diff}); use another --out for these settings "
                      f"or remove that folder")


def check_stage1_settings(cfg: ExperimentConfig, path: Path, checkpoint: Optional[Mapping] = None) -> None:
    """ValueError when the stage-1 checkpoint ``path`` (already loaded: ``checkpoint``) has another
    network size than ``cfg``, or was pre-trained on another number of demonstrations per task
    (recorded since this check)."""
    from .checkpoint import load_checkpoint
    ck = checkpoint if checkpoint is not None else load_checkpoint(path)
    network = ((ck["config"].get("policy") or {}).get("network") or {})
    want = cfg.policy_fields()["network"]
    diff = {k: (network.get(k), v) for k, v in want.items() if k in network and network.get(k) != v}
    stored = (ck.get("extra") or {}).get("pretrain_demos")
    if stored is not None and int(stored) != int(cfg.pretrain_demos):
        diff["pretrain_demos"] = (int(stored), int(cfg.pretrain_demos))
    if diff:
        raise _settings_mismatch(path, diff)


def check_stage2_settings(cfg: ExperimentConfig, seed: int, n: int) -> None:
    """ValueError when the stage-2 folder of (seed, n) holds a ``stage2.json`` trained with other
    :data:`STAGE2_TRAINING_FIELDS` than ``cfg`` asks for."""
    out = stage2_dir(cfg, seed, n)
    if not (out / "stage2.json").exists():
        return
    from .data import read_json
    from .train.transfer import _jsonable
    stored = read_json(out / "stage2.json").get("config") or {}
    want = json.loads(json.dumps(_jsonable(asdict(cfg.stage2(seed)))))
    diff = {k: (stored[k], want[k]) for k in STAGE2_TRAINING_FIELDS if k in stored and stored[k] != want[k]}
    if diff:
        raise _settings_mismatch(out, diff)


def stage2_done(cfg: ExperimentConfig, seed: int, n: int) -> bool:
    """The stage-2 folder holds everything ``cfg``'s methods need: its summary, the joint policy
    when ``joint`` is evaluated, the coordination weights when a guided method is, the Algorithm
    1-2 thresholds when one of those is. A folder trained for other methods lacks some of them;
    the next run adds them, reusing every trained model (before, a guided method evaluated on such a
    folder silently ran with uniform coordination weights)."""
    out = stage2_dir(cfg, seed, n)
    if not (out / "stage2.json").exists():
        return False
    check_stage2_settings(cfg, seed, n)
    need = cfg.stage2(seed)
    if need.joint and not (out / "joint.pt").exists():
        return False
    if not (need.coordination or need.calibrate):
        return True
    from .data import read_json
    calib = read_json(out / "calibration.json") if (out / "calibration.json").exists() else {}
    if need.coordination and not ((out / "coord_weights.pt").exists() and "weights" in calib):
        return False
    return not need.calibrate or "tau_low" in calib


def run_stage2_cell(cfg: ExperimentConfig, seed: int, n: int, demo_files: Sequence[str]) -> Dict:
    from .train.data import first_demos_per_task, load_samples
    from .policies.trained import load_policy
    from .train.transfer import run_stage2
    out = stage2_dir(cfg, seed, n)
    if stage2_done(cfg, seed, n):
        from .data import read_json
        return {"seed": seed, "demos": n, "cached": True, **read_json(out / "stage2.json")}
    t0 = time.perf_counter()
    samples = first_demos_per_task(load_samples(demo_files), n)
    pretrained = {k: load_policy(stage1_path(cfg, seed, k)) for k in cfg.arm_kinds}
    summary = run_stage2(pretrained, samples, _layout(samples), out, cfg.stage2(seed))
    return {"seed": seed, "demos": n, "cached": False, "seconds_total": time.perf_counter() - t0, **summary}


def artefact_store(cfg: ExperimentConfig):
    """The :class:`~energyaction.backends.Store` of ``cfg.out`` (``cfg.store``)."""
    from .backends import load_store
    return load_store(cfg.store, cfg.out)


def eval_key(seed: int, n: int, method: str, task: str, physics: str = "default") -> str:
    """Store key of one evaluated cell (relative to ``cfg.out``); cells under a physics preset other
    than "default" live in a folder of their own, next to the default cells of the same models."""
    where = f"eval/seed{seed}_n{n}" + ("" if physics == "default" else f"/physics-{physics}")
    return f"{where}/{method}__{task}.json"


#: Test hook: "<unit key>@<marker file>" makes the first attempt of that unit's worker exit
#: abruptly mid-evaluation (the marker, created exclusively, makes the retry run normally).
FAULT_ENV = "ENERGYACTION_FAULT_KILL_UNIT"


def _fault_injected(key: str) -> bool:
    target, _, marker = os.environ.get(FAULT_ENV, "").partition("@")
    if target != key or not marker:
        return False
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return False
    return True


def eval_signature(cfg: ExperimentConfig, method: str, task: str) -> str:
    """Hash of everything an evaluated cell depends on besides the models: the method options,
    the evaluation seeds, the horizon, the arm kind and the sandbox's coordination settings. A
    cached record with another signature (or none) is evaluated again, so changing e.g.
    ``--ee-weight`` or ``--episodes`` in the same ``--out`` never returns stale numbers."""
    import hashlib
    from .modelset import SANDBOX_COORDINATION
    what = {"options": asdict(cfg.method_options()), "seeds": list(cfg.eval_seeds(task)), "method": method,
            "max_keyposes": cfg.max_keyposes, "kind": cfg.kind, "coordination": dict(SANDBOX_COORDINATION)}
    if cfg.physics != "default":  # only then: the signatures of default cells stay what they were
        what["physics"] = cfg.physics
    return hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _read_eval_record(store, key: str, signature: str) -> Optional[Dict]:
    """The cached record of ``key`` when it exists and was made with ``signature``, else None."""
    if not store.exists(key):
        return None
    try:
        rec = json.loads(store.read_bytes(key))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        from .errors import FileFormatError
        raise FileFormatError(f"{key}: not a valid evaluation record ({exc})") from None
    return rec if isinstance(rec, dict) and rec.get("signature") == signature else None


#: Models of the (seed, N) folders evaluated last in this process, by (folder, arm kinds, file stamps):
#: a worker evaluates a folder's cells (methods x tasks) one after another, and loading and
#: verifying the checkpoints cost about 0.3-0.7 s per cell. The C++ fields built from them give
#: the same actions in every cell (they hold no state that changes results).
_LOADED_MODELS: "OrderedDict[tuple, object]" = OrderedDict()
_LOADED_MODELS_MAX = 4


def loaded_models(folder, kinds):
    """``ModelSet.load(folder, kinds=kinds)``, reused while none of the folder's files changed."""
    from .modelset import ModelSet
    folder = Path(folder).resolve()
    stamp = tuple(sorted((p.name, p.stat().st_mtime_ns, p.stat().st_size) for p in folder.iterdir() if p.is_file()))
    key = (str(folder), tuple(kinds), stamp)
    if key in _LOADED_MODELS:
        _LOADED_MODELS.move_to_end(key)
        return _LOADED_MODELS[key]
    models = ModelSet.load(folder, kinds=kinds)
    _LOADED_MODELS[key] = models
    while len(_LOADED_MODELS) > _LOADED_MODELS_MAX:
        _LOADED_MODELS.popitem(last=False)
    return models


def run_eval_cell(cfg: ExperimentConfig, seed: int, n: int, method: str, task: str) -> Dict:
    from .eval.methods import build_actor
    from .eval.rollout import evaluate_actor, record_from_episodes
    store, key = artefact_store(cfg), eval_key(seed, n, method, task, cfg.physics)
    signature = eval_signature(cfg, method, task)
    cached = _read_eval_record(store, key, signature)
    if cached is not None:
        return cached
    from .envs import make_env
    t0 = time.perf_counter()
    models = loaded_models(stage2_dir(cfg, seed, n), method_kinds(method, cfg.kind))
    actor = build_actor(method, models, cfg.method_options())
    make = lambda: make_env(task, max_keyposes=cfg.max_keyposes, physics=cfg.physics)  # noqa: E731
    seeds = cfg.eval_seeds(task)
    if _fault_injected(key):   # die half-way through the cell, as a killed worker would
        evaluate_actor(make, actor, seeds[:max(1, len(seeds) // 2)])
        os._exit(3)
    episodes = evaluate_actor(make, actor, seeds, progress=cfg.unit_progress, desc=f"{method} {task} n={n} s={seed}")
    rec = record_from_episodes(method, task, n, seed, episodes)
    rec["seconds"] = time.perf_counter() - t0
    rec["signature"] = signature
    store.write_bytes(key, json.dumps(rec).encode())
    return rec


# ---------------------------------------------------------------------- work graph
#: Cost model of the dry run and the progress bar's ETA: seconds of one core on the 2-core
#: development machine (docs/results phase timings): a training step at the reference size
#: (batch 256, hidden 192, depth 3; scaled by batch x hidden^2 x depth), one evaluation episode
#: (per task in :data:`EVAL_EPISODE_S`, else ``eval_episode_s``; composed adaptive methods
#: x 1.15), one demonstration episode, and fixed per-unit overheads (process start, imports,
#: model loading).
COST_MODEL = {"train_step_s": 0.04, "eval_episode_s": 2.0, "adaptive_factor": 1.15, "collect_episode_s": 1.0,
              "unit_overhead_s": 3.0, "calibration_s": 2.0}
#: Seconds per evaluation episode and task (docs/results/study_13_tasks: joint, independent and
#: full at N = 20, two workers on the 2-core machine).
EVAL_EPISODE_S = {"dual_push_buttons": 1.19, "coordinated_lift_ball": 1.58, "coordinated_push_box": 1.63,
                  "handover_item_easy": 1.67, "handover_item": 3.45, "coordinated_lift_tray": 3.41,
                  "bimanual_pick_plate": 1.26, "bimanual_pick_laptop": 1.87, "bimanual_straighten_rope": 4.0,
                  "coordinated_put_item_in_drawer": 3.17, "coordinated_put_bottle_in_fridge": 3.23,
                  "coordinated_take_tray_out_of_oven": 9.84, "bimanual_sweep_to_dustpan": 3.55}


def _train_scale(cfg: ExperimentConfig) -> float:
    return (cfg.batch_size / 256) * (cfg.hidden / 192) ** 2 * (cfg.depth / 3)


def _stage2_steps(cfg: ExperimentConfig) -> int:
    s2 = cfg.stage2(0)
    return (2 * len(cfg.arm_kinds) * cfg.finetune_steps + cfg.prior_steps + (cfg.joint_steps if s2.joint else 0)
            + (cfg.coord_steps if s2.coordination else 0))


def unit_cost_s(cfg: ExperimentConfig, phase: str, count: int = 0, method: str = "", task: str = "") -> float:
    """Estimated seconds of one unit (:data:`COST_MODEL`): ``collect`` of ``count`` episodes,
    ``stage1``, ``stage2``, ``eval`` of ``method`` on ``task`` over ``cfg.episodes`` episodes."""
    c = COST_MODEL
    if phase == "collect":
        return c["unit_overhead_s"] + c["collect_episode_s"] * count
    if phase == "stage1":
        steps = cfg.pretrain_steps if cfg.unimanual() else 0
        return c["unit_overhead_s"] + c["train_step_s"] * _train_scale(cfg) * steps
    if phase == "stage2":
        calib = c["calibration_s"] if cfg.stage2(0).calibrate else 0.0
        return c["unit_overhead_s"] + c["train_step_s"] * _train_scale(cfg) * _stage2_steps(cfg) + calib
    if phase == "eval":
        factor = c["adaptive_factor"] if method_registry.get(method).algorithm else 1.0
        return c["unit_overhead_s"] + EVAL_EPISODE_S.get(task, c["eval_episode_s"]) * factor * cfg.episodes
    raise ValueError(f"phase: expected collect|stage1|stage2|eval, got {phase!r}")


def _unit_collect(task, count, cache, seed, progress, inputs):
    return collect_task(task, count, cache, seed, progress)


def _unit_stage1(cfg, seed, kind, tasks, inputs):
    return run_stage1(cfg, seed, kind, [inputs[f"collect/{t}"]["path"] for t in tasks])


def _unit_stage2(cfg, seed, n, tasks, inputs):
    return run_stage2_cell(cfg, seed, n, [inputs[f"collect/{t}"]["path"] for t in tasks])


def _unit_eval(cfg, seed, n, method, task, inputs):
    return run_eval_cell(cfg, seed, n, method, task)


def build_graph(cfg: ExperimentConfig):
    """The study as a :class:`~energyaction.backends.Graph`: collection per task, stage 1 per
    (seed, kind), stage 2 per (seed, N), evaluation per (seed, N, method, task) cell, in the
    serial order (phase by phase), each with its resources and estimated cost."""
    from .backends import Graph, Resources, Unit
    g = Graph()
    uni, gpu = cfg.unimanual(), (0.0 if cfg.device == "cpu" else 1.0)
    small, train = Resources(cpus=1, memory_mb=1024), Resources(cpus=1, memory_mb=2048, gpus=gpu)
    for t, count in [(t, cfg.pretrain_demos) for t in uni] + [(t, max(cfg.demos)) for t in cfg.bimanual_tasks]:
        if f"collect/{t}" not in g.units:
            g.add(Unit(f"collect/{t}", "collect", _unit_collect, (t, count, cfg.cache, cfg.collect_seed,
                                                                  cfg.unit_progress),
                       resources=small, cost_s=unit_cost_s(cfg, "collect", count)))
    for s in cfg.seeds:
        for k in cfg.arm_kinds:
            g.add(Unit(f"stage1/seed{s}/{k}", "stage1", _unit_stage1, (cfg, s, k, list(uni)),
                       deps=tuple(f"collect/{t}" for t in uni), resources=train, cost_s=unit_cost_s(cfg, "stage1")))
    for s in cfg.seeds:
        for n in cfg.demos:
            deps = tuple(f"stage1/seed{s}/{k}" for k in cfg.arm_kinds) + tuple(
                dict.fromkeys(f"collect/{t}" for t in cfg.bimanual_tasks))
            g.add(Unit(f"stage2/seed{s}_n{n}", "stage2", _unit_stage2, (cfg, s, n, list(cfg.bimanual_tasks)),
                       deps=deps, resources=train, cost_s=unit_cost_s(cfg, "stage2")))
    for s in cfg.seeds:
        for n in cfg.demos:
            for m in cfg.methods:
                for t in cfg.bimanual_tasks:
                    g.add(Unit(eval_key(s, n, m, t, cfg.physics), "eval", _unit_eval, (cfg, s, n, m, t),
                               deps=(f"stage2/seed{s}_n{n}",), resources=small,
                               cost_s=unit_cost_s(cfg, "eval", method=m, task=t)))
    return g.validate()


def _cached_units(cfg: ExperimentConfig, graph) -> Dict[str, object]:
    """Results of the units whose artefacts already exist (read in this process, cheaply)."""
    from .train.stages import checkpoint_done
    store, done = artefact_store(cfg), {}
    for u in graph:
        if u.phase == "collect":
            hit = find_demos(cfg.cache, u.args[0], cfg.collect_seed, u.args[1])
            if hit is not None:
                done[u.key] = {"task": u.args[0], "path": str(hit), "cached": True}
        elif u.phase == "stage1":
            if checkpoint_done(stage1_path(cfg, u.args[1], u.args[2]), cfg.pretrain_steps):
                check_stage1_settings(cfg, stage1_path(cfg, u.args[1], u.args[2]))
                done[u.key] = {"seed": u.args[1], "kind": u.args[2], "cached": True}
        elif u.phase == "stage2":
            if stage2_done(cfg, u.args[1], u.args[2]):
                done[u.key] = run_stage2_cell(cfg, u.args[1], u.args[2], [])
        elif u.phase == "eval":
            rec = _read_eval_record(store, u.key, eval_signature(cfg, u.args[3], u.args[4]))
            if rec is not None:
                done[u.key] = rec
        elif store.exists(u.key):
            done[u.key] = json.loads(store.read_bytes(u.key))
    return done


def plan(cfg: ExperimentConfig, slots: Optional[int] = None) -> Dict:
    """What a run would do: the units whose artefacts are missing, each with its estimated cost,
    the total work W, the critical path L, and the wall-time estimate max(W/P, L) (upper bound
    W/P + L) on P = ``slots`` (default ``cfg.workers``) one-core slots."""
    from .backends import wall_time_estimate
    graph = build_graph(cfg)
    done = _cached_units(cfg, graph)
    todo = [u for u in graph if u.key not in done]
    work, crit = graph.total_cost_s(done), graph.critical_path_s(done)
    p = int(slots or cfg.workers)
    est, upper = wall_time_estimate(work, crit, p)
    return {"units": [{"key": u.key, "phase": u.phase, "cost_s": u.cost_s} for u in todo], "cached": len(done),
            "total": len(graph), "work_s": work, "critical_path_s": crit, "slots": p, "estimate_s": est,
            "upper_bound_s": upper}


def format_plan(p: Mapping) -> str:
    w = max([len(u["key"]) for u in p["units"]] + [4])
    lines = [f"{'unit':<{w}} {'phase':<7} {'est. s':>8}"]
    lines += [f"{u['key']:<{w}} {u['phase']:<7} {u['cost_s']:>8.0f}" for u in p["units"]]
    by = {}
    for u in p["units"]:
        by[u["phase"]] = by.get(u["phase"], 0) + 1
    lines.append(f"{len(p['units'])} of {p['total']} units to run ({p['cached']} cached): "
                 + ", ".join(f"{k} {v}" for k, v in by.items()))
    lines.append(f"work W = {p['work_s'] / 60:.1f} core-min, critical path L = {p['critical_path_s'] / 60:.1f} min; "
                 f"on P = {p['slots']} slots: about {p['estimate_s'] / 60:.1f} min (max(W/P, L); "
                 f"at most W/P + L = {p['upper_bound_s'] / 60:.1f} min)")
    return "\n".join(lines)


def run_experiment(cfg: ExperimentConfig, log: Callable[[str], None] = print, title: str = "EnergyAction study") -> Dict:
    """Run (or resume) the whole study and write the report into ``cfg.out``.

    The units (:func:`build_graph`) run on ``cfg.backend``; each starts once its inputs exist.
    ``timings_s`` holds the wall time between the completion of consecutive phases (phases
    overlap under dependency scheduling) and the total."""
    from .backends import LocalStore, Progress, execute
    from .eval.report import write_report
    t_all = time.perf_counter()
    graph = build_graph(cfg)
    LocalStore(cfg.out).sweep_temporaries()   # model files are under cfg.out whatever the store
    done = _cached_units(cfg, graph)
    todo = [k for k in graph.units if k not in done]
    prev = {"t": 0.0}

    def summary(fmt):
        def line(results, t_end):
            dt, prev["t"] = max(0.0, t_end - prev["t"]), max(prev["t"], t_end)
            timings[fmt[0]] = dt
            return fmt[1](results, dt)
        return line

    timings: Dict[str, float] = {}
    lines = {
        "collect": ("collect", lambda r, dt: f"[collect] {len(r)} demo files ({sum(not c['cached'] for c in r)} new) "
                                             f"in {dt:.1f}s"),
        "stage1": ("stage1", lambda r, dt: f"[stage 1] {len(r)} unimanual policies in {dt:.1f}s"),
        "stage2": ("stage2", lambda r, dt: f"[stage 2] {len(r)} transfer sets in {dt:.1f}s"),
        "eval": ("eval", lambda r, dt: f"[eval] {len(r)} cells x {cfg.episodes} episodes in {dt:.1f}s")}
    progress = Progress(graph, todo, cfg.progress, log, {k: summary(v) for k, v in lines.items()}, done)
    backend = "ray" if cfg.backend == "ray" else ("serial" if cfg.workers <= 1 or len(todo) <= 1 else "process")
    try:
        results = execute(graph, backend, cfg.workers, done=done, on_done=progress.done, initializer=init_single_core_worker,
                          initargs=(list(cfg.setup),), ray_address=cfg.ray_address)
    finally:
        progress.close()
    timings["total"] = time.perf_counter() - t_all
    by_phase = {ph: [results[u.key] for u in graph if u.phase == ph] for ph in ("collect", "stage1", "stage2", "eval")}
    meta = {"config": asdict(cfg), "timings_s": timings, "collect": by_phase["collect"], "stage1": by_phase["stage1"],
            "stage2": [{k: v for k, v in s.items() if k != "config"} for s in by_phase["stage2"]],
            "backend": backend}
    if cfg.physics != "default":
        title = f"{title} (physics preset {cfg.physics!r})"
    return write_report(by_phase["eval"], cfg.out, meta=meta, title=title)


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
                   help=f"comma-separated: {method_registry.describe_valid()} (kind swap, e.g. full[ddpm+flow])")
    p.add_argument("--kind", default=d["kind"], choices=["flow", "ddpm", "ddim"], help="arm/joint policy kind")
    p.add_argument("--workers", type=int, default=d["workers"],
                   help="worker processes (backend ray without --ray-address: CPUs of the local cluster)")
    p.add_argument("--backend", choices=["local", "ray"], default=d["backend"],
                   help="local: this process / a process pool; ray: Ray tasks (pip install '.[ray]')")
    p.add_argument("--ray-address", default=d["ray_address"],
                   help="existing Ray cluster (e.g. 10.0.0.1:6379 or auto); default: a local loopback cluster")
    p.add_argument("--dry-run", action="store_true",
                   help="list the units that would run with their estimated cost, run nothing")
    p.add_argument("--out", default=d["out"], help="output folder (resumable)")
    p.add_argument("--cache", default=d["cache"], help="demonstration cache folder")
    for name in ("pretrain_demos", "pretrain_steps", "finetune_steps", "prior_steps", "joint_steps", "coord_steps",
                 "batch_size", "hidden", "depth", "collect_seed"):
        p.add_argument("--" + name.replace("_", "-"), type=int, default=d[name], help=f"(default {d[name]})")
    p.add_argument("--eval-seed", type=int, default=d["eval_seed"],
                   help=f"base of the evaluation task seeds (default {d['eval_seed']}; tune on another value)")
    p.add_argument("--max-keyposes", type=int, default=d["max_keyposes"], help="episode horizon (default: task's)")
    p.add_argument("--physics", default=d["physics"],
                   help="physics preset of the evaluation episodes (energyaction.sim.PHYSICS_PRESETS: default, "
                        "fast, reference; fast: ~3x the episodes per minute, for quick loops, not for reported tables)")
    p.add_argument("--steps", type=int, default=d["steps"], help="fixed-step sampling steps (default: flow 20 joint/independent, 50 composed)")
    p.add_argument("--gamma-max", type=float, default=d["gamma_max"], help=f"peak guidance (default {d['gamma_max']})")
    p.add_argument("--k-max", type=int, default=d["k_max"], help=f"step cap of Alg. 1/2 (default {d['k_max']})")
    p.add_argument("--k-min", type=int, default=d["k_min"], help="fewest steps of Alg. 1/2 (default: energyaction.defaults.ALG_K_MIN)")
    p.add_argument("--prior-until", type=float, default=d["prior_until"],
                   help="the composed methods use the bimanual prior for s <= this (default: energyaction.defaults.PRIOR_UNTIL)")
    p.add_argument("--ee-weight", type=float, default=d["ee_weight"],
                   help="fixed guidance weight of the hand-clearance term E_ee (default: energyaction.defaults.EE_WEIGHT)")
    p.add_argument("--device", default=d["device"], help="auto (CUDA when available, else CPU) | cpu | cuda")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--setup", type=_str_list, default=d["setup"],
                   help="comma-separated module[:function] to import/call first in every process "
                        "(e.g. to register your own tasks)")
    return p


def config_from_args(args: argparse.Namespace, base: Optional[ExperimentConfig] = None) -> ExperimentConfig:
    kw = asdict(base) if base else {}
    # A config file's seed list stays as written unless --seeds gives another count.
    seeds = list(base.seeds) if base and args.seeds == len(base.seeds) else list(range(args.seeds))
    kw.update(out=args.out, cache=args.cache, bimanual_tasks=args.tasks, unimanual_tasks=args.unimanual_tasks,
              demos=args.demos, seeds=seeds, episodes=args.episodes, methods=args.methods,
              kind=args.kind, workers=args.workers, device=args.device,
              progress=not args.no_progress and (base.progress if base else True),
              max_keyposes=args.max_keyposes, physics=args.physics, setup=args.setup, steps=args.steps, gamma_max=args.gamma_max,
              k_max=args.k_max, k_min=args.k_min, prior_until=args.prior_until, ee_weight=args.ee_weight, eval_seed=args.eval_seed, backend=args.backend,
              ray_address=args.ray_address)
    for name in ("pretrain_demos", "pretrain_steps", "finetune_steps", "prior_steps", "joint_steps", "coord_steps",
                 "batch_size", "hidden", "depth", "collect_seed"):
        kw[name] = getattr(args, name)
    return ExperimentConfig(**kw)


def run(args: argparse.Namespace) -> int:
    cfg = config_from_args(args, getattr(args, "config_base", None))
    if getattr(args, "dry_run", False):
        print(format_plan(plan(cfg)))
        return 0
    summary = run_experiment(cfg)
    print(summary["markdown"])
    print(f"wrote {cfg.out}/results.json, table.md, table.csv, success_vs_demos.png, denoising_steps.png")
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = add_arguments(argparse.ArgumentParser(prog="energyaction experiment", description=__doc__.split("\n")[0]))
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
