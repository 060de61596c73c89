"""Episode videos: frames rendered *during* keypose execution at a steady simulated frame rate.

:class:`FrameRecorder` hooks a :class:`energyaction.sim.DualPandaScene` through
:meth:`~energyaction.sim.DualPandaScene.set_frame_callback` (the C++ executor calls back between
physics steps), renders one named camera or a tiled view of several every ``1 / fps`` simulated
seconds and keeps the frames as ``(H, W, 3)`` uint8 arrays. :func:`write_video` encodes them
(MP4 with H.264 through imageio's ffmpeg plugin, or an animated GIF through Pillow), atomically.

:class:`RecordEpisode` is the Gymnasium wrapper (ManiSkill's ``RecordEpisode``, Gymnasium's
``RecordVideo``, with the intermediate physics frames instead of one frame per keypose), and
:func:`record_episode` runs and records one episode of the expert or of a trained method
(``energyaction record``).
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, List, Optional, Sequence, Union

import gymnasium as gym
import numpy as np

__all__ = ["FrameRecorder", "RecordEpisode", "record_episode", "record_demo_gif", "write_video", "tile_images",
           "EpisodeVideo", "VIDEO_FORMATS", "world_of"]

#: Output formats by file suffix.
VIDEO_FORMATS = (".mp4", ".gif")
#: The camera argument that tiles all six standard cameras.
TILED = "tiled"


def world_of(env_or_task) -> Any:
    """The :class:`energyaction.sim.DualPandaScene` of a TaskEnv (wrapped or not), a Task or a
    scene itself; ValueError for tasks without a Bullet scene (e.g. the kinematic synthetic ones)."""
    obj = env_or_task
    for _ in range(16):
        if hasattr(obj, "execute_keyposes") and hasattr(obj, "set_frame_callback"):
            return obj
        if hasattr(obj, "world"):
            return obj.world
        if hasattr(obj, "task"):
            obj = obj.task
        elif hasattr(obj, "env"):
            obj = obj.env
        else:
            break
    raise ValueError(f"env: expected a Bullet task, TaskEnv or DualPandaScene, got {type(env_or_task).__name__} "
                     f"(kinematic tasks have no scene to render)")


def tile_images(images: Sequence[np.ndarray], columns: Optional[int] = None) -> np.ndarray:
    """Row-major grid of equally sized (H, W, 3) uint8 images (black where the grid is not full)."""
    if len(images) == 0:
        raise ValueError("images: expected at least one image")
    h, w = images[0].shape[:2]
    cols = int(columns or math.ceil(math.sqrt(len(images)) * 1.2))
    cols = max(1, min(cols, len(images)))
    rows = math.ceil(len(images) / cols)
    out = np.zeros((rows * h, cols * w, 3), np.uint8)
    for k, im in enumerate(images):
        if im.shape[:2] != (h, w):
            raise ValueError(f"images: expected equal sizes, got {im.shape[:2]} and {(h, w)}")
        r, c = divmod(k, cols)
        out[r * h:(r + 1) * h, c * w:(c + 1) * w] = im[..., :3]
    return out


def _camera_list(camera: Union[str, Sequence[str]]) -> List[str]:
    from .. import render
    names = list(render.STANDARD_CAMERAS) if camera == TILED else ([camera] if isinstance(camera, str) else
                                                                    list(camera))
    if not names:
        raise ValueError("camera: expected a camera name, a list of names or 'tiled'")
    return names


class FrameRecorder:
    """Renders frames of a scene at ``fps`` (simulated time) while keyposes execute.

    Args:
        world: a DualPandaScene, a Task or a TaskEnv (see :func:`world_of`).
        camera: a camera name of the scene's rig (``energyaction.render.STANDARD_CAMERAS``: front,
            overhead, left_shoulder, right_shoulder, wrist_left, wrist_right, or one added with
            ``add_camera``), a list of names (tiled) or ``"tiled"`` (all six).
        fps: frames per simulated second (a steady rate: one frame whenever the scene clock passes
            the next multiple of 1/fps; physics runs at 240 Hz, so frame times are exact to 1/240 s).
        width, height: pixels of each camera image (multiples of 16 encode without resizing).

    Use as a context manager (or :meth:`start`/:meth:`stop`); :attr:`frames` holds the images,
    :attr:`times` their scene times (s). :meth:`capture` adds a frame now (e.g. after reset).
    """

    def __init__(self, world, camera: Union[str, Sequence[str]] = "front", fps: float = 30.0, width: int = 320,
                 height: int = 240):
        if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps: expected a positive number of frames per second, got {fps!r}")
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 16 <= v <= 4096:
                raise ValueError(f"{name}: expected an integer in [16, 4096] pixels, got {v!r}")
        self.world = world_of(world)
        self.cameras = _camera_list(camera)
        known = set(self.world.scene.camera_rig.names())
        unknown = [c for c in self.cameras if c not in known]
        if unknown:
            raise ValueError(f"camera: unknown camera(s) {unknown}; expected one of {sorted(known)} or 'tiled'")
        self.fps = float(fps)
        self.width, self.height = int(width), int(height)
        self.frames: List[np.ndarray] = []
        self.times: List[float] = []
        self._next = None
        self._active = False
        step = self.world.scene.time_step
        every = 1.0 / (self.fps * step)
        # Call back exactly at the frame times when the frame period is a whole number of steps.
        self._every = int(round(every)) if abs(every - round(every)) < 1e-6 and every >= 1 else 1

    def render(self) -> np.ndarray:
        """The current view as an (H, W, 3) uint8 image (tiled for several cameras)."""
        images = self.world.render(self.cameras, width=self.width, height=self.height, depth=False,
                                   segmentation=False)
        rgb = [images[c].rgb for c in self.cameras]
        return rgb[0].copy() if len(rgb) == 1 else tile_images(rgb)

    def capture(self) -> None:
        """Append a frame of the current state at the current scene time; the next one follows
        1/fps later (a steady grid of frame times, not drifting with callback granularity)."""
        now = float(self.world.time)
        self.frames.append(self.render())
        self.times.append(now)
        period = 1.0 / self.fps
        self._next = now + period if self._next is None else self._next + period
        while self._next <= now + 1e-9:
            self._next += period

    def _on_record(self, _t: float) -> None:
        if self._next is None or float(self.world.time) + 1e-9 >= self._next:
            self.capture()

    def start(self) -> "FrameRecorder":
        if self._active:
            return self
        self.world.set_frame_callback(self._on_record, every=self._every)
        self._active = True
        return self

    def stop(self) -> None:
        if self._active:
            self.world.set_frame_callback(None)
            self._active = False

    def reset(self) -> None:
        """Forget the frames (a new episode); the next frame is taken at the next callback."""
        self.frames, self.times, self._next = [], [], None

    def __enter__(self) -> "FrameRecorder":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def write_video(path: Union[str, os.PathLike], frames: Sequence[np.ndarray], fps: float,
                quality: int = 7) -> Path:
    """Encode ``frames`` ((H, W, 3) uint8, equal sizes) to ``path`` (.mp4: H.264 yuv420p through
    imageio-ffmpeg; .gif: Pillow, looping). Written to a temporary file in the same folder, then
    renamed; the umask's permissions (0644 usually). Returns the path."""
    path = Path(os.fspath(path))
    suffix = path.suffix.lower()
    if suffix not in VIDEO_FORMATS:
        raise ValueError(f"out: expected a file ending in {' or '.join(VIDEO_FORMATS)}, got {str(path)!r}")
    if len(frames) == 0:
        raise ValueError("frames: expected at least one frame")
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive number, got {fps!r}")
    shape = np.asarray(frames[0]).shape
    if len(shape) != 3 or shape[2] != 3:
        raise ValueError(f"frames: expected (H, W, 3) images, got shape {shape}")
    folder = path.parent if str(path.parent) else Path(".")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OSError(f"out: cannot create the folder {str(folder)!r}: {e}") from e
    fd, tmp = tempfile.mkstemp(prefix=".tmp_", suffix=suffix, dir=str(folder))
    os.close(fd)
    try:
        import imageio.v2 as iio
        if suffix == ".mp4":
            # Even sizes for yuv420p; macro_block_size=1 keeps the frame size (no resize warning).
            h, w = shape[0] - shape[0] % 2, shape[1] - shape[1] % 2
            with iio.get_writer(tmp, format="FFMPEG", mode="I", fps=float(fps), codec="libx264", quality=quality,
                                pixelformat="yuv420p", macro_block_size=1) as writer:
                for f in frames:
                    writer.append_data(np.ascontiguousarray(np.asarray(f, np.uint8)[:h, :w]))
        else:
            from PIL import Image
            images = [Image.fromarray(np.asarray(f, np.uint8)) for f in frames]
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                           duration=max(20, int(round(1000.0 / fps))), loop=0, optimize=False)
        from ..data import _default_mode
        os.chmod(tmp, _default_mode())
        os.replace(tmp, path)
    except OSError as e:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise OSError(f"out: cannot write the video {str(path)!r}: {e}") from e
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


class RecordEpisode(gym.Wrapper):
    """Gymnasium wrapper recording ``rgb_array`` videos of whole episodes with the intermediate
    physics frames of every keypose (not one frame per ``step``).

    Wraps a :class:`energyaction.envs.TaskEnv` of a Bullet task. Each ``reset`` starts an episode
    (one frame of the reset state); each ``step`` adds the frames rendered while the keypose
    executes; when an episode ends (terminated or truncated), on the next ``reset`` or on
    ``close``, it is written to ``<video_folder>/<name_prefix>-episode-<k>.<format>`` (``k`` from 0)
    unless ``save=False``. :attr:`frames` holds the current episode's frames, :attr:`videos` the
    written paths. ``render()`` returns the last frame (``render_mode = "rgb_array"``).

    It is a ``gymnasium.Wrapper`` subclass (isinstance checks, ``unwrapped``, spaces).
    """

    def __init__(self, env, video_folder: Optional[Union[str, os.PathLike]] = None, *,
                 camera: Union[str, Sequence[str]] = "front", fps: float = 30.0, width: int = 320,
                 height: int = 240, name_prefix: str = "energyaction", video_format: str = "mp4",
                 save: bool = True):
        super().__init__(env)
        if video_format not in ("mp4", "gif"):
            raise ValueError(f"video_format: expected 'mp4' or 'gif', got {video_format!r}")
        if save and video_folder is None:
            raise ValueError("video_folder: expected a folder when save=True")
        self.video_folder = Path(video_folder) if video_folder is not None else None
        self.name_prefix = str(name_prefix)
        self.video_format = video_format
        self.save = bool(save)
        self.recorder = FrameRecorder(env, camera=camera, fps=fps, width=width, height=height)
        self.metadata = dict(getattr(env, "metadata", {}))
        self.metadata["render_fps"] = float(fps)
        self.metadata["render_modes"] = ["rgb_array"]
        self.episode = -1
        self.videos: List[Path] = []
        self._pending = False

    @property
    def render_mode(self) -> str:
        return "rgb_array"

    @property
    def max_keyposes(self) -> int:
        return int(self.env.unwrapped.max_keyposes)

    @property
    def frames(self) -> List[np.ndarray]:
        return self.recorder.frames

    @property
    def fps(self) -> float:
        return self.recorder.fps

    def _flush(self) -> None:
        if self._pending and self.save and self.recorder.frames:
            out = self.video_folder / f"{self.name_prefix}-episode-{self.episode}.{self.video_format}"
            self.videos.append(write_video(out, self.recorder.frames, self.recorder.fps))
        self._pending = False

    def reset(self, **kwargs):
        self._flush()
        self.recorder.stop()
        obs, info = self.env.reset(**kwargs)
        self.episode += 1
        self.recorder.reset()
        self.recorder.capture()
        self.recorder.start()
        self._pending = True
        return obs, info

    def step(self, action):
        if not self._pending:
            raise RuntimeError("RecordEpisode: no episode is running (call reset() first, and again after an "
                               "episode terminated or was truncated)")
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            self.recorder.stop()
            self._flush()
        return obs, reward, terminated, truncated, info

    def render(self):
        return self.recorder.frames[-1] if self.recorder.frames else self.recorder.render()

    def close(self):
        try:
            self.recorder.stop()
            self._flush()
        finally:
            self.env.close()


@dataclass
class EpisodeVideo:
    """Result of :func:`record_episode`: path, frame count, fps, simulated duration (s) of the
    recorded part, keyposes executed, success, and the frames themselves when kept."""

    path: Optional[Path]
    num_frames: int
    fps: float
    duration: float
    keyposes: int
    success: bool
    method: str
    task: str
    seed: int
    frames: List[np.ndarray] = field(default_factory=list, repr=False)


def _actor(method: str, models, kinds, task):
    """(actor or None for the expert, label)."""
    if method == "expert":
        return None
    if models is None:
        raise ValueError(f"models: method {method!r} needs a stage-2 models folder (e.g. "
                         f"runs/demo/stage2/seed0_n20); use method='expert' without trained models")
    from ..eval.methods import MethodOptions, build_actor
    from ..methods import get as method_spec
    from ..modelset import ModelSet
    swap = method_spec(method).kinds
    kinds = swap if swap is not None else tuple(kinds)
    if isinstance(models, ModelSet):
        ms = models
    else:
        folder = Path(os.fspath(models))
        if not folder.is_dir():
            raise OSError(f"models: no such folder {str(folder)!r}")
        ms = ModelSet.load(folder, kinds=kinds)
    return build_actor(method, ms, MethodOptions())


def record_episode(task: str, out: Optional[Union[str, os.PathLike]] = None, *, method: str = "expert",
                   models: Optional[Union[str, os.PathLike]] = None, kinds: Sequence[str] = ("flow", "flow"),
                   camera: Union[str, Sequence[str]] = "front", fps: float = 30.0, seed: int = 0,
                   width: int = 320, height: int = 240, max_keyposes: Optional[int] = None,
                   keep_frames: bool = False) -> EpisodeVideo:
    """Run one episode of ``task`` from task seed ``seed`` and record it (``energyaction record``).

    ``method``: ``"expert"`` (the task's scripted expert, no models needed) or an evaluation
    method (``energyaction.eval.methods``: joint, independent, full, full_alg1, full[ddpm+flow],
    ...) over the stage-2 ``models`` folder with arm ``kinds``; decisions use the evaluation's
    noise seeds (``eval.rollout.decision_seed``). ``out``: .mp4 or .gif (None: frames only, with
    ``keep_frames``). Returns an :class:`EpisodeVideo`."""
    from .. import tasks as task_registry
    from ..envs import make_env
    from ..eval.rollout import decision_seed
    if not isinstance(task, str) or task not in task_registry.names():
        raise ValueError(f"task: expected a registered task name ({', '.join(task_registry.names())}), got {task!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
    if out is not None and Path(os.fspath(out)).suffix.lower() not in VIDEO_FORMATS:
        raise ValueError(f"out: expected a file ending in {' or '.join(VIDEO_FORMATS)}, got {str(out)!r}")
    actor = _actor(str(method), models, kinds, task)
    env = RecordEpisode(make_env(task), None, camera=camera, fps=fps, width=width, height=height, save=False)
    try:
        obs, info = env.reset(seed=int(seed))
        t0 = float(env.recorder.world.time)
        horizon = int(max_keyposes or env.max_keyposes)
        success, n = bool(info.get("success", False)), 0
        if actor is None:
            task_obj = env.unwrapped.task
            for step in task_obj.expert():
                if n >= horizon:
                    break
                obs, _, terminated, truncated, info = env.step(step.action)
                n += 1
                success = bool(info["success"])
                if terminated or truncated:
                    break
        else:
            if hasattr(actor, "reset"):
                actor.reset(info)
            for t in range(horizon):
                d = actor.act(obs, decision_seed(int(seed), t))
                obs, _, terminated, truncated, info = env.step(d.action)
                n += 1
                success = bool(info["success"])
                if terminated or truncated:
                    break
        env.recorder.stop()
        frames = list(env.recorder.frames)
        duration = float(env.recorder.world.time) - t0
    finally:
        env.close()
    path = write_video(out, frames, fps) if out is not None else None
    return EpisodeVideo(path, len(frames), float(fps), duration, n, success, str(method), task, int(seed),
                        frames if keep_frames else [])


def record_demo_gif(models_dir, task: str, seed: int, out, method: str = "full", camera: str = "front",
                    fps: float = 12.0, width: int = 320, height: int = 240) -> Optional[Path]:
    """The README's animated GIF: one episode of ``method`` (composed policy) over the demo's
    stage-2 models, written to ``out``. Used by ``energyaction demo`` after its table: a failure
    (no EGL, missing models) only warns and returns None, so it never fails the demo."""
    import warnings
    try:
        res = record_episode(task, out, method=method, models=models_dir, camera=camera, fps=fps, seed=int(seed),
                             width=width, height=height)
        return res.path
    except Exception as e:  # noqa: BLE001 - the demo's results stand without the GIF
        warnings.warn(f"energyaction demo: episode GIF not written ({type(e).__name__}: {e})", RuntimeWarning,
                      stacklevel=2)
        return None
