"""Stage 2 end to end: from a pre-trained unimanual policy and N bimanual demos per task to every
model the evaluation needs, saved in one folder (resumable: finished parts are loaded, not redone).

Folder layout (``out``)::

    left_<kind>.pt  right_<kind>.pt   fine-tuned arm policies, one pair per arm kind
    prior.pt                          unconditional 20-D bimanual prior (flow matching)
    joint.pt                          joint bimanual policy from scratch (no-composition baseline)
    coord_weights.pt                  contrastively trained coordination-weight MLP
    calibration.json                  tau_low / tau_high of Algorithms 1-2 and the weight metrics
    stage2.json                       what was trained, rows, seconds per part
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Dict, Mapping, Optional, Sequence

import numpy as np

from .. import policies as P
from .coordination import CoordinationTrainConfig, make_candidates, train_coordination_weights
from ..data import atomic_write, read_json
from ..modelset import ModelSet, calibrate, coordination_terms
from ..tasks.base import PROPRIO_JOINTS
from ..checkpoint import remove_manifest, write_manifest
from .loop import TrainConfig
from ..policies.trained import TrainedPolicy, load_policy
from .stages import checkpoint_done, finetune_arm, train_joint, train_prior


@dataclass
class Stage2Config:
    """Steps per part and options. arm_kinds: arm policy kinds to fine-tune (each needs a
    pre-trained policy of that kind); joint: train the joint baseline; coordination: train the
    weight network; calibrate: compute the thresholds."""

    finetune_steps: int = 1000
    prior_steps: int = 1500
    joint_steps: int = 2500
    batch_size: int = 256
    lr: float = 1e-3
    finetune_lr: float = 5e-4
    seed: int = 0
    device: str = "auto"
    progress: bool = True
    arm_kinds: Sequence[str] = ("flow",)
    prior_kind: str = "flow"
    joint_kind: str = "flow"
    joint: bool = True
    coordination: bool = True
    calibrate: bool = True
    policy_fields: Mapping = field(default_factory=dict)
    coord: CoordinationTrainConfig = field(default_factory=CoordinationTrainConfig)
    calibration_samples: int = 4
    q_low: float = 0.5
    q_high: float = 0.9

    def __post_init__(self):
        for k in list(self.arm_kinds) + [self.prior_kind, self.joint_kind]:
            if k not in P.KINDS:
                raise ValueError(f"arm_kinds: expected kinds from {P.KINDS}, got {k!r}")
        for name in ("finetune_steps", "prior_steps", "joint_steps", "batch_size", "calibration_samples"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name}: expected >= 1, got {getattr(self, name)}")
        if not 0 <= self.q_low <= self.q_high <= 1:
            raise ValueError(f"q_low, q_high: expected 0 <= q_low <= q_high <= 1, got {self.q_low}, {self.q_high}")
        if isinstance(self.coord, Mapping):
            self.coord = CoordinationTrainConfig(**self.coord)

    def train(self, steps: int, desc: str, lr: Optional[float] = None, seed_offset: int = 0) -> TrainConfig:
        return TrainConfig(steps=steps, batch_size=self.batch_size, lr=lr or self.lr, seed=self.seed + seed_offset,
                           device=self.device, progress=self.progress, desc=desc,
                           warmup=min(100, steps // 10))


def _resumable(path: Path, steps: int, train_fn, summary: Dict, name: str):
    """Load a finished checkpoint (listed in ``summary["loaded"]``), else train / resume it
    (seconds in ``summary["seconds"]``)."""
    if checkpoint_done(path, steps):
        summary["loaded"].append(name)
        return load_policy(path)
    t0 = time.perf_counter()
    out = train_fn()
    summary["seconds"][name] = time.perf_counter() - t0
    return out


def run_stage2(pretrained: Mapping[str, TrainedPolicy], samples: Mapping[str, np.ndarray], layout, out,
               cfg: Stage2Config) -> Dict:
    """Train every stage-2 model into ``out``; returns the ``stage2.json`` summary.

    pretrained: kind → stage-1 policy for each kind in ``cfg.arm_kinds``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    remove_manifest(out)  # the folder changes below; manifest.json is rewritten when it is complete
    summary: Dict = {"config": _jsonable(asdict(cfg)), "rows": int(len(samples["target"])), "seconds": {},
                     "loaded": [], "demos_per_task": demos_per_task_by_name(samples)}
    for kind in cfg.arm_kinds:
        if kind not in pretrained:
            raise ValueError(f"pretrained: no stage-1 policy of kind {kind!r} (have {sorted(pretrained)})")
        for arm in (0, 1):
            name = f"{P.ARMS[arm]}_{kind}"
            path = out / f"{name}.pt"
            _resumable(path, cfg.finetune_steps, lambda: finetune_arm(
                pretrained[kind], samples, arm, cfg.train(cfg.finetune_steps, f"finetune {name}", cfg.finetune_lr,
                                                          seed_offset=1 + arm), path), summary, name)
    path = out / "prior.pt"
    _resumable(path, cfg.prior_steps, lambda: train_prior(
        samples, cfg.prior_kind, cfg.policy_fields, cfg.train(cfg.prior_steps, "prior", seed_offset=3), path),
        summary, "prior")
    if cfg.joint:
        path = out / "joint.pt"
        _resumable(path, cfg.joint_steps, lambda: train_joint(
            samples, layout, cfg.joint_kind, cfg.policy_fields, cfg.train(cfg.joint_steps, "joint", seed_offset=4), path),
            summary, "joint")
    calib_path = out / "calibration.json"
    calibration = read_json(calib_path) if calib_path.exists() else {}
    if cfg.coordination:
        t0 = time.perf_counter()
        path = out / "coord_weights.pt"
        if path.exists() and "weights" in calibration:
            summary["loaded"].append("coord_weights")
        else:
            candidates, labels = make_candidates(samples, cfg.coord)
            terms = coordination_terms(candidates, samples["history"], samples["obs/proprio"][:, :, PROPRIO_JOINTS])
            weights = train_coordination_weights(candidates, labels, samples["history"], terms, cfg.coord,
                                                 checkpoint=path, progress=cfg.progress, device=cfg.device)
            calibration["weights"] = weights.metrics
            atomic_write(calib_path, json.dumps(calibration, indent=2))
            summary["seconds"]["coord_weights"] = time.perf_counter() - t0
    if cfg.calibrate and "tau_low" not in calibration:
        t0 = time.perf_counter()
        models = ModelSet.load(out, kinds=(cfg.arm_kinds[0], cfg.arm_kinds[0]))
        calibration.update(calibrate(models, samples, cfg.calibration_samples, seed=cfg.seed,
                                     q_low=cfg.q_low, q_high=cfg.q_high))
        atomic_write(calib_path, json.dumps(calibration, indent=2))
        summary["seconds"]["calibration"] = time.perf_counter() - t0
    summary["calibration"] = calibration
    atomic_write(out / "stage2.json", json.dumps(summary, indent=2))
    write_manifest(out)  # content hashes of every file, checked by ModelSet.load
    return summary


def demos_per_task_by_name(samples: Mapping[str, np.ndarray]) -> Dict[str, int]:
    """{task name: demonstrations} of stage-2 samples (``eval`` labels its table with these)."""
    from .. import tasks
    from .data import demos_per_task
    names = tasks.names()
    return {names[t] if 0 <= t < len(names) else f"task_id_{t}": n for t, n in demos_per_task(samples).items()}


def _jsonable(o):
    if isinstance(o, Mapping):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    return o
