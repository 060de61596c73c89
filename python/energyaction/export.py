"""``energyaction export``: demonstrations (energyaction HDF5) to the LeRobot dataset format.

    energyaction export --format lerobot --demos runs/cache/demos/a.h5 b.h5 --out runs/lerobot/dual --fps 2

Writes the LeRobotDataset v2.1 layout (what ``lerobot.datasets.lerobot_dataset.LeRobotDataset``
reads from a local root)::

    meta/info.json             codebase_version "v2.1", fps, features, totals, path templates
    meta/tasks.jsonl           {"task_index", "task"}: one per distinct instruction
    meta/episodes.jsonl        {"episode_index", "tasks", "length"}
    meta/episodes_stats.jsonl  {"episode_index", "stats": {feature: {min, max, mean, std, count}}}
    data/chunk-000/episode_000000.parquet   one row per keyframe (pyarrow)
    videos/chunk-000/observation.images.<camera>/episode_000000.mp4   when cameras were collected

Features (one frame = one keyframe of a demonstration; docs/design.md §2, §6):

- ``action`` (16,) float32: the next keypose ``[a_L; a_R]`` (world frame, m, quaternion xyzw,
  gripper 1 open / 0 closed);
- ``observation.state`` (32,) float32: ``proprio`` of both arms (per arm TCP keypose 8, joints 7
  rad, finger opening 1 m);
- ``observation.environment_state`` (S*F,) float32: the flattened object slots;
- ``observation.history`` (48,) float32: the last three executed keyposes, oldest first;
- ``observation.images.<camera>`` (H, W, 3) video: the ``<camera>_rgb`` images (AV1 via PyAV,
  H.264 when AV1 is unavailable), present when the demos were collected with cameras;
- ``next.reward``, ``next.done``, ``timestamp`` (s, ``frame_index / fps``), ``frame_index``,
  ``episode_index``, ``index``, ``task_index``.

Needs ``pyarrow`` (``pip install ".[export]"``) and, for cameras, ``av``. The output folder is
built in a temporary folder next to ``out`` and renamed into place (no half-written dataset).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

CODEBASE_VERSION = "v2.1"
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
VIDEO_PATH = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
ROBOT_TYPE = "dual_panda"
#: Keypose rate of the exported frames (keyposes per second of the default executor).
DEFAULT_FPS = 2

_ARM_NAMES = [f"{arm}_{c}" for arm in ("left", "right") for c in ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper")]
_PROPRIO_NAMES = [f"{arm}_{c}" for arm in ("left", "right") for c in
                  ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper", *(f"joint{j}" for j in range(1, 8)), "opening")]


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ValueError("format: the LeRobot export needs pyarrow (pip install \".[export]\")") from None
    return pa, pq


def _video_codec():
    """(codec, pixel format) PyAV can encode with: AV1 (LeRobot's default) or H.264."""
    try:
        import av
    except ImportError:
        raise ValueError("cameras: exporting camera videos needs PyAV (pip install av)") from None
    for codec in ("libsvtav1", "libx264", "h264"):
        try:
            av.codec.Codec(codec, "w")
            return codec, "yuv420p"
        except Exception:  # noqa: BLE001 - PyAV raises its own error types per build
            continue
    raise ValueError("cameras: this PyAV build has no AV1 or H.264 encoder")


@contextlib.contextmanager
def _calling_thread_scheduling_kept():
    """Restores the calling thread's scheduling policy, priority and CPU affinity on exit.

    SVT-AV1 (PyAV's AV1 encoder) run as root switches the thread that opens the encoder to
    SCHED_FIFO priority 99; every thread and process it starts afterwards inherits that, and a
    real-time busy thread can then starve the rest of the machine for good. Exporting a dataset
    must not change how the caller's process is scheduled."""
    if not hasattr(os, "sched_getscheduler"):  # not Linux: nothing to keep
        yield
        return
    policy, param, cpus = os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0)
    try:
        yield
    finally:
        if (os.sched_getscheduler(0), os.sched_getparam(0)) != (policy, param):
            os.sched_setscheduler(0, policy, param)
        if os.sched_getaffinity(0) != cpus:
            os.sched_setaffinity(0, cpus)


def _encode_video(frames: np.ndarray, path: Path, fps: int, codec: str, pix_fmt: str) -> None:
    """(T, H, W, 3) uint8 RGB frames → ``path`` (mp4); the caller's scheduling is left as it was."""
    import av
    t, h, w, _ = frames.shape
    if h % 2 or w % 2:
        raise ValueError(f"cameras: video frames need even sizes for {pix_fmt}, got {h}x{w}")
    path.parent.mkdir(parents=True, exist_ok=True)
    with _calling_thread_scheduling_kept(), av.open(str(path), "w") as container:
        stream = container.add_stream(codec, rate=int(fps))
        stream.width, stream.height, stream.pix_fmt = w, h, pix_fmt
        if codec == "libsvtav1":
            stream.options = {"preset": "12"}
        for img in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


def _stats(values: np.ndarray) -> Dict[str, list]:
    v = np.asarray(values, dtype=np.float64)
    v = v.reshape(v.shape[0], -1) if v.ndim > 1 else v.reshape(-1, 1)
    return {"min": v.min(0).tolist(), "max": v.max(0).tolist(), "mean": v.mean(0).tolist(),
            "std": v.std(0).tolist(), "count": [int(v.shape[0])]}


def _image_stats(frames: np.ndarray) -> Dict[str, list]:
    """LeRobot's per-channel image statistics, values in [0, 1], shape (3, 1, 1)."""
    f = frames.astype(np.float64) / 255.0
    per = lambda fn: [[[float(x)]] for x in fn(f, axis=(0, 1, 2))]  # noqa: E731
    return {"min": per(np.min), "max": per(np.max), "mean": per(np.mean), "std": per(np.std),
            "count": [int(frames.shape[0])]}


def _cameras(keys: Sequence[str]) -> List[str]:
    return sorted(k[:-len("_rgb")] for k in keys if k.endswith("_rgb"))


def export_lerobot(demos: Sequence, out, *, fps: int = DEFAULT_FPS, videos: bool = True,
                   overwrite: bool = False) -> Dict:
    """Write the demonstrations of ``demos`` (HDF5 files) as a LeRobot dataset in ``out``;
    returns ``meta/info.json``. ``videos``: encode the ``<camera>_rgb`` observations (when present)."""
    from .data import DemoReader
    pa, pq = _pyarrow()
    demos = [Path(p) for p in demos]
    if not demos:
        raise ValueError("demos: expected at least one demonstration file")
    if int(fps) < 1:
        raise ValueError(f"fps: expected >= 1, got {fps}")
    out = Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"out: {out} exists (pass overwrite=True / --overwrite to replace it)")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{out.name}-", dir=out.parent))
    try:
        info = _write(demos, tmp, int(fps), bool(videos), pa, pq, DemoReader)
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return info


def _write(demos, root: Path, fps: int, videos: bool, pa, pq, DemoReader) -> Dict:
    tasks: Dict[str, int] = {}
    episodes, stats_lines = [], []
    features: Optional[Dict] = None
    cameras: List[str] = []
    codec = None
    index = 0
    for path in demos:
        with DemoReader(str(path)) as reader:
            keys = reader.obs_keys()
            for needed in ("proprio", "object_slots"):
                if needed not in keys:
                    raise ValueError(f"demos: {path} has no '{needed}' observations")
            cams = _cameras(keys) if videos else []
            if features is None:
                cameras = cams
                if cameras:
                    codec = _video_codec()
            elif cams != cameras:
                raise ValueError(f"demos: {path} has cameras {cams}, the first file {cameras} (export them separately)")
            for i in range(len(reader)):
                ep = reader.episode(i)
                e = len(episodes)
                t = len(ep)
                instruction = ep.instruction or ep.task
                task_index = tasks.setdefault(instruction, len(tasks))
                state = np.asarray(ep.obs["proprio"], np.float32).reshape(t, -1)
                env_state = np.asarray(ep.obs["object_slots"], np.float32).reshape(t, -1)
                hist = np.asarray(ep.history, np.float32).reshape(t, -1)
                action = np.asarray(ep.actions, np.float32)
                done = np.zeros(t, bool)
                done[-1] = True
                reward = done.astype(np.float32) * float(ep.success)
                columns = {
                    "action": action, "observation.state": state, "observation.environment_state": env_state,
                    "observation.history": hist, "next.reward": reward, "next.done": done,
                    "timestamp": (np.arange(t) / fps).astype(np.float32), "frame_index": np.arange(t, dtype=np.int64),
                    "episode_index": np.full(t, e, np.int64), "index": np.arange(index, index + t, dtype=np.int64),
                    "task_index": np.full(t, task_index, np.int64)}
                if features is None:
                    features = _features(columns, ep, cameras, fps, codec)
                arrays = {k: (pa.array(list(v), type=pa.list_(pa.float32(), v.shape[1])) if v.ndim == 2
                              else pa.array(v)) for k, v in columns.items()}
                target = root / DATA_PATH.format(episode_chunk=e // CHUNKS_SIZE, episode_index=e)
                target.parent.mkdir(parents=True, exist_ok=True)
                pq.write_table(pa.table(arrays), target)
                stats = {k: _stats(v) for k, v in columns.items()}
                for cam in cameras:
                    frames = np.asarray(ep.obs[f"{cam}_rgb"], np.uint8)
                    key = f"observation.images.{cam}"
                    _encode_video(frames, root / VIDEO_PATH.format(episode_chunk=e // CHUNKS_SIZE, video_key=key,
                                                                   episode_index=e), fps, *codec)
                    stats[key] = _image_stats(frames)
                episodes.append({"episode_index": e, "tasks": [instruction], "length": t})
                stats_lines.append({"episode_index": e, "stats": stats})
                index += t
    if not episodes:
        raise ValueError(f"demos: no episodes in {[str(p) for p in demos]}")
    meta = root / "meta"
    meta.mkdir(parents=True, exist_ok=True)
    jsonl = lambda rows: "".join(json.dumps(r) + "\n" for r in rows)  # noqa: E731
    (meta / "tasks.jsonl").write_text(jsonl({"task_index": i, "task": t} for t, i in tasks.items()))
    (meta / "episodes.jsonl").write_text(jsonl(episodes))
    (meta / "episodes_stats.jsonl").write_text(jsonl(stats_lines))
    n = len(episodes)
    info = {"codebase_version": CODEBASE_VERSION, "robot_type": ROBOT_TYPE, "total_episodes": n,
            "total_frames": index, "total_tasks": len(tasks), "total_videos": n * len(cameras),
            "total_chunks": (n - 1) // CHUNKS_SIZE + 1, "chunks_size": CHUNKS_SIZE, "fps": fps,
            "splits": {"train": f"0:{n}"}, "data_path": DATA_PATH, "video_path": VIDEO_PATH if cameras else None,
            "features": features}
    (meta / "info.json").write_text(json.dumps(info, indent=4))
    return info


def _features(columns: Dict[str, np.ndarray], ep, cameras: Sequence[str], fps: int, codec) -> Dict:
    names = {"action": _ARM_NAMES, "observation.state": _PROPRIO_NAMES,
             "observation.history": [f"t-{3 - k}.{n}" for k in range(3) for n in _ARM_NAMES]}
    out: Dict[str, Dict] = {}
    for key, v in columns.items():
        dtype = {"f": "float32", "b": "bool", "i": "int64"}[v.dtype.kind]
        shape = [int(v.shape[1])] if v.ndim == 2 else [1]
        out[key] = {"dtype": dtype, "shape": shape, "names": names.get(key) if v.ndim == 2 else None}
    for cam in cameras:
        h, w = ep.obs[f"{cam}_rgb"].shape[1:3]
        out[f"observation.images.{cam}"] = {
            "dtype": "video", "shape": [int(h), int(w), 3], "names": ["height", "width", "channels"],
            "info": {"video.height": int(h), "video.width": int(w), "video.codec": "av1" if codec[0] == "libsvtav1"
                     else "h264", "video.pix_fmt": codec[1], "video.is_depth_map": False, "video.fps": fps,
                     "video.channels": 3, "has_audio": False}}
    return out


# --------------------------------------------------------------------------- CLI

def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--format", required=True, choices=["lerobot"], help="output format (lerobot: LeRobotDataset v2.1)")
    p.add_argument("--demos", nargs="+", required=True, help="demonstration files (energyaction collect)")
    p.add_argument("--out", required=True, help="output dataset folder")
    p.add_argument("--fps", type=int, default=DEFAULT_FPS, help=f"frames (keyposes) per second (default {DEFAULT_FPS})")
    p.add_argument("--no-videos", action="store_true", help="leave the camera images out")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    return p


def run(args: argparse.Namespace) -> int:
    try:
        info = export_lerobot(args.demos, args.out, fps=args.fps, videos=not args.no_videos, overwrite=args.overwrite)
    except FileExistsError as e:
        raise ValueError(str(e)) from None
    print(json.dumps({"out": str(args.out), "episodes": info["total_episodes"], "frames": info["total_frames"],
                      "videos": info["total_videos"]}))
    return 0
