"""Demonstration datasets (HDF5 via h5py) and the keyframe rule.

Layout (docs/design.md §6, robomimic-like), format ``energyaction.demos`` version :data:`FORMAT_VERSION`::

    /                      attrs: format, format_version, created_by, + writer attrs (JSON-able)
    /data                  attrs: num_demos, total (samples)
    /data/demo_<k>         attrs: task, seed, variation, arm ("left"|"right"|"both"), instruction,
                                  success, num_samples
    /data/demo_<k>/obs/<key>   (T, ...)  observation at each keyframe (state keys; camera images
                                          ``<camera>_rgb`` uint8 (T,H,W,3), ``<camera>_depth`` float32
                                          (T,H,W) stored gzip-compressed, one chunk per frame)
    /data/demo_<k>/actions     (T, 16) float64  next keypose [a_L; a_R] (docs/design.md §2)
    /data/demo_<k>/history     (T, 3, 16) float64  last 3 executed keyposes, oldest first, padded
                                                    with the initial pose
    /data/demo_<k>/info/<key>  (T, ...)  optional per-step extras (executor report fields)
    /data/demo_<k>/rewards     (T,) float64  robomimic: 1 at the last keyframe of a successful demo, else 0
    /data/demo_<k>/dones       (T,) int64    robomimic: 1 at the last keyframe, else 0
    /data                      attrs (robomimic): env_args JSON {"env_name": "energyaction/<task>-v0",
                                   "type": 2 (robomimic's EnvType.GYM_TYPE), "env_kwargs": {...}}

robomimic's tools read these files as they are (``data`` attrs ``total`` and ``env_args``, per
demo ``num_samples``, ``actions``, ``rewards``, ``dones`` and the ``obs/<key>`` datasets).

Integrity (format version 2): every dataset is stored with HDF5's fletcher32 checksum filter and a
``sha256`` attribute (dtype, shape and bytes); the file attribute ``content_sha256`` hashes every
file and demo attribute with every dataset's ``sha256``. :class:`DemoReader` checks the file hash
on open and each dataset's hash when it reads it, and rejects non-numeric, non-finite actions,
histories and observations (:class:`energyaction.FileFormatError` naming the file). Version-1 files
(earlier releases, no hashes) are still read; an :class:`energyaction.IntegrityWarning` says they
could not be verified.

The file is assembled in memory (HDF5 core driver) and written on ``close()`` in one atomic write
(temporary file in the destination directory, fsync, rename), so a reader never sees a half-written
file and a full disk or read-only directory is a clean ``OSError`` naming the path with nothing left
behind (HDF5 itself crashes on a failed write). Memory use is the size of the (compressed) file.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Mapping, Optional

import numpy as np

from .errors import FileFormatError, IntegrityWarning

FORMAT_NAME = "energyaction.demos"
FORMAT_VERSION = 2  #: 2: fletcher32 + sha256 content hashes; 1 (no hashes) is still read
ACTION_DIM = 16
HISTORY_LEN = 3
ARMS = ("left", "right", "both")
ARM_CODES = {"left": 0, "right": 1, "both": 2}
#: robomimic's EnvType.GYM_TYPE (robomimic.envs.env_base): env_args["type"] of these files.
ROBOMIMIC_GYM_TYPE = 2

__all__ = [
    "FORMAT_NAME", "FORMAT_VERSION", "ACTION_DIM", "HISTORY_LEN", "ARMS", "ARM_CODES",
    "Episode", "DemoWriter", "DemoReader", "keypose_history", "keyframe_indices", "atomic_write", "robomimic_env_args",
    "atomic_write_text", "read_json",
]


def _h5py():
    import h5py  # imported lazily: the rest of the package does not need it
    return h5py


# ----------------------------------------------------------------------------- helpers

def _default_mode() -> int:
    """Permissions of a new regular file under the current umask (mkstemp creates 0600 files)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path, data) -> Path:
    """Write ``data`` (str or bytes) to ``path`` atomically: a temporary file in the same folder
    (parent folders created), fsynced, then renamed over ``path``; a crash leaves the old file or
    the new one, never a partial one. New files get the umask's permissions. Returns the path."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as e:
        raise OSError(e.errno, e.strerror or str(e), str(path)) from None
    try:
        os.chmod(tmp, _default_mode())
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else
                    data if isinstance(data, (bytes, bytearray, memoryview)) else bytes(data))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(e, OSError):  # disk full, quota, I/O error: name the destination
            raise OSError(e.errno, e.strerror or str(e), str(path)) from None
        raise
    return path


def read_json(path):
    """Parse the JSON file ``path``; a truncated or invalid file is a FileFormatError naming it
    (OSError naming the path when it cannot be read)."""
    try:
        with open(path, "rb") as f:
            text = f.read()
    except OSError as e:
        raise OSError(e.errno, e.strerror or str(e), os.fspath(path)) from None
    try:
        return json.loads(text)
    except ValueError as e:  # JSONDecodeError, UnicodeDecodeError
        raise FileFormatError(f"{os.fspath(path)}: not valid JSON (truncated or corrupt: {e})") from None


def atomic_write_text(path: str, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`)."""
    atomic_write(path, str(text))


def keypose_history(initial: np.ndarray, actions: np.ndarray, length: int = HISTORY_LEN) -> np.ndarray:
    """Keypose history at each keyframe.

    Args:
        initial: (16,) keypose at episode start.
        actions: (T, 16) keyposes executed one after the other (``actions[t]`` is executed after
            the observation at keyframe t).
        length: history length (default 3).

    Returns:
        (T, length, 16): at keyframe t the last ``length`` executed keyposes before t, oldest first,
        padded with ``initial`` (at t = 0 every entry is ``initial``).
    """
    initial = np.asarray(initial, dtype=np.float64)
    actions = np.asarray(actions, dtype=np.float64)
    if initial.ndim != 1:
        raise ValueError(f"initial: expected shape (D,), got {initial.shape}")
    if actions.ndim != 2 or actions.shape[1] != initial.shape[0]:
        raise ValueError(f"actions: expected shape (T, {initial.shape[0]}), got {actions.shape}")
    padded = np.concatenate([np.repeat(initial[None], length, axis=0), actions], axis=0)
    # history[t] = padded[t : t + length] (padded[length - 1 + t] is the last keypose executed before t)
    idx = np.arange(actions.shape[0])[:, None] + np.arange(length)[None, :]
    return padded[idx]


def keyframe_indices(gripper_open: np.ndarray, joint_velocities: np.ndarray, *,
                     velocity_tolerance: float = 0.1, stopped_buffer: int = 4) -> np.ndarray:
    """RLBench's keyframe rule on a dense trajectory.

    A frame is a keyframe when a gripper changes state (open <-> closed), when all arms come to
    rest (every joint speed below ``velocity_tolerance``, the gripper states unchanged around the
    frame; after a rest keyframe the next ``stopped_buffer`` frames cannot be rest keyframes, so a
    pause counts once), and the last frame. A keyframe right before the last frame is merged into it.

    Args:
        gripper_open: (T, A) gripper state per arm (1 open, 0 closed; thresholded at 0.5).
        joint_velocities: (T, A, J) or (T, D) joint velocities, rad/s.
        velocity_tolerance: rest threshold, rad/s.
        stopped_buffer: frames to skip after a rest keyframe.

    Returns:
        (K,) sorted int64 frame indices; the first frame is never a keyframe, the last always is.
    """
    g = np.asarray(gripper_open, dtype=np.float64)
    v = np.asarray(joint_velocities, dtype=np.float64)
    if g.ndim == 1:
        g = g[:, None]
    if g.ndim != 2:
        raise ValueError(f"gripper_open: expected shape (T, A), got {np.shape(gripper_open)}")
    t = g.shape[0]
    if v.shape[0] != t or v.ndim < 2:
        raise ValueError(f"joint_velocities: expected shape (T, ...) with T = {t}, got {v.shape}")
    if t == 0:
        return np.zeros(0, dtype=np.int64)
    state = g >= 0.5
    rest = np.all(np.abs(v.reshape(t, -1)) < velocity_tolerance, axis=1)
    keys: List[int] = []
    buffer = 0
    for i in range(1, t):
        changed = bool(np.any(state[i] != state[i - 1]))
        is_last = i == t - 1
        steady = (i + 1 < t and np.all(state[i] == state[i + 1]) and np.all(state[i] == state[i - 1])
                  and (i < 2 or np.all(state[i] == state[i - 2])))
        stopped = buffer <= 0 and rest[i] and steady and i < t - 2
        buffer = stopped_buffer if stopped else buffer - 1
        if changed or stopped or is_last:
            keys.append(i)
    if len(keys) > 1 and keys[-2] == keys[-1] - 1:
        del keys[-2]
    return np.asarray(keys, dtype=np.int64)


# ----------------------------------------------------------------------------- episodes

@dataclass
class Episode:
    """One demonstration: T keyframes.

    Attributes:
        obs: key -> (T, ...) observation at each keyframe (``object_slots`` (T,S,F) float32, ...).
        actions: (T, 16) next keypose at each keyframe.
        history: (T, 3, 16) last 3 executed keyposes before each keyframe, oldest first.
        task, seed, variation, arm, instruction, success: episode attributes.
        info: key -> (T, ...) optional per-step extras (e.g. executor report fields).
    """

    obs: Dict[str, np.ndarray]
    actions: np.ndarray
    history: np.ndarray
    task: str
    seed: int
    variation: int = 0
    arm: str = "both"
    instruction: str = ""
    success: bool = True
    info: Dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    @property
    def keyposes(self) -> np.ndarray:
        """(T + 1, 16) keyframe poses: the initial pose, then every executed keypose."""
        return np.concatenate([self.history[:1, -1], self.actions], axis=0)

    def validate(self) -> "Episode":
        """Check shapes, dtypes and attributes; raises ValueError naming the offending field."""
        a = np.asarray(self.actions)
        if a.ndim != 2 or a.shape[1] != ACTION_DIM:
            raise ValueError(f"actions: expected shape (T, {ACTION_DIM}), got {a.shape}")
        t = a.shape[0]
        if t == 0:
            raise ValueError("actions: an episode needs at least one keyframe (T >= 1)")
        if not np.all(np.isfinite(a)):
            raise ValueError("actions: expected finite values (found NaN or Inf)")
        h = np.asarray(self.history)
        if h.shape != (t, HISTORY_LEN, ACTION_DIM):
            raise ValueError(f"history: expected shape ({t}, {HISTORY_LEN}, {ACTION_DIM}), got {h.shape}")
        if not np.all(np.isfinite(h)):
            raise ValueError("history: expected finite values (found NaN or Inf)")
        if not self.obs:
            raise ValueError("obs: expected at least one observation key")
        for group, arrays in (("obs", self.obs), ("info", self.info)):
            for key, value in arrays.items():
                if not isinstance(key, str) or not key or "/" in key:
                    raise ValueError(f"{group}: invalid key {key!r} (non-empty string without '/')")
                value = np.asarray(value)
                if value.ndim == 0 or value.shape[0] != t:
                    raise ValueError(f"{group}/{key}: expected leading dimension T = {t}, got shape {value.shape}")
                if value.dtype.kind not in "biuf":
                    raise ValueError(f"{group}/{key}: expected a numeric or bool array, got dtype {value.dtype}")
        if self.arm not in ARMS:
            raise ValueError(f"arm: expected one of {ARMS}, got {self.arm!r}")
        if not isinstance(self.task, str) or not self.task:
            raise ValueError(f"task: expected a non-empty string, got {self.task!r}")
        return self


# ----------------------------------------------------------------------------- writer

def robomimic_env_args(tasks: List[str]) -> Dict:
    """robomimic's ``env_args`` of a file holding demos of ``tasks``: the Gymnasium id of the task
    (``gymnasium.make(env_name, **env_kwargs)`` rebuilds the environment; a file of several tasks
    names them in ``env_kwargs["tasks"]``)."""
    if len(tasks) == 1:
        return {"env_name": f"energyaction/{tasks[0]}-v0", "type": ROBOMIMIC_GYM_TYPE,
                "env_kwargs": {"obs_mode": "state", "action_mode": "keypose"}}
    return {"env_name": "energyaction", "type": ROBOMIMIC_GYM_TYPE,
            "env_kwargs": {"tasks": list(tasks), "obs_mode": "state", "action_mode": "keypose"}}


_IMAGE_MIN_PIXELS = 32 * 32


def _is_image(value: np.ndarray) -> bool:
    return value.ndim >= 3 and value.shape[1] * value.shape[2] >= _IMAGE_MIN_PIXELS


def _array_sha256(value: np.ndarray) -> str:
    """sha256 of an array's dtype, shape and C-order bytes."""
    a = np.ascontiguousarray(value)
    h = hashlib.sha256(f"{a.dtype.str}|{a.shape}|".encode())
    h.update(memoryview(a).cast("B") if a.size else b"")
    return h.hexdigest()


def _attr_token(value) -> str:
    """Canonical text of an HDF5 attribute value as h5py reads it back."""
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray):
        return f"array:{_array_sha256(value)}"
    if isinstance(value, np.generic):
        value = value.item()
    return f"{type(value).__name__}:{value!r}"


def _content_sha256(f) -> str:
    """File-level hash: file attributes, then per demo (index order) its attributes and the
    ``sha256`` attribute of every dataset (sorted paths). Reads metadata only."""
    h = hashlib.sha256(b"energyaction.demos content v2\n")
    for key in sorted(f.attrs.keys()):
        if key != "content_sha256":
            h.update(f"/@{key}={_attr_token(f.attrs[key])}\n".encode())
    data = f["data"]
    for key in sorted(data.attrs.keys()):
        h.update(f"/data@{key}={_attr_token(data.attrs[key])}\n".encode())
    n = int(data.attrs.get("num_demos", 0))
    for k in range(n):
        g = data[f"demo_{k}"]
        for key in sorted(g.attrs.keys()):
            h.update(f"demo_{k}@{key}={_attr_token(g.attrs[key])}\n".encode())
        paths: List[str] = []
        g.visit(paths.append)
        for name in sorted(paths):
            obj = g[name]
            if isinstance(obj, _h5py().Dataset):
                h.update(f"demo_{k}/{name}#{_attr_token(obj.attrs.get('sha256', ''))}\n".encode())
    return h.hexdigest()


class DemoWriter:
    """Write demonstrations to an HDF5 file atomically.

    Episodes are assembled in memory; :meth:`close` writes the file to ``path`` in one atomic write
    (an ``OSError`` naming ``path`` on a full disk or read-only folder, nothing left behind).
    Leaving a ``with`` block through an exception (or calling :meth:`abort`) discards everything
    and leaves ``path`` untouched. Every dataset gets fletcher32 and a ``sha256`` attribute; the
    file gets ``content_sha256`` (module docstring).

    Args:
        path: destination ``.h5`` file.
        overwrite: replace an existing ``path`` (default: refuse with FileExistsError).
        attrs: file-level attributes (str, numbers, lists/dicts stored as JSON strings).
        compression: h5py filter for image observations (``"gzip"``, ``"lzf"`` or None).
    """

    _serial = 0

    def __init__(self, path: str, *, overwrite: bool = False, attrs: Optional[Mapping] = None,
                 compression: Optional[str] = "gzip"):
        h5py = _h5py()
        self.path = os.fspath(path)
        self._file = None
        if os.path.exists(self.path) and not overwrite:
            raise FileExistsError(f"path: {self.path} exists (pass overwrite=True to replace it)")
        directory = os.path.dirname(os.path.abspath(self.path))
        if not os.path.isdir(directory):
            raise FileNotFoundError(f"path: directory {directory} does not exist")
        if not os.access(directory, os.W_OK | os.X_OK):
            raise PermissionError(13, f"directory {directory} is not writable", self.path)
        self._compression = compression
        DemoWriter._serial += 1
        # In-memory file (nothing touches the disk before close); the name only identifies it.
        self._file = h5py.File(f"{self.path}.{os.getpid()}.{DemoWriter._serial}.inmemory", "w", driver="core",
                               backing_store=False)
        self._file.attrs["format"] = FORMAT_NAME
        self._file.attrs["format_version"] = FORMAT_VERSION
        from . import __version__
        self._file.attrs["created_by"] = f"energyaction {__version__}"
        for key, value in (attrs or {}).items():
            self._file.attrs[key] = _attr_value(value)
        self._data = self._file.create_group("data")
        self._count = 0
        self._total = 0
        self._tasks: Dict[str, int] = {}

    def __len__(self) -> int:
        return self._count

    def _dataset(self, group, key: str, value: np.ndarray, image: bool = False) -> None:
        kwargs = dict(fletcher32=True)
        if value.ndim == 0 or value.size == 0:
            kwargs = {}  # filters need a chunked, non-empty dataset
        elif image:
            kwargs.update(compression=self._compression, chunks=(1,) + value.shape[1:], shuffle=True)
        ds = group.create_dataset(key, data=value, **kwargs)
        ds.attrs["sha256"] = _array_sha256(value)

    def add(self, episode: Episode) -> int:
        """Append one episode (validated); returns its index k (group ``data/demo_k``)."""
        if self._file is None:
            raise ValueError("DemoWriter: file already closed")
        episode.validate()
        g = self._data.create_group(f"demo_{self._count}")
        g.attrs["task"] = episode.task
        g.attrs["seed"] = int(episode.seed)
        g.attrs["variation"] = int(episode.variation)
        g.attrs["arm"] = episode.arm
        g.attrs["instruction"] = episode.instruction
        g.attrs["success"] = bool(episode.success)
        g.attrs["num_samples"] = len(episode)
        self._dataset(g, "actions", np.asarray(episode.actions, dtype=np.float64))
        self._dataset(g, "history", np.asarray(episode.history, dtype=np.float64))
        done = np.zeros(len(episode), dtype=np.int64)
        done[-1] = 1
        self._dataset(g, "rewards", done.astype(np.float64) * float(bool(episode.success)))
        self._dataset(g, "dones", done)
        self._tasks.setdefault(episode.task, len(self._tasks))
        for group_name, arrays in (("obs", episode.obs), ("info", episode.info)):
            if group_name == "info" and not arrays:
                continue
            sub = g.create_group(group_name)
            for key in sorted(arrays):
                value = np.asarray(arrays[key])
                self._dataset(sub, key, value, image=bool(self._compression) and _is_image(value))
        self._count += 1
        self._total += len(episode)
        return self._count - 1

    def close(self) -> str:
        """Finish the file and write it to ``path`` atomically; returns ``path``.
        Raises OSError naming ``path`` when it cannot be written (nothing is left behind)."""
        if self._file is None:
            return self.path
        f = self._file
        try:
            self._data.attrs["num_demos"] = self._count
            self._data.attrs["total"] = self._total
            self._data.attrs["env_args"] = json.dumps(robomimic_env_args(list(self._tasks)))
            f.attrs["content_sha256"] = _content_sha256(f)
            f.flush()
            image = f.id.get_file_image()
        finally:
            self._file = None
            f.close()
        atomic_write(self.path, image)
        return self.path

    def abort(self) -> None:
        """Discard everything written so far; ``path`` is left untouched."""
        if self._file is not None:
            f, self._file = self._file, None
            f.close()

    def __enter__(self) -> "DemoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __del__(self):
        try:
            self.abort()
        except Exception:
            pass


def _attr_value(value):
    if isinstance(value, (str, bytes, bool, int, float, np.integer, np.floating)):
        return value
    if isinstance(value, np.ndarray):
        return value
    return json.dumps(value)


# ----------------------------------------------------------------------------- reader

class DemoReader:
    """Read an energyaction demonstration file (validated on open).

    Raises:
        FileNotFoundError: ``path`` does not exist.
        energyaction.FileFormatError (a ValueError): the file is not HDF5, is truncated or corrupt
            (checksum or content-hash mismatch), is an HDF5 file of another format, has a newer
            format version, a demo group is malformed, or (when read) an array has the wrong dtype
            or non-finite values; the message names the file.

    Version-1 files (no content hashes) are read with an :class:`energyaction.IntegrityWarning`.
    """

    def __init__(self, path: str):
        h5py = _h5py()
        self.path = os.fspath(path)
        self._file = None
        if not os.path.exists(self.path):
            raise FileNotFoundError(f"path: {self.path} does not exist")
        if os.path.isdir(self.path):
            raise FileFormatError(f"{self.path}: is a directory, expected an HDF5 demonstration file")
        try:
            self._file = h5py.File(self.path, "r")
        except PermissionError as e:
            raise PermissionError(e.errno, e.strerror or str(e), self.path) from None
        except Exception as e:  # OSError, or anything h5py raises on garbage
            raise FileFormatError(f"{self.path}: not a readable HDF5 file (truncated, corrupt or not HDF5): {e}") \
                from None
        try:
            self._validate()
        except BaseException:
            self._file.close()
            self._file = None
            raise

    def _fail(self, message: str):
        raise FileFormatError(f"{self.path}: {message}")

    def _validate(self) -> None:
        f = self._file
        h5py = _h5py()

        def dataset(g, name: str, where: str):
            obj = g.get(name)
            if not isinstance(obj, h5py.Dataset):
                self._fail(f"{where}: expected a dataset, got {type(obj).__name__}")
            return obj

        try:
            fmt = f.attrs.get("format")
            version = f.attrs.get("format_version")
            if isinstance(fmt, bytes):
                fmt = fmt.decode()
            if not isinstance(fmt, str) or fmt != FORMAT_NAME:
                self._fail(f"not an energyaction demonstration file (attribute 'format' is {fmt!r}, "
                           f"expected {FORMAT_NAME!r})")
            try:
                version = int(version)
            except (TypeError, ValueError):
                self._fail(f"unsupported format_version {version!r} (this reader supports 1..{FORMAT_VERSION})")
            if version > FORMAT_VERSION or version < 1:
                self._fail(f"unsupported format_version {version!r} (this reader supports 1..{FORMAT_VERSION})")
            self._version = version
            if not isinstance(f.get("data"), h5py.Group):
                self._fail("missing group 'data'")
            data = f["data"]
            try:
                n = int(data.attrs.get("num_demos", -1))
            except (TypeError, ValueError):
                self._fail(f"group 'data': bad 'num_demos' attribute {data.attrs.get('num_demos')!r}")
            names = [k for k in data.keys() if k.startswith("demo_")]
            if n < 0:
                self._fail("incomplete file (group 'data' lacks 'num_demos'; was the writer closed?)")
            if sorted(names) != sorted(f"demo_{k}" for k in range(n)):
                self._fail(f"expected groups demo_0..demo_{n - 1}, found {len(names)} demo groups")
            self._lengths = []
            for k in range(n):
                g = data[f"demo_{k}"]
                if not isinstance(g, h5py.Group):
                    self._fail(f"data/demo_{k}: expected a group, got {type(g).__name__}")
                for required in ("actions", "history", "obs"):
                    if required not in g:
                        self._fail(f"data/demo_{k}: missing '{required}'")
                actions = dataset(g, "actions", f"data/demo_{k}/actions")
                history = dataset(g, "history", f"data/demo_{k}/history")
                if len(actions.shape) != 2:
                    self._fail(f"data/demo_{k}/actions: expected shape (T, {ACTION_DIM}), got {actions.shape}")
                t = actions.shape[0]
                if actions.shape != (t, ACTION_DIM):
                    self._fail(f"data/demo_{k}/actions: expected shape (T, {ACTION_DIM}), got {actions.shape}")
                if history.shape != (t, HISTORY_LEN, ACTION_DIM):
                    self._fail(f"data/demo_{k}/history: expected shape ({t}, {HISTORY_LEN}, {ACTION_DIM}), "
                               f"got {history.shape}")
                for name, ds in (("actions", actions), ("history", history)):
                    if ds.dtype.kind != "f":
                        self._fail(f"data/demo_{k}/{name}: expected a floating-point dataset, got dtype {ds.dtype}")
                for group in ("obs", "info"):
                    if group not in g:
                        continue
                    if not isinstance(g[group], h5py.Group):
                        self._fail(f"data/demo_{k}/{group}: expected a group")
                    for key in g[group].keys():
                        ds = dataset(g[group], key, f"data/demo_{k}/{group}/{key}")
                        if ds.shape[:1] != (t,):
                            self._fail(f"data/demo_{k}/{group}/{key}: expected leading dimension {t}, got {ds.shape}")
                        if ds.dtype.kind not in "biuf":
                            self._fail(f"data/demo_{k}/{group}/{key}: expected a numeric or bool dataset, "
                                       f"got dtype {ds.dtype}")
                for attr in ("task", "seed", "arm"):
                    if attr not in g.attrs:
                        self._fail(f"data/demo_{k}: missing attribute '{attr}'")
                if _s(g.attrs["arm"]) not in ARMS:
                    self._fail(f"data/demo_{k}: attribute 'arm' is {_s(g.attrs['arm'])!r}, expected one of {ARMS}")
                self._lengths.append(t)
            if version >= 2:
                stored = f.attrs.get("content_sha256")
                if stored is None:
                    self._fail("missing attribute 'content_sha256' (a version-2 file always has one)")
                if _s(stored) != _content_sha256(f):
                    self._fail("content hash mismatch (attribute 'content_sha256'): the file was modified "
                               "or is corrupt")
            else:
                warnings.warn(f"{self.path}: format version 1 (written by an earlier release, no content "
                              f"hashes): integrity not verified", IntegrityWarning, stacklevel=3)
        except FileFormatError:
            raise
        except Exception as e:  # h5py raises OSError/KeyError/RuntimeError/TypeError/... on damaged files
            self._fail(f"corrupt or truncated file ({type(e).__name__}: {e})")

    def _read(self, ds, where: str, finite: bool) -> np.ndarray:
        """Read a whole dataset, check its sha256 (version 2) and finiteness."""
        value = ds[()]
        if self._version >= 2:
            stored = ds.attrs.get("sha256")
            if stored is None or _s(stored) != _array_sha256(value):
                self._fail(f"{where}: content hash mismatch (attribute 'sha256'): the data was modified or is corrupt")
        if finite and value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            self._fail(f"{where}: non-finite values (NaN or Inf)")
        return value

    # --------------------------------------------------------------- access
    @property
    def attrs(self) -> Dict[str, object]:
        """File-level attributes (JSON strings decoded where possible)."""
        out = {}
        for key, value in self._file.attrs.items():
            if isinstance(value, bytes):
                value = value.decode()
            if isinstance(value, str) and value[:1] in "[{":
                try:
                    value = json.loads(value)
                except ValueError:
                    pass
            out[key] = value
        return out

    def __len__(self) -> int:
        return len(self._lengths)

    @property
    def lengths(self) -> List[int]:
        """Keyframes per episode."""
        return list(self._lengths)

    def obs_keys(self) -> List[str]:
        return sorted(self._file["data/demo_0/obs"].keys()) if len(self) else []

    def episode(self, i: int, obs_keys: Optional[Iterable[str]] = None) -> Episode:
        """Episode ``i`` (0 <= i < len), all arrays loaded; ``obs_keys`` restricts the observations."""
        if not isinstance(i, (int, np.integer)) or not 0 <= int(i) < len(self):
            raise IndexError(f"i: expected 0 <= i < {len(self)}, got {i!r}")
        g = self._file[f"data/demo_{int(i)}"]
        keys = list(g["obs"].keys()) if obs_keys is None else list(obs_keys)
        missing = [k for k in keys if k not in g["obs"]]
        if missing:
            raise KeyError(f"obs_keys: {missing} not in {sorted(g['obs'].keys())}")
        where = f"data/demo_{int(i)}"
        try:
            obs = {k: self._read(g["obs"][k], f"{where}/obs/{k}", True) for k in keys}
            info = {k: self._read(v, f"{where}/info/{k}", False) for k, v in g["info"].items()} if "info" in g else {}
            actions = self._read(g["actions"], f"{where}/actions", True)
            history = self._read(g["history"], f"{where}/history", True)
            a = g.attrs
            return Episode(obs=obs, actions=actions, history=history, task=_s(a["task"]),
                           seed=int(a["seed"]), variation=int(a.get("variation", 0)), arm=_s(a["arm"]),
                           instruction=_s(a.get("instruction", "")), success=bool(a.get("success", True)),
                           info=info)
        except FileFormatError:
            raise
        except Exception as e:  # fletcher32 mismatch (OSError), undecodable attributes, ...
            self._fail(f"{where}: cannot read (truncated or corrupt: {type(e).__name__}: {e})")

    def episodes(self) -> Iterator[Episode]:
        for i in range(len(self)):
            yield self.episode(i)

    def keyframes(self, i: int) -> np.ndarray:
        """(T + 1, 16) keyframe poses of episode ``i`` (initial pose, then each executed keypose)."""
        return self.episode(i, obs_keys=[]).keyposes

    def samples(self, obs_keys: Optional[Iterable[str]] = None) -> Dict[str, np.ndarray]:
        """All (observation, keypose history, next keypose) samples, stacked over episodes.

        Returns:
            ``{"obs/<key>": (N, ...), "history": (N, 3, 16), "target": (N, 16), "episode": (N,) int64,
            "step": (N,) int64, "arm": (N,) int64 (0 left, 1 right, 2 both)}``.
        """
        keys = self.obs_keys() if obs_keys is None else list(obs_keys)
        parts: Dict[str, List[np.ndarray]] = {f"obs/{k}": [] for k in keys}
        parts.update(history=[], target=[], episode=[], step=[], arm=[])
        for i in range(len(self)):
            ep = self.episode(i, obs_keys=keys)
            t = len(ep)
            for k in keys:
                parts[f"obs/{k}"].append(ep.obs[k])
            parts["history"].append(ep.history)
            parts["target"].append(ep.actions)
            parts["episode"].append(np.full(t, i, dtype=np.int64))
            parts["step"].append(np.arange(t, dtype=np.int64))
            parts["arm"].append(np.full(t, ARM_CODES[ep.arm], dtype=np.int64))
        if not len(self):
            empty = {"history": np.zeros((0, HISTORY_LEN, ACTION_DIM)), "target": np.zeros((0, ACTION_DIM))}
            empty.update({k: np.zeros(0, dtype=np.int64) for k in ("episode", "step", "arm")})
            return empty
        return {k: np.concatenate(v, axis=0) for k, v in parts.items()}

    def close(self) -> None:
        if getattr(self, "_file", None) is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> "DemoReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _s(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)
