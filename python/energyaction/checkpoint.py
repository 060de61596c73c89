"""Atomic training checkpoints: model, optimizer, step, RNG state, config and normalisation stats.

A checkpoint is one ``torch.save`` file holding only tensors, numbers, strings, lists and dicts, so
it loads with ``weights_only=True`` (no arbitrary code runs on load). It is written to a temporary
file in the same folder, fsynced and renamed over the target, so a crash never leaves half a file.

Integrity (format version 2): the payload carries ``content_sha256``, a hash of every key, tensor
(dtype, shape, bytes) and value, verified by :func:`load_checkpoint` (torch does not check its zip
CRCs, so overwritten tensor bytes used to load silently). Version-1 checkpoints of earlier releases
have no hash and load with an :class:`energyaction.IntegrityWarning`. A stage-2 folder carries
``manifest.json`` (sha256 of each of its files, :func:`write_manifest`), checked by
:func:`verify_manifest` when the folder is loaded; folders without one (earlier releases,
interrupted runs) are accepted, each checkpoint still verified by its own hash.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import random
import warnings
from pathlib import Path
from typing import Any, Dict, Mapping, Optional

import numpy as np
import torch

from .data import atomic_write, read_json
from .errors import FileFormatError, IntegrityWarning

FORMAT = "energyaction-checkpoint"
VERSION = 2  #: 2: content_sha256; 1 (no hash) is still read
_REQUIRED = ("format", "version", "kind", "step", "config", "model")
MANIFEST = "manifest.json"
MANIFEST_FORMAT = "energyaction-folder-manifest"


class CheckpointError(FileFormatError):
    """A file that is not a readable energyaction checkpoint (corrupt, truncated, foreign, content
    hash mismatch); a :class:`energyaction.FileFormatError` and so a ``ValueError``."""


def _digest(obj, h) -> None:
    """Feed a canonical encoding of a checkpoint payload into the hash ``h``."""
    if isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous()
        h.update(f"T{t.dtype}{tuple(t.shape)}:".encode())
        if t.numel():
            h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(f"N{a.dtype.str}{a.shape}:".encode())
        h.update(a.tobytes() if a.dtype.kind != "O" else repr(a.tolist()).encode())
    elif isinstance(obj, dict):
        h.update(f"D{len(obj)}:".encode())
        for key in sorted(obj, key=lambda k: (type(k).__name__, str(k))):
            h.update(f"K{type(key).__name__}:{key!s}:".encode())
            _digest(obj[key], h)
    elif isinstance(obj, (list, tuple)):
        h.update(f"{'L' if isinstance(obj, list) else 'U'}{len(obj)}:".encode())
        for item in obj:
            _digest(item, h)
    elif isinstance(obj, (bytes, bytearray)):
        h.update(b"B%d:" % len(obj) + bytes(obj))
    elif obj is None or isinstance(obj, (bool, int, float, str, np.generic)):
        h.update(f"V{type(obj).__name__}:{obj!r};".encode())
    else:
        h.update(f"O{type(obj).__name__}:{obj!r};".encode())


def payload_sha256(payload: Mapping) -> str:
    """Content hash of a checkpoint payload (every key but ``content_sha256``)."""
    h = hashlib.sha256(b"energyaction-checkpoint content v2\n")
    _digest({k: v for k, v in payload.items() if k != "content_sha256"}, h)
    return h.hexdigest()


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_manifest(folder, names=None) -> Path:
    """Write ``folder/manifest.json``: sha256 of every regular file in ``folder`` (or of ``names``)
    except the manifest and temporary files; atomic. Returns its path."""
    folder = Path(folder)
    if names is None:
        names = sorted(p.name for p in folder.iterdir()
                       if p.is_file() and p.name != MANIFEST and not p.name.startswith("."))
    files = {name: file_sha256(folder / name) for name in names}
    return atomic_write(folder / MANIFEST, json.dumps({"format": MANIFEST_FORMAT, "version": 1, "files": files},
                                                      indent=1, sort_keys=True))


def remove_manifest(folder) -> None:
    """Drop ``folder/manifest.json`` before the folder's files change (rewritten when complete)."""
    try:
        os.unlink(Path(folder) / MANIFEST)
    except FileNotFoundError:
        pass


def verify_manifest(folder) -> bool:
    """Check every file listed in ``folder/manifest.json``; raises :class:`CheckpointError` naming
    the first file whose content changed or that is missing. Returns False when there is no manifest
    (earlier releases, interrupted runs: accepted), True when every file matched."""
    folder = Path(folder)
    path = folder / MANIFEST
    if not path.exists():
        return False
    manifest = read_json(path)
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT or \
            not isinstance(manifest.get("files"), dict):
        raise CheckpointError(f"{path}: not an energyaction folder manifest")
    for name, digest in sorted(manifest["files"].items()):
        f = folder / str(name)
        if not f.is_file():
            raise CheckpointError(f"{f}: listed in {path} but missing")
        if file_sha256(f) != digest:
            raise CheckpointError(f"{f}: content hash mismatch with {path} (the file was modified or is corrupt)")
    return True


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
    payload["content_sha256"] = payload_sha256(payload)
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
    stored = payload.get("content_sha256")
    if stored is not None:
        if stored != payload_sha256(payload):
            raise CheckpointError(f"checkpoint {path}: content hash mismatch (the file was modified or is corrupt)")
    elif int(payload["version"]) >= 2:
        raise CheckpointError(f"checkpoint {path}: missing content_sha256 (a version-2 checkpoint always has one)")
    else:
        warnings.warn(f"checkpoint {path}: format version 1 (earlier release, no content hash): integrity not "
                      f"verified", IntegrityWarning, stacklevel=2)
    if kind is not None and payload["kind"] != kind:
        raise CheckpointError(f"checkpoint {path}: holds a {payload['kind']!r}, expected a {kind!r}")
    return payload
