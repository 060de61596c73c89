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

Files are written to a temporary file in the destination directory and renamed into place on
``close()``, so a reader never sees a half-written file under the final name.
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Mapping, Optional

import numpy as np

FORMAT_NAME = "energyaction.demos"
FORMAT_VERSION = 1
ACTION_DIM = 16
HISTORY_LEN = 3
ARMS = ("left", "right", "both")
ARM_CODES = {"left": 0, "right": 1, "both": 2}
#: robomimic's EnvType.GYM_TYPE (robomimic.envs.env_base): env_args["type"] of these files.
ROBOMIMIC_GYM_TYPE = 2

__all__ = [
    "FORMAT_NAME", "FORMAT_VERSION", "ACTION_DIM", "HISTORY_LEN", "ARMS", "ARM_CODES",
    "Episode", "DemoWriter", "DemoReader", "keypose_history", "keyframe_indices", "atomic_write", "robomimic_env_args",
    "atomic_write_text",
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, _default_mode())
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else bytes(data))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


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


class DemoWriter:
    """Write demonstrations to an HDF5 file atomically.

    Episodes go to a temporary file next to ``path``; :meth:`close` renames it to ``path``.
    Leaving a ``with`` block through an exception (or calling :meth:`abort`) deletes the
    temporary file and leaves ``path`` untouched.

    Args:
        path: destination ``.h5`` file.
        overwrite: replace an existing ``path`` (default: refuse with FileExistsError).
        attrs: file-level attributes (str, numbers, lists/dicts stored as JSON strings).
        compression: h5py filter for image observations (``"gzip"``, ``"lzf"`` or None).
    """

    def __init__(self, path: str, *, overwrite: bool = False, attrs: Optional[Mapping] = None,
                 compression: Optional[str] = "gzip"):
        h5py = _h5py()
        self.path = os.fspath(path)
        if os.path.exists(self.path) and not overwrite:
            raise FileExistsError(f"path: {self.path} exists (pass overwrite=True to replace it)")
        directory = os.path.dirname(os.path.abspath(self.path))
        if not os.path.isdir(directory):
            raise FileNotFoundError(f"path: directory {directory} does not exist")
        fd, self._tmp = tempfile.mkstemp(prefix=".tmp-" + os.path.basename(self.path) + "-", suffix=".h5",
                                         dir=directory)
        os.close(fd)
        os.chmod(self._tmp, _default_mode())
        self._compression = compression
        self._file = h5py.File(self._tmp, "w")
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
        g.create_dataset("actions", data=np.asarray(episode.actions, dtype=np.float64))
        g.create_dataset("history", data=np.asarray(episode.history, dtype=np.float64))
        done = np.zeros(len(episode), dtype=np.int64)
        done[-1] = 1
        g.create_dataset("rewards", data=done.astype(np.float64) * float(bool(episode.success)))
        g.create_dataset("dones", data=done)
        self._tasks.setdefault(episode.task, len(self._tasks))
        for group_name, arrays in (("obs", episode.obs), ("info", episode.info)):
            if group_name == "info" and not arrays:
                continue
            sub = g.create_group(group_name)
            for key in sorted(arrays):
                value = np.asarray(arrays[key])
                if self._compression and _is_image(value):
                    sub.create_dataset(key, data=value, compression=self._compression,
                                       chunks=(1,) + value.shape[1:], shuffle=True)
                else:
                    sub.create_dataset(key, data=value)
        self._count += 1
        self._total += len(episode)
        return self._count - 1

    def close(self) -> str:
        """Finish the file and move it to ``path``; returns ``path``."""
        if self._file is None:
            return self.path
        self._data.attrs["num_demos"] = self._count
        self._data.attrs["total"] = self._total
        self._data.attrs["env_args"] = json.dumps(robomimic_env_args(list(self._tasks)))
        self._file.flush()
        self._file.close()
        self._file = None
        os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Discard everything written so far; ``path`` is left untouched."""
        if self._file is not None:
            self._file.close()
            self._file = None
        if os.path.exists(self._tmp):
            os.unlink(self._tmp)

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
        ValueError: the file is not HDF5, is truncated or corrupt, is an HDF5 file of another
            format, has a newer format version, or a demo group is malformed (message names the file).
    """

    def __init__(self, path: str):
        h5py = _h5py()
        self.path = os.fspath(path)
        if not os.path.exists(self.path):
            raise FileNotFoundError(f"path: {self.path} does not exist")
        try:
            self._file = h5py.File(self.path, "r")
        except OSError as e:
            raise ValueError(f"{self.path}: not a readable HDF5 file (truncated, corrupt or not HDF5): {e}") from None
        try:
            self._validate()
        except BaseException:
            self._file.close()
            raise

    def _fail(self, message: str):
        raise ValueError(f"{self.path}: {message}")

    def _validate(self) -> None:
        f = self._file
        try:
            fmt = f.attrs.get("format")
            version = f.attrs.get("format_version")
            if isinstance(fmt, bytes):
                fmt = fmt.decode()
            if fmt != FORMAT_NAME:
                self._fail(f"not an energyaction demonstration file (attribute 'format' is {fmt!r}, "
                           f"expected {FORMAT_NAME!r})")
            if version is None or int(version) > FORMAT_VERSION or int(version) < 1:
                self._fail(f"unsupported format_version {version!r} (this reader supports 1..{FORMAT_VERSION})")
            if "data" not in f:
                self._fail("missing group 'data'")
            data = f["data"]
            n = int(data.attrs.get("num_demos", -1))
            names = [k for k in data.keys() if k.startswith("demo_")]
            if n < 0:
                self._fail("incomplete file (group 'data' lacks 'num_demos'; was the writer closed?)")
            if sorted(names) != sorted(f"demo_{k}" for k in range(n)):
                self._fail(f"expected groups demo_0..demo_{n - 1}, found {len(names)} demo groups")
            self._lengths = []
            for k in range(n):
                g = data[f"demo_{k}"]
                for required in ("actions", "history", "obs"):
                    if required not in g:
                        self._fail(f"data/demo_{k}: missing '{required}'")
                t = g["actions"].shape[0]
                if g["actions"].shape != (t, ACTION_DIM):
                    self._fail(f"data/demo_{k}/actions: expected shape (T, {ACTION_DIM}), got {g['actions'].shape}")
                if g["history"].shape != (t, HISTORY_LEN, ACTION_DIM):
                    self._fail(f"data/demo_{k}/history: expected shape ({t}, {HISTORY_LEN}, {ACTION_DIM}), "
                               f"got {g['history'].shape}")
                for key, ds in g["obs"].items():
                    if ds.shape[:1] != (t,):
                        self._fail(f"data/demo_{k}/obs/{key}: expected leading dimension {t}, got {ds.shape}")
                for attr in ("task", "seed", "arm"):
                    if attr not in g.attrs:
                        self._fail(f"data/demo_{k}: missing attribute '{attr}'")
                self._lengths.append(t)
        except (OSError, KeyError, RuntimeError) as e:
            self._fail(f"corrupt or truncated file ({type(e).__name__}: {e})")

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
        try:
            keys = list(g["obs"].keys()) if obs_keys is None else list(obs_keys)
            missing = [k for k in keys if k not in g["obs"]]
            if missing:
                raise KeyError(f"obs_keys: {missing} not in {sorted(g['obs'].keys())}")
            obs = {k: g["obs"][k][()] for k in keys}
            info = {k: v[()] for k, v in g["info"].items()} if "info" in g else {}
            a = g.attrs
            return Episode(obs=obs, actions=g["actions"][()], history=g["history"][()], task=_s(a["task"]),
                           seed=int(a["seed"]), variation=int(a.get("variation", 0)), arm=_s(a["arm"]),
                           instruction=_s(a.get("instruction", "")), success=bool(a.get("success", True)),
                           info=info)
        except OSError as e:
            self._fail(f"data/demo_{i}: cannot read (truncated or corrupt: {e})")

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
