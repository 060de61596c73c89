"""Atomic training checkpoints: model, optimizer, step, RNG state, config and normalisation stats.

A checkpoint is one ``torch.save`` file holding only tensors, numbers, strings, lists and dicts, so
it loads with ``weights_only=True`` (no arbitrary code runs on load). It is written to a temporary
file in the same folder, fsynced and renamed over the target, so a crash never leaves half a file.
"""
from __future__ import annotations

import io
import random
from pathlib import Path
from typing import Any, Dict, Mapping, Optional

import numpy as np
import torch

from ..data import atomic_write

FORMAT = "energyaction-checkpoint"
VERSION = 1
_REQUIRED = ("format", "version", "kind", "step", "config", "model")


class CheckpointError(ValueError):
    """A file that is not a readable energyaction checkpoint (corrupt, truncated, foreign)."""


def rng_state(generator: Optional[torch.Generator] = None, np_rng: Optional[np.random.Generator] = None) -> dict:
    """Snapshot of every random source a training run touches."""
    state = {"torch": torch.get_rng_state(), "python": list(random.getstate()[1]),
             "python_version": random.getstate()[0], "numpy_global": _np_legacy_state()}
    if torch.cuda.is_available():
        state["cuda"] = [s for s in torch.cuda.get_rng_state_all()]
    if generator is not None:
        state["generator"] = generator.get_state()
    if np_rng is not None:
        state["numpy"] = _np_generator_state(np_rng)
    return state


def set_rng_state(state: Mapping, generator: Optional[torch.Generator] = None,
                  np_rng: Optional[np.random.Generator] = None) -> None:
    """Restore a snapshot made by :func:`rng_state`."""
    torch.set_rng_state(state["torch"])
    random.setstate((state["python_version"], tuple(state["python"]), None))
    legacy = state["numpy_global"]
    np.random.set_state((legacy["name"], np.asarray(legacy["keys"], dtype=np.uint32), legacy["pos"],
                         legacy["has_gauss"], legacy["cached_gaussian"]))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    if generator is not None and "generator" in state:
        generator.set_state(state["generator"])
    if np_rng is not None and "numpy" in state:
        np_rng.bit_generator.state = _np_generator_from_saved(state["numpy"])


def _np_legacy_state() -> dict:
    name, keys, pos, has_gauss, cached = np.random.get_state()
    return {"name": name, "keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
            "has_gauss": int(has_gauss), "cached_gaussian": float(cached)}


def _np_generator_state(rng: np.random.Generator) -> dict:
    s = rng.bit_generator.state
    if s["bit_generator"] != "PCG64":
        raise ValueError(f"np_rng: only PCG64 generators are checkpointed, got {s['bit_generator']}")
    # 128-bit integers are stored as decimal strings (weights_only loading has no big ints).
    return {"bit_generator": "PCG64", "state": str(s["state"]["state"]), "inc": str(s["state"]["inc"]),
            "has_uint32": int(s["has_uint32"]), "uinteger": int(s["uinteger"])}


def _np_generator_from_saved(saved: Mapping) -> dict:
    return {"bit_generator": "PCG64", "state": {"state": int(saved["state"]), "inc": int(saved["inc"])},
            "has_uint32": saved["has_uint32"], "uinteger": saved["uinteger"]}


def save_checkpoint(path, *, kind: str, step: int, config: Mapping, model: Mapping[str, torch.Tensor],
                    optimizer: Optional[Mapping] = None, rng: Optional[Mapping] = None,
                    normalization: Optional[Mapping] = None, extra: Optional[Mapping] = None) -> Path:
    """Write a checkpoint atomically to ``path`` (parent folders are created).

    kind: what the file holds (e.g. ``"policy"``, ``"coord_weights"``); config: the JSON-able
    configuration that rebuilds the model; model: its ``state_dict``; normalization: condition /
    action statistics needed to use the model; extra: anything else JSON-like (losses, metrics)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload: Dict[str, Any] = {
        "format": FORMAT, "version": VERSION, "kind": str(kind), "step": int(step), "config": dict(config),
        "model": {k: v.detach().cpu() for k, v in model.items()},
        "optimizer": optimizer, "rng": rng, "normalization": normalization, "extra": extra or {}}
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write(path, buffer.getbuffer())
    return path


def load_checkpoint(path, kind: Optional[str] = None, map_location="cpu") -> Dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Raises :class:`CheckpointError` (a ``ValueError``) naming the file when it is missing, corrupt,
    truncated, foreign, of a newer format version, or (``kind`` given) of another kind."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path}: no such file")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # torch raises RuntimeError/UnpicklingError/EOFError/... on damaged files
        raise CheckpointError(f"checkpoint {path}: corrupt or not a torch checkpoint "
                              f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path}: not an energyaction checkpoint (missing format tag '{FORMAT}')")
    missing = [k for k in _REQUIRED if k not in payload]
    if missing:
        raise CheckpointError(f"checkpoint {path}: incomplete, missing {missing}")
    if int(payload["version"]) > VERSION:
        raise CheckpointError(f"checkpoint {path}: format version {payload['version']} is newer than "
                              f"this library's {VERSION}")
    if kind is not None and payload["kind"] != kind:
        raise CheckpointError(f"checkpoint {path}: holds a {payload['kind']!r}, expected a {kind!r}")
    return payload
