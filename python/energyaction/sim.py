"""Bullet physics scene (C++ core on ``btMultiBodyDynamicsWorld``), the dual-Panda world and the
bimanual keypose executor.

Conventions
-----------
* Units: m, kg, s, rad, N, N·m. Quaternions are ``(x, y, z, w)``. Poses returned as 4x4 float64
  homogeneous transforms (world frame), like :mod:`energyaction.kinematics`.
* Bodies have int ids. Links use pybullet's numbering: ``-1`` is the base (URDF root link),
  ``0 .. num_links-1`` the other links in depth-first URDF order. Joints are the movable joints
  (revolute, continuous, prismatic) in the same order. Link/joint arguments accept an index or a name.
* Keypose per arm: ``[p(3), q(4) xyzw, g]`` of the TCP ``panda_grasptarget`` in the world frame,
  ``g = 1`` open, ``g = 0`` closed; a bimanual keypose is ``[left(8); right(8)]`` (16).
* Segmentation ids: ``body_id * 1024 + (link + 1)`` (base = ``body_id * 1024``), background ``-1``;
  see :func:`segmentation_id` / :func:`decode_segmentation_id`.

Physics (defaults = pybullet's, so both are comparable): fixed step 1/240 s, 50 sequential-impulse
iterations, contact ERP 0.08, joint ERP 0.2, friction ERP 0.2, residual threshold 1e-7, implicit
friction cone, collision margin 1 mm. Joint control uses Bullet's joint motor constraint (pybullet's
POSITION_CONTROL model): target velocity ``position_gain * (q* - q) / dt + q_dot + velocity_gain *
(qd* - q_dot)``, clamped to the joint velocity limit, force bounded by ``max_force``; implicit and
stable at 1/240 s. Determinism: same commands from the same state give bit-identical states;
:meth:`Scene.snapshot` / :meth:`Scene.restore` reproduce a continuation bit for bit.

Grasps are physical: friction between the finger pads and the object (finger contact: friction 1.0,
spinning 0.1, stiffness 3e4 N/m, damping 1e3 N·s/m, friction anchor). The optional grasp assist
(``grasp_assist=True``, off by default) welds an object touching both fingers to the hand while the
gripper is closed and is reported by :attr:`Arm.grasp_assist_active`.
"""
from __future__ import annotations

import os
from types import MappingProxyType
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from . import _core, assets, kinematics, render
from ._validate import vector

_s = _core.sim

__all__ = [
    "Scene",
    "DualPandaScene",
    "Arm",
    "Contact",
    "JointInfo",
    "ExecutionReport",
    "SegmentReport",
    "ArmSegmentResult",
    "Snapshot",
    "segmentation_id",
    "decode_segmentation_id",
    "BACKGROUND_ID",
]

#: Segmentation id of background pixels.
BACKGROUND_ID = -1
Snapshot = _s.Snapshot


def _num(name: str, value) -> float:
    """A real number (finiteness is checked by the C++ core); ValueError naming ``name`` otherwise."""
    if isinstance(value, (str, bytes)) or value is None:
        raise ValueError(f"{name}: expected a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name}: expected a real number, got {value!r}") from None


def segmentation_id(body_id: int, link: int) -> int:
    """Segmentation id of ``(body_id, link)``: ``body_id * 1024 + link + 1`` (link -1 = base)."""
    return int(_s.segmentation_id(body_id=int(body_id), link=int(link)))


def decode_segmentation_id(segmentation_id: int) -> Tuple[int, int]:
    """``(body_id, link)`` of a segmentation id; ``(-1, -1)`` for the background (-1)."""
    return tuple(_s.decode_segmentation_id(segmentation_id=int(segmentation_id)))


#: Contact point of the last step (C++ ``ContactPoint``): body/link ids, positions and normal (3,),
#: signed distance (m), normal and friction forces (N); ``help(Contact)``.
Contact = _s.Contact
#: A movable joint (index, name, type, link, limits, effort/velocity limits, damping, friction).
JointInfo = _s.JointInfo


# ------------------------------------------------------------------ Scene
#: The Bullet scene: the C++ ``ea::sim::Scene`` bound as the API itself (links/joints by index or
#: name, per-joint scalars broadcast, keyword options and contact parameters, docstrings in
#: ``cpp/bindings/bind_sim_scene.cpp``; ``help(Scene)``). The camera methods below are the Python-only
#: part (packaged objects; the camera rig and the shared renderer live in :mod:`energyaction.render`); they are added
#: to the bound class, so every scene has them, the dual-Panda world's included.
Scene = _s.Scene


class _ScenePythonMethods:
    """The Python-only methods of :class:`Scene` (packaged assets, energyaction.render's cameras),
    added to the bound class below."""

    def load_object(self, name: str, position=(0.0, 0.0, 0.0), orientation=(0.0, 0.0, 0.0, 1.0),
                    fixed_base: bool = True) -> int:
        """Load a packaged object URDF by name (``"drawer"``, ``"door"``; see ``scenes/objects/``)."""
        return self.load_urdf(assets.path(f"objects/{name}.urdf"), position, orientation, fixed_base=fixed_base)

    @property
    def camera_rig(self) -> "render.CameraRig":
        """Named cameras: the six of :data:`energyaction.render.STANDARD_CAMERAS` (128x128; wrist
        cameras on the frames ``panda_left/panda_hand`` and ``panda_right/panda_hand``) plus the
        ones of :meth:`add_camera`. Frames are ``"<body name>/<link name>"``, ``"<body name>"`` (base) or ``""`` (world)."""
        rig = self.__dict__.get("_camera_rig")
        if rig is None:
            rig = self.__dict__["_camera_rig"] = render.standard_camera_rig()
        return rig

    def add_camera(self, name: str, intrinsics: "render.Intrinsics", parent_frame: str = "",
                   parent_from_camera=None) -> None:
        """Adds (or replaces) camera ``name`` fixed to ``parent_frame`` at ``parent_from_camera``
        (4x4, OpenCV camera frame: x right, y down, z forward; default identity)."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"name: expected a non-empty string, got {name!r}")
        if not isinstance(intrinsics, render.Intrinsics):
            raise ValueError(f"intrinsics: expected energyaction.render.Intrinsics, got {type(intrinsics).__name__}")
        pose = np.eye(4) if parent_from_camera is None else np.asarray(parent_from_camera, dtype=np.float64)
        if pose.shape != (4, 4):
            raise ValueError(f"parent_from_camera: expected shape (4, 4), got {pose.shape}")
        self.camera_rig.set(name=name, intrinsics=intrinsics, parent_frame=str(parent_frame), parent_from_camera=pose)

    def cameras(self, camera_names: Optional[Sequence[str]] = None, width: Optional[int] = None,
                height: Optional[int] = None) -> List["render.Camera"]:
        """Posed cameras at the current state (all rig cameras when ``camera_names`` is None);
        ``width``/``height`` (both or neither) resize their intrinsics."""
        names = self.camera_rig.names() if camera_names is None else camera_names
        if isinstance(names, str):
            names = [names]
        names = list(names)
        if (width is None) != (height is None):
            raise ValueError(f"width: give width and height together, got width={width} height={height}")
        w, h = (0, 0) if width is None else (int(width), int(height))
        if width is not None and (w <= 0 or h <= 0):
            raise ValueError(f"width: expected positive width and height, got {width}x{height}")
        return list(render._r.scene_cameras(scene=self, rig=self.camera_rig, names=names, width=w, height=h))

    def camera(self, name: str, width: Optional[int] = None, height: Optional[int] = None) -> "render.Camera":
        """Posed camera ``name`` (intrinsics + world_from_camera) at the current state."""
        return self.cameras([name], width, height)[0]

    def render(self, camera_names: Optional[Sequence[str]] = None, width: Optional[int] = None,
               height: Optional[int] = None, rgb: bool = True, depth: bool = True,
               segmentation: bool = True) -> Dict[str, "render.CameraImages"]:
        """Images of the named cameras (default: all) at the current state, as
        ``{name: CameraImages(rgb (H, W, 3) uint8, depth (H, W) float32 m (0 = nothing),
        segmentation (H, W) int32 segmentation_id (-1 = background), camera)}``.
        Uses :func:`energyaction.render.shared_renderer`; RuntimeError without EGL."""
        names = self.camera_rig.names() if camera_names is None else camera_names
        names = [names] if isinstance(names, str) else list(names)
        cams = self.cameras(names, width, height)
        outputs = render.shared_renderer()._impl.render_scene(scene=self, cameras=cams, rgb=bool(rgb),
                                                              depth=bool(depth), segmentation=bool(segmentation))
        return {n: render.CameraImages(c, d, s, cam) for n, (c, d, s), cam in zip(names, outputs, cams)}


for _name in ("load_object", "camera_rig", "add_camera", "cameras", "camera", "render"):
    setattr(Scene, _name, _ScenePythonMethods.__dict__[_name])
del _name


# ------------------------------------------------------------------ executor reports
#: Reports of :meth:`DualPandaScene.execute_keyposes`: the C++ structs themselves (``help()`` has their
#: fields): ``ExecutionReport`` (per arm ``reached`` / ``status`` tuples, contacts, ``segments``,
#: ``trajectory``, ``success``, ``collided``) of ``SegmentReport`` (``left`` / ``right``) of
#: ``ArmSegmentResult``.
ExecutionReport = _s.ExecutionReport
SegmentReport = _s.SegmentReport
ArmSegmentResult = _s.ArmSegmentResult


_EXECUTOR_OPTIONS = (
    "cartesian",
    "cartesian_step",
    "velocity_scale",
    "uniform_path_timing",
    "min_segment_time",
    "settle_timeout",
    "settle_velocity",
    "stall_time",
    "rest_speed",
    "joint_tolerance",
    "position_tolerance",
    "orientation_tolerance",
    "gripper_timeout",
    "gripper_settle_velocity",
    "blocked_force",
    "stop_on_failure",
    "record_every",
    "on_record",
    "ik_max_iterations",
    "ik_num_restarts",
    "ik_seed",
    "ik_position_tolerance",
    "ik_orientation_tolerance",
)

#: Executor options and DualPandaScene (physics) options that reproduce the settings before the
#: evaluation-throughput work (issue 16); benchmarks/bench_eval.py measures the defaults against
#: them in the same run on the same seeds.
REFERENCE_EXECUTOR = {"stall_time": 0.0, "velocity_scale": 0.5, "uniform_path_timing": True}
REFERENCE_SCENE: dict = {}


def _frozen_preset(scene: dict, executor: dict) -> Mapping[str, Mapping[str, object]]:
    return MappingProxyType({"scene": MappingProxyType(dict(scene)), "executor": MappingProxyType(dict(executor))})


#: Named physics settings of the simulated tasks: ``{name: {"scene": DualPandaScene options,
#: "executor": execute_keyposes options}}``, chosen with ``tasks.make(..., physics=name)``,
#: ``envs.make_env(..., physics=name)``, ``energyaction eval/experiment --physics name``.
#:
#: - ``"default"``: the settings every committed result, demonstration and test uses.
#: - ``"fast"``: for quick evaluation loops on the bimanual tasks (sweeps, tuning, smoke tests),
#:   not for reported tables or for collecting demonstrations: physics at 120 Hz instead of 240 Hz,
#:   25 solver iterations instead of 50, and the arms moving at the joint velocity limits instead
#:   of half of them (2.2-4x fewer physics steps per keypose on the demo's tasks, each cheaper).
#:   Outcomes are not bit-identical to ``"default"``; measured (docs/results/README.md, "Physics
#:   presets"): trained policies on the demo's tasks keep their success rates within 2.2 points
#:   with the same outcome on 96-100 % of the episodes, but margins between methods can move by
#:   2-4 points (rank methods under "default"); the experts of the 13 bimanual tasks
#:   stay >= 90 % on 20 seeds, but unimanual slide_block_to_target falls to 30 % (push_box 90 %).
#: - ``"reference"``: the executor before the evaluation-throughput work (benchmarks' baseline).
PHYSICS_PRESETS: Mapping[str, Mapping[str, Mapping[str, object]]] = MappingProxyType({
    "default": _frozen_preset({}, {}),
    "fast": _frozen_preset({"time_step": 1.0 / 120.0, "solver_iterations": 25}, {"velocity_scale": 1.0}),
    "reference": _frozen_preset(REFERENCE_SCENE, REFERENCE_EXECUTOR),
})  # read-only: a changed preset would change every task made afterwards


def physics_preset(name: str) -> Tuple[dict, dict]:
    """(DualPandaScene options, executor options) of the preset ``name`` (copies; see
    :data:`PHYSICS_PRESETS`)."""
    if not isinstance(name, str) or name not in PHYSICS_PRESETS:
        raise ValueError(f"physics: expected one of {', '.join(PHYSICS_PRESETS)}, got {name!r}")
    preset = PHYSICS_PRESETS[name]
    return dict(preset["scene"]), dict(preset["executor"])


def _executor_options_struct(options: Mapping[str, object]):
    """``_core`` ExecutorOptions with ``options`` set; TypeError for unknown names, ValueError naming
    the option for a value of the wrong type (ranges are checked by ``execute_keyposes``)."""
    o = _s.ExecutorOptions()
    for name, value in options.items():
        if name not in _EXECUTOR_OPTIONS:
            raise TypeError(f"unexpected executor option {name!r}; expected one of {', '.join(_EXECUTOR_OPTIONS)}")
        if name == "on_record" and value is not None and not callable(value):
            raise ValueError(f"on_record: expected a callable f(t) or None, got {type(value).__name__}")
        try:
            setattr(o, name, value)
        except TypeError:
            expected = type(getattr(_s.ExecutorOptions(), name)).__name__
            raise ValueError(f"{name}: expected a {expected}, got {value!r}") from None
    return o


def check_executor_options(options: dict, name: str = "executor_options") -> dict:
    """``options`` (a dict of :meth:`DualPandaScene.execute_keyposes` options) after checking the
    names and value types; ``cartesian`` is chosen per keypose (``Task.step(cartesian=...)``)."""
    if not isinstance(options, dict):
        raise ValueError(f"{name}: expected a dict of executor options, got {options!r}")
    unknown = sorted(set(options) - set(_EXECUTOR_OPTIONS))
    if unknown:
        raise ValueError(f"{name}: unknown executor option(s) {unknown}; valid: {', '.join(_EXECUTOR_OPTIONS)}")
    if "cartesian" in options:
        raise ValueError(f"{name}: 'cartesian' is chosen per keypose (Task.step(action, cartesian=...)), not here")
    _executor_options_struct(options)
    return dict(options)


# ------------------------------------------------------------------ dual Panda
#: One Panda of a :class:`DualPandaScene`: the C++ ``ea::sim::Arm`` bound as the API itself
#: (``help(Arm)``); :attr:`Arm.chain` below is its Python-only part.
Arm = _s.Arm


def _arm_chain(self) -> "kinematics.Chain":
    """:class:`energyaction.kinematics.Chain` panda_link0 -> panda_grasptarget with this arm's base
    (a copy of the arm's C++ chain, made on first use; changing it does not change the arm)."""
    chain = self.__dict__.get("_chain")
    if chain is None:
        chain = self.__dict__["_chain"] = kinematics.Chain(self.core_chain)
    return chain


Arm.chain = property(_arm_chain)


class DualPandaScene:
    """Table (top at z = 0) and two Pandas facing +x with bases at (0, +-0.37, 0), left at +y,
    at the home pose with open grippers.

    Keywords: ``urdf_path`` (default: the packaged panda.urdf), ``with_table`` (True), ``table_size``
    (3,) m (1.4, 1.8, 0.05), ``table_center_xy`` (2,) m (0.4, 0), ``table_friction`` (0.5), ``home``
    (7,) rad, ``arm_position_gain`` (0.3), ``arm_velocity_gain`` (1.0), ``gripper_force`` (40 N per
    finger), ``gripper_position_gain`` (0.2), ``finger_contact`` (dict of contact parameters,
    defaults in the module docstring), ``grasp_assist`` (False), plus any :class:`Scene` option.
    """

    def __init__(self, *, urdf_path: Optional[str] = None, with_table: bool = True, table_size=(1.4, 1.8, 0.05),
                 table_center_xy=(0.4, 0.0), table_friction: float = 0.5, home=None, arm_position_gain: float = 0.3,
                 arm_velocity_gain: float = 1.0, gripper_force: float = 40.0, gripper_position_gain: float = 0.2,
                 finger_contact: Optional[dict] = None, grasp_assist: bool = False, **scene_options):
        o = _s.DualPandaOptions()
        self._urdf_path = os.fspath(urdf_path) if urdf_path is not None else assets.path("robots/panda.urdf")
        if not os.path.isfile(self._urdf_path):
            raise FileNotFoundError(f"urdf_path: {self._urdf_path}: file not found")
        o.urdf_path = self._urdf_path
        o.scene = _s.scene_options(**scene_options)
        o.with_table = bool(with_table)
        o.table_size = vector("table_size", table_size, 3)
        o.table_center_xy = vector("table_center_xy", table_center_xy, 2)
        o.table_contact = _s.contact_params(lateral_friction=table_friction)
        if home is not None:
            o.home = vector("home", home, 7)
        o.arm_position_gain = _num("arm_position_gain", arm_position_gain)
        o.arm_velocity_gain = _num("arm_velocity_gain", arm_velocity_gain)
        o.gripper_force = _num("gripper_force", gripper_force)
        o.gripper_position_gain = _num("gripper_position_gain", gripper_position_gain)
        if finger_contact is not None:
            o.finger_contact = _s.contact_params(o.finger_contact, **finger_contact)
        o.grasp_assist = bool(grasp_assist)
        self._c = _s.DualPandaScene(options=o)
        self._scene = self._c.scene   # the C++ scene (its handle keeps this world's C++ object alive)
        self._arms = {n: self._c.arm(name=n) for n in ("left", "right")}

    @property
    def scene(self) -> Scene:
        """The underlying :class:`Scene` (add objects, contacts, ...)."""
        return self._scene

    @property
    def core(self) -> "_s.DualPandaScene":
        """The C++ ``energyaction._core.sim.DualPandaScene``."""
        return self._c
    def render(self, camera_names: Optional[Sequence[str]] = None, width: Optional[int] = None,
               height: Optional[int] = None, **channels) -> Dict[str, "render.CameraImages"]:
        """:meth:`Scene.render` of the underlying scene (the six standard cameras by default)."""
        return self._scene.render(camera_names, width, height, **channels)

    def camera(self, name: str, width: Optional[int] = None, height: Optional[int] = None) -> "render.Camera":
        """:meth:`Scene.camera` of the underlying scene."""
        return self._scene.camera(name, width, height)

    def add_camera(self, name: str, intrinsics: "render.Intrinsics", parent_frame: str = "",
                   parent_from_camera=None) -> None:
        """:meth:`Scene.add_camera` of the underlying scene."""
        self._scene.add_camera(name, intrinsics, parent_frame, parent_from_camera)

    def arm(self, name: str) -> Arm:
        """"left" or "right"."""
        if name not in self._arms:
            raise ValueError(f"arm: expected 'left' or 'right', got {name!r}")
        return self._arms[name]

    @property
    def left(self) -> Arm:
        return self._arms["left"]

    @property
    def right(self) -> Arm:
        return self._arms["right"]

    @property
    def table_id(self) -> Optional[int]:
        t = self._c.table_id
        return None if t < 0 else t

    @property
    def time(self) -> float:
        return self._scene.time

    def is_arm_body(self, body_id: int) -> bool:
        return self._c.is_arm_body(body_id=int(body_id))

    def reset_home(self) -> None:
        """Teleport both arms to the home pose with open grippers."""
        self._c.reset_home()

    def step(self, num_steps: int = 1) -> None:
        """Advance the scene (and the grasp assist when enabled)."""
        if int(num_steps) < 0:
            raise ValueError(f"num_steps: expected >= 0, got {num_steps}")
        self._c.step(int(num_steps))

    def arm_arm_contacts(self, max_distance: float = 0.0) -> List[Contact]:
        """Contact points between the two arms (left = A)."""
        return list(self._c.arm_arm_contacts(max_distance=_num("max_distance", max_distance)))

    def __repr__(self) -> str:
        return f"DualPandaScene(bodies={self._scene.num_bodies}, time={self.time:.4f} s)"

    def keyposes(self) -> np.ndarray:
        """Current bimanual keypose (16,) [left(8); right(8)]."""
        return np.concatenate([self.left.keypose(), self.right.keypose()])

    def execute_keyposes(self, keyposes, **options) -> ExecutionReport:
        """Execute bimanual keyposes with both arms at once.

        ``keyposes``: (K, 16) or (16,) rows ``[left(8); right(8)]``, each ``[p, q xyzw, g]`` of the
        TCP in the world. Per keypose: IK for both arms (warm start at the current joints; seeded
        restarts), a synchronised joint-space motion (or, with ``cartesian=True``, straight TCP lines
        by IK along the segment) whose duration is set by the slower arm (``velocity_scale`` of the
        velocity limits at the minimum-jerk peak), a settle phase, then gripper actions (waiting until
        the fingers settle). Unreachable keyposes are reported as ``"ik_failed"`` (that arm holds).

        Options: cartesian, cartesian_step (m), velocity_scale (0.5; 0.75 drops slide_block_to_target to 85%), uniform_path_timing (False:
        each waypoint interval of a Cartesian path gets the time its fastest joint needs at the
        limits; True: waypoints uniform in time, the reference), min_segment_time (s),
        settle_timeout (s), settle_velocity (rad/s), stall_time (s; the settle phase also ends after
        this long at a standstill short of the goal, 0 = wait for settle_timeout), rest_speed (m/s of
        the other bodies for a standstill), joint_tolerance (rad), position_tolerance (m),
        orientation_tolerance (rad), gripper_timeout (s), gripper_settle_velocity (m/s),
        blocked_force (N), stop_on_failure, record_every (steps), on_record (callable ``f(t)``
        called after each trajectory sample, ``t`` s since the call started; it may read or render
        the scene but must not step or modify it), ik_max_iterations, ik_num_restarts, ik_seed,
        ik_position_tolerance, ik_orientation_tolerance. Without ``on_record``, the callback of
        :meth:`set_frame_callback` (if any) is used, every ``every`` steps unless ``record_every``
        is given.
        """
        k = np.asarray(keyposes, dtype=np.float64)
        if k.ndim == 1:
            k = k[None, :]
        if k.ndim != 2 or k.shape[1] != 16:
            raise ValueError(f"keyposes: expected shape (K, 16), got {np.shape(keyposes)}")
        o = _executor_options_struct(options)
        hook = getattr(self, "_frame_hook", None)
        if hook is not None and options.get("on_record") is None:
            o.on_record = hook[0]
            if "record_every" not in options:
                o.record_every = hook[1]
        return self._c.execute_keyposes(keyposes=np.ascontiguousarray(k), options=o)

    def set_frame_callback(self, callback, every: int = 1) -> None:
        """Intermediate physics frames of :meth:`execute_keyposes` (viewers, episode videos):
        ``callback(t)`` runs every ``every`` physics steps (``t``: simulated s since that call
        started; :attr:`time` is the scene clock) while keyposes execute. The callback may read
        and render the scene but must not step or modify it; an exception it raises ends the
        execution. ``callback=None`` removes it."""
        if callback is None:
            self._frame_hook = None
            return
        if not callable(callback):
            raise ValueError(f"callback: expected a callable f(t) or None, got {type(callback).__name__}")
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
            raise ValueError(f"every: expected an integer >= 1 (physics steps), got {every!r}")
        self._frame_hook = (callback, int(every))

    def snapshot(self):
        """Full state (scene + gripper commands + grasp-assist state)."""
        return self._c.snapshot()

    def restore(self, snapshot) -> None:
        if not isinstance(snapshot, _s.DualPandaSnapshot):
            raise ValueError(f"snapshot: expected a DualPandaScene.snapshot() result, got {type(snapshot).__name__}")
        self._c.restore(snapshot=snapshot)
