"""Gymnasium environments over the task suite.

Every registered task is a Gymnasium id ``"energyaction/<task>-v0"``, registered when
``energyaction`` is imported (:func:`register_envs`; tasks registered later need another call)::

    import gymnasium as gym, energyaction
    env = gym.make("energyaction/push_button-v0", obs_mode="state", render_mode=None)
    envs = gym.make_vec("energyaction/push_button-v0", num_envs=4, vectorization_mode="sync")

``gym.make`` runs the env checker (``disable_env_checker=False``); its keyword arguments are those
of :class:`TaskEnv`. The registered ids default to ``action_mode="normalized"``, Gymnasium's
convention; :func:`make_env` (what the project's own evaluation uses) defaults to
``action_mode="keypose"``.

Action space (``action_mode``):

- ``"keypose"``: (16,) float32 ``[a_L; a_R]``, each arm ``[x, y, z, qx, qy, qz, qw, g]`` in the world
  frame (m; quaternion xyzw; gripper 0 closed .. 1 open), within :data:`ACTION_POSITION_BOUNDS`
  per position axis, [-1, 1] per quaternion entry and [0, 1] for the gripper.
- ``"normalized"``: (16,) float32 in [-1, 1], mapped affinely onto the keypose bounds above
  (:func:`denormalize_action` / :func:`normalize_action`): -1 is the lower and +1 the upper bound
  of each entry; quaternion entries pass unchanged; the gripper maps -1 → 0 (closed), +1 → 1 (open).

``make_env(task_name, obs_mode="state"|"rgbd"|"pointcloud", ...)`` returns a :class:`TaskEnv`
(with ``spec`` set to its registered id's, when the task is registered):

- ``reset(seed=None, options=None) -> (obs, info)``: ``seed`` is the task seed (``reset(seed=s)``
  reproduces ``tasks.make(name, seed=s)``); without a seed the task seed is drawn from the env's
  ``np_random``. ``options`` may hold ``variation`` (int).
- ``step(action) -> (obs, reward, terminated, truncated, info)``: ``action`` (16,) in the action
  space above (keyposes ``[a_L; a_R]``, docs/design.md §2; quaternions are normalised, grippers
  clipped to [0, 1]); both arms move together. ``reward`` = 1 on success else 0; ``terminated`` on success; ``truncated`` after
  ``max_keyposes`` keyposes. ``info``: ``success`` bool, ``arm_contacts`` int (arm-arm contacts during
  this step), ``report`` (the executor report dict), ``instruction`` str.

Observations (``gymnasium.spaces.Dict``):

- always: ``object_slots`` (S, F) float32, ``object_mask`` (S,) int8 0/1 (``MultiBinary``),
  ``proprio`` (2, 16) float32, ``history`` (3, 16) float32 (last three executed keyposes, oldest
  first), ``task_id`` (``Discrete``, index into ``energyaction.tasks.names()``).
- ``"rgbd"``: ``<camera>_rgb`` (H, W, 3) uint8 and ``<camera>_depth`` (H, W) float32 (m, 0 where
  nothing is seen, clipped to :data:`DEPTH_LIMIT`) per camera.
- ``"pointcloud"``: ``points`` (N, 3) float32 world-frame points fused over the cameras
  (``energyaction.render.fused_point_cloud``), cropped to :data:`WORKSPACE`, voxel-downsampled
  (``voxel_size``) and resampled to exactly N (seeded by the episode seed and step),
  ``point_colors`` (N, 3) uint8.
"""
from __future__ import annotations

import copy
from typing import Dict, Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import tasks as task_registry
from .tasks import ACTION_DIM, HISTORY_LEN, NUM_SLOTS, SLOT_FEATURES, Task
from .tasks.scene_task import CAMERAS, SimTask

__all__ = ["TaskEnv", "make_env", "OBS_MODES", "ACTION_MODES", "WORKSPACE", "register_envs", "env_id",
           "normalize_action", "denormalize_action"]

OBS_MODES = ("state", "rgbd", "pointcloud")
ACTION_MODES = ("keypose", "normalized")
#: Namespace of the registered Gymnasium ids.
NAMESPACE = "energyaction"
#: Workspace crop (m, world frame): rows x, y, z; columns min, max.
WORKSPACE = np.array([[-0.1, 1.0], [-0.8, 0.8], [-0.02, 0.8]])
#: Bound (m) of every position in the observation space (objects that fell off the table included).
POSITION_LIMIT = 5.0
#: Margin (m) of the declared finger-opening bounds beyond the fingers' [0, 0.08] m range.
FINGER_OPENING_MARGIN = 0.04
#: Depth images are clipped to this range (m).
DEPTH_LIMIT = 10.0
#: Action bounds (m) for the keypose positions.
ACTION_POSITION_BOUNDS = np.array([[-0.2, 1.1], [-1.0, 1.0], [-0.1, 1.1]])
#: (16,) lower / upper bounds of a keypose action ``[a_L; a_R]`` (positions m, quaternion, gripper).
KEYPOSE_LOW = np.tile(np.concatenate([ACTION_POSITION_BOUNDS[:, 0], -np.ones(4), [0.0]]), 2)
KEYPOSE_HIGH = np.tile(np.concatenate([ACTION_POSITION_BOUNDS[:, 1], np.ones(4), [1.0]]), 2)


def denormalize_action(action) -> np.ndarray:
    """(..., 16) action in [-1, 1] → keypose action (float64), affine per entry onto
    [KEYPOSE_LOW, KEYPOSE_HIGH] (values outside [-1, 1] are clipped first)."""
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    if a.shape[-1:] != (16,):
        raise ValueError(f"action: expected shape (..., 16), got {a.shape}")
    return KEYPOSE_LOW + 0.5 * (a + 1.0) * (KEYPOSE_HIGH - KEYPOSE_LOW)


def normalize_action(keypose) -> np.ndarray:
    """Inverse of :func:`denormalize_action`: (..., 16) keypose action → [-1, 1] (float64, clipped)."""
    k = np.asarray(keypose, dtype=np.float64)
    if k.shape[-1:] != (16,):
        raise ValueError(f"keypose: expected shape (..., 16), got {k.shape}")
    return np.clip(2.0 * (k - KEYPOSE_LOW) / (KEYPOSE_HIGH - KEYPOSE_LOW) - 1.0, -1.0, 1.0)


def env_id(task_name: str, prefix: str = NAMESPACE) -> str:
    """Gymnasium id of a task: ``"<prefix>/<task_name>-v0"``."""
    return f"{prefix}/{task_name}-v0"


class TaskEnv(gym.Env):
    """Gymnasium environment of one task (see the module docstring for spaces and semantics).

    Args:
        task: registered task name or a Task instance.
        obs_mode: "state", "rgbd" or "pointcloud".
        cameras: cameras for "rgbd"/"pointcloud" (default all six).
        image_size: square image resolution (pixels).
        num_points: N of the fused point cloud.
        voxel_size: point-cloud voxel size (m).
        max_keyposes: truncation horizon (default: the task's ``max_keyposes``).
        render_mode: None or "rgb_array" (``render()`` returns the front camera's RGB image).
        action_mode: "keypose" (physical keyposes) or "normalized" ([-1, 1], see the module doc).
        physics: physics preset of the simulated task (``energyaction.sim.PHYSICS_PRESETS``:
            "default", "fast", "reference"); None: "default" for a task name, the instance's own
            preset for a Task instance.
        **task_kwargs: keyword arguments for ``tasks.make`` (``arm``, ``variation``, ...).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, task: Union[str, Task], obs_mode: str = "state", *, cameras: Sequence[str] = CAMERAS,
                 image_size: int = 128, num_points: int = 4096, voxel_size: float = 0.01,
                 max_keyposes: Optional[int] = None, render_mode: Optional[str] = None,
                 action_mode: str = "keypose", physics: Optional[str] = None, **task_kwargs):
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode: expected one of {OBS_MODES}, got {obs_mode!r}")
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode: expected one of {ACTION_MODES}, got {action_mode!r}")
        self.action_mode = action_mode
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        cameras = list(cameras)
        unknown = [c for c in cameras if c not in CAMERAS]
        if unknown:
            raise ValueError(f"cameras: unknown camera(s) {unknown}; valid: {', '.join(CAMERAS)}")
        if obs_mode != "state" and not cameras:
            raise ValueError(f"cameras: obs_mode {obs_mode!r} needs at least one camera")
        if isinstance(task, Task):
            if physics is not None and getattr(task, "physics", "default") != physics:
                raise ValueError(f"physics: the task instance runs the {getattr(task, 'physics', 'default')!r} "
                                 f"preset, not {physics!r} (pass the name, or build the task with physics=...)")
            self.task: Task = task
        else:
            if physics not in (None, "default"):  # tasks without the Bullet scene (no presets) work by default
                if not issubclass(task_registry.task_class(task), SimTask):
                    raise ValueError(f"physics: task {task!r} has no Bullet scene; only 'default' applies, "
                                     f"got {physics!r}")
                task_kwargs = {**task_kwargs, "physics": physics}
            self.task = task_registry.make(task, seed=0, **task_kwargs)
        self.obs_mode = obs_mode
        self.cameras = cameras
        self.image_size = int(image_size)
        self.num_points = int(num_points)
        self.voxel_size = float(voxel_size)
        self.max_keyposes = int(max_keyposes or self.task.max_keyposes)
        self.render_mode = render_mode
        if obs_mode != "state" or render_mode is not None:
            self.task.render(cameras[:1] if cameras else ["front"], self.image_size)  # clear error without EGL now
        self._cloud_seed = 0

        n_tasks = max(len(task_registry.names()), self.task.task_id + 1)
        # Finite bounds: positions within +-POSITION_LIMIT m, unit rotation entries, sizes <= 2 m,
        # joints within +-4 rad, finger opening in [-0.04, 0.12] m: Bullet's joint limits are soft, and
        # fingers wedged against a table or the other arm (random actions do that) pass their
        # [0, 0.08] m range by millimetres to centimetres (-15 mm seen).
        slot_lo = np.concatenate([np.full(3, -POSITION_LIMIT), -np.ones(6), np.zeros(3), np.zeros(SLOT_FEATURES - 12)])
        slot_hi = np.concatenate([np.full(3, POSITION_LIMIT), np.ones(6), np.full(3, 2.0), np.ones(SLOT_FEATURES - 12)])
        pose_lo = np.concatenate([np.full(3, -POSITION_LIMIT), -np.ones(4), [0.0]])
        pose_hi = np.concatenate([np.full(3, POSITION_LIMIT), np.ones(4), [1.0]])
        prop_lo = np.concatenate([pose_lo, np.full(7, -4.0), [-FINGER_OPENING_MARGIN]])
        prop_hi = np.concatenate([pose_hi, np.full(7, 4.0), [0.08 + FINGER_OPENING_MARGIN]])
        f32 = np.float32
        obs = {
            "object_slots": spaces.Box(np.tile(slot_lo, (NUM_SLOTS, 1)).astype(f32),
                                       np.tile(slot_hi, (NUM_SLOTS, 1)).astype(f32), dtype=f32),
            "object_mask": spaces.MultiBinary(NUM_SLOTS),
            "proprio": spaces.Box(np.tile(prop_lo, (2, 1)).astype(f32), np.tile(prop_hi, (2, 1)).astype(f32),
                                  dtype=f32),
            "history": spaces.Box(np.tile(np.tile(pose_lo, 2), (HISTORY_LEN, 1)).astype(f32),
                                  np.tile(np.tile(pose_hi, 2), (HISTORY_LEN, 1)).astype(f32), dtype=f32),
            "task_id": spaces.Discrete(n_tasks),
        }
        s = self.image_size
        if obs_mode == "rgbd":
            for cam in cameras:
                obs[f"{cam}_rgb"] = spaces.Box(0, 255, (s, s, 3), np.uint8)
                obs[f"{cam}_depth"] = spaces.Box(0.0, DEPTH_LIMIT, (s, s), np.float32)
        elif obs_mode == "pointcloud":
            lo = WORKSPACE[:, 0].astype(np.float32)
            hi = WORKSPACE[:, 1].astype(np.float32)
            obs["points"] = spaces.Box(np.tile(lo, (self.num_points, 1)),
                                       np.tile(hi, (self.num_points, 1)), (self.num_points, 3), np.float32)
            obs["point_colors"] = spaces.Box(0, 255, (self.num_points, 3), np.uint8)
        self.observation_space = spaces.Dict(obs)
        if action_mode == "normalized":
            self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
        else:
            self.action_space = spaces.Box(KEYPOSE_LOW.astype(np.float32), KEYPOSE_HIGH.astype(np.float32),
                                           (ACTION_DIM,), np.float32)

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict] = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"variation"}
        if unknown:
            raise ValueError(f"options: unknown keys {sorted(unknown)} (supported: 'variation')")
        task_seed = int(seed) if seed is not None else int(self.np_random.integers(2 ** 31))
        self.task.reset(task_seed, variation=options.get("variation"))
        self._cloud_seed = task_seed * 1000  # resampling seeds: deterministic per episode and step
        return self._obs(), {"success": bool(self.task.success()), "instruction": self.task.instruction,
                             "task_seed": task_seed, "variation": int(self.task.variation), "arm": self.task.arm}

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if self.action_mode == "normalized":
            action = denormalize_action(action)
        report = self.task.step(action)
        success = bool(self.task.success())
        truncated = (not success) and self.task.num_steps >= self.max_keyposes
        info = {"success": success, "arm_contacts": int(report.get("arm_contacts", 0)), "report": report,
                "instruction": self.task.instruction}
        return self._obs(), float(success), success, bool(truncated), info

    def render(self):
        if self.render_mode is None:
            return None
        cam = self.cameras[0] if self.cameras else "front"
        return self.task.render([cam], self.image_size)[f"{cam}_rgb"]

    def close(self):
        pass

    # ------------------------------------------------------------------ helpers
    def _obs(self) -> Dict[str, np.ndarray]:
        o = self.task.observation()
        obs = {"object_slots": o["object_slots"], "object_mask": o["object_mask"].astype(np.int8),
               "proprio": o["proprio"], "history": self.task.history.astype(np.float32),
               "task_id": int(o["task_id"])}
        if self.obs_mode == "rgbd":
            images = self.task.render(self.cameras, self.image_size)
            for c in self.cameras:
                obs[f"{c}_rgb"] = images[f"{c}_rgb"]
                depth = np.nan_to_num(images[f"{c}_depth"], nan=DEPTH_LIMIT, posinf=DEPTH_LIMIT)
                obs[f"{c}_depth"] = np.clip(depth, 0.0, DEPTH_LIMIT).astype(np.float32)
        elif self.obs_mode == "pointcloud":
            pts, cols = self.task.point_cloud(self.cameras, self.image_size, crop_min=WORKSPACE[:, 0],
                                              crop_max=WORKSPACE[:, 1], voxel_size=self.voxel_size,
                                              num_points=self.num_points, seed=self._cloud_seed)
            self._cloud_seed += 1
            obs["points"], obs["point_colors"] = pts.astype(np.float32), cols
        return obs


def make_env(task_name: Union[str, Task], obs_mode: str = "state", **kwargs) -> TaskEnv:
    """Environment of ``task_name`` (see :class:`TaskEnv` for the keyword arguments); its ``spec``
    is the registered id's (with these keyword arguments) when ``task_name`` is registered."""
    env = TaskEnv(task_name, obs_mode, **kwargs)
    if isinstance(task_name, str):
        register_envs()
        spec = gym.registry.get(env_id(task_name))
        if spec is not None:
            spec = copy.deepcopy(spec)
            spec.kwargs = {**spec.kwargs, "obs_mode": obs_mode, "action_mode": "keypose", **kwargs}
            env.spec = spec
    return env


def _make_registered(task_name: str, obs_mode: str = "state", action_mode: str = "normalized", **kwargs) -> TaskEnv:
    """Entry point of the registered ids (normalised actions by default, see the module doc)."""
    return TaskEnv(task_name, obs_mode, action_mode=action_mode, **kwargs)


def register_envs(prefix: str = NAMESPACE) -> None:
    """Register every task with Gymnasium as ``"<prefix>/<task_name>-v0"`` (``gymnasium.make`` with
    the env checker on; keyword arguments are :class:`TaskEnv`'s). Idempotent; ``import energyaction``
    calls it, call it again after registering tasks of your own."""
    for name in task_registry.names():
        eid = env_id(name, prefix)
        if eid not in gym.registry:
            gym.register(id=eid, entry_point="energyaction.envs:_make_registered", kwargs={"task_name": name},
                         disable_env_checker=False, order_enforce=True)
