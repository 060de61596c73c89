"""Training arrays from demonstration samples (``energyaction.data.DemoReader.samples()`` layout).

Targets live in the internal frame of docs/design.md §2 (``energyaction.energy`` action codec, per-arm
workspace box relative to the arm base); conditions come from
:class:`energyaction.policies.ConditionEncoder`.
"""
from __future__ import annotations

from typing import Dict, Iterable, List, Mapping, Optional, Sequence

import numpy as np

from ..action import LEFT_BASE, RIGHT_BASE
from ..policies.features import ConditionEncoder, arm_index

_STATE_KEYS = ("object_slots", "object_mask", "proprio", "task_id")
ARM_CODES = {"left": 0, "right": 1, "both": 2}


def load_samples(paths: Iterable, obs_keys: Sequence[str] = _STATE_KEYS) -> Dict[str, np.ndarray]:
    """Read and concatenate the samples of several demo files.

    Adds ``"demo"`` (N,): an episode id unique across the files (file order, then episode)."""
    from ..data import DemoReader

    parts: List[Dict[str, np.ndarray]] = []
    offset = 0
    for path in paths:
        with DemoReader(str(path)) as reader:
            s = reader.samples(obs_keys=list(obs_keys))
            s["demo"] = s["episode"] + offset
            offset += len(reader)
        parts.append(s)
    return concat_samples(parts)


def concat_samples(parts: Sequence[Mapping[str, np.ndarray]]) -> Dict[str, np.ndarray]:
    """Concatenate sample dicts with the same keys (``demo`` ids are made unique)."""
    parts = [p for p in parts if len(p.get("target", ())) > 0]
    if not parts:
        raise ValueError("samples: no samples to concatenate (every input is empty)")
    keys = set(parts[0])
    for p in parts[1:]:
        if set(p) != keys:
            raise ValueError(f"samples: mismatched keys {sorted(keys ^ set(p))}")
    out = {}
    offset = 0
    demos = []
    for p in parts:
        d = np.asarray(p["demo"] if "demo" in p else p["episode"])
        demos.append(d + offset)
        offset += int(d.max()) + 1
    for k in keys:
        out[k] = np.concatenate([np.asarray(p[k]) for p in parts], axis=0)
    out["demo"] = np.concatenate(demos)
    return out


def take(samples: Mapping[str, np.ndarray], rows: np.ndarray) -> Dict[str, np.ndarray]:
    """Row subset of a sample dict."""
    return {k: np.asarray(v)[rows] for k, v in samples.items()}


def _first_demos_mask(samples: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    """(N,) rows of the first ``n`` demonstrations (by ``demo`` id) of every task (by ``obs/task_id``)."""
    demo = np.asarray(samples["demo"])
    task = np.asarray(samples["obs/task_id"]).reshape(-1)
    keep = np.zeros(len(demo), dtype=bool)
    for t in np.unique(task):
        ids = np.unique(demo[task == t])[:n]
        keep |= (task == t) & np.isin(demo, ids)
    return keep


def first_demos_per_task(samples: Mapping[str, np.ndarray], n: int) -> Dict[str, np.ndarray]:
    """Keep the first ``n`` demonstrations (by ``demo`` id) of every task (by ``obs/task_id``)."""
    if n < 1:
        raise ValueError(f"n: expected >= 1 demonstrations per task, got {n}")
    return take(samples, _first_demos_mask(samples, n))


def demos_after_per_task(samples: Mapping[str, np.ndarray], n: int) -> Dict[str, np.ndarray]:
    """The complement of :func:`first_demos_per_task`: every demonstration after the first ``n``
    of its task (held out from a stage 2 trained on ``n``). Raises ValueError when none is left."""
    keep = ~_first_demos_mask(samples, n)
    if not keep.any():
        raise ValueError(f"skip: every demonstration is within the first {n} of its task (nothing held out)")
    return take(samples, keep)


def demos_per_task(samples: Mapping[str, np.ndarray]) -> Dict[int, int]:
    task = np.asarray(samples["obs/task_id"]).reshape(-1)
    demo = np.asarray(samples["demo"])
    return {int(t): int(len(np.unique(demo[task == t]))) for t in np.unique(task)}


def arm_codec(arm):
    """The C++ per-arm codec of ``arm`` (default workspace box relative to its base)."""
    from ..action import ArmCodec
    return ArmCodec(base=_BASES[arm_index(arm)])


def bimanual_codec():
    from ..action import BimanualCodec
    return BimanualCodec()


_BASES = (LEFT_BASE, RIGHT_BASE)


def encode_arm(actions16: np.ndarray, arm) -> np.ndarray:
    """(N, 16) bimanual keyposes → (N, 10) internal vector of ``arm``'s half."""
    i = arm_index(arm)
    a = np.ascontiguousarray(np.asarray(actions16, dtype=np.float64)[:, 8 * i:8 * i + 8])
    return np.asarray(arm_codec(i).encode(a), dtype=np.float32)


def encode_bimanual(actions16: np.ndarray) -> np.ndarray:
    """(N, 16) → (N, 20)."""
    a = np.ascontiguousarray(np.asarray(actions16, dtype=np.float64))
    return np.asarray(bimanual_codec().encode(a), dtype=np.float32)


def unimanual_arrays(samples: Mapping[str, np.ndarray], encoder: ConditionEncoder,
                     arm: Optional[int] = None) -> Dict[str, np.ndarray]:
    """Arm-policy training rows ``{"x1": (N, 10), "cond": (N, C)}``.

    arm None: every row uses its own acting arm (unimanual demos, ``arm`` column 0/1);
    arm 0/1: that arm's half of every row (bimanual demos)."""
    n = len(samples["target"])
    if arm is None:
        arms = np.asarray(samples["arm"]).reshape(-1)
        if np.any(arms > 1):
            raise ValueError("samples: rows with arm 'both' need an explicit arm (bimanual demos)")
    else:
        arms = np.full(n, arm_index(arm))
    x1 = np.empty((n, 10), dtype=np.float32)
    for i in (0, 1):
        rows = arms == i
        if rows.any():
            x1[rows] = encode_arm(samples["target"][rows], i)
    cond = encoder.arms(samples, samples["history"], arms)
    return {"x1": x1, "cond": cond}


def prior_arrays(samples: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
    """Bimanual prior rows ``{"x1": (N, 20)}``."""
    return {"x1": encode_bimanual(samples["target"])}


def joint_arrays(samples: Mapping[str, np.ndarray], encoder: ConditionEncoder) -> Dict[str, np.ndarray]:
    """Joint-policy rows ``{"x1": (N, 20), "cond": (N, 2C)}``."""
    return {"x1": encode_bimanual(samples["target"]), "cond": encoder.joint(samples, samples["history"])}
