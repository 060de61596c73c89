"""Tasks over the Bullet dual-Panda scene (``energyaction.sim``).

A :class:`SimTask` builds its bodies once (``_create``), snapshots the scene, and on every reset
restores that snapshot and teleports the bodies to seeded random poses (``_place``), so resets are
fast and the same seed always gives the bit-identical initial state.

Grasps are physical (finger friction); the scene's grasp assist is off unless a task is made with
``grasp_assist=True`` (no built-in expert relies on it).
"""
from __future__ import annotations

import abc
from typing import ClassVar, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .. import assets as _scene_files
from .. import render as _render
from .base import ARMS, ObjectState, Task
from .geometry import canonical_quat, matrix_to_quat, quat_from_axis_angle, quat_multiply, quat_to_matrix
from .poses import ARM_Y, horizontal, keypose, side_sign

__all__ = ["SimTask", "Body", "flip_about_approach"]


def _densify(points: np.ndarray, step: float) -> np.ndarray:
    """Points along the polyline through ``points`` (N, 3), at most ``step`` m apart (ends kept)."""
    out = [points[0]]
    for a, b in zip(points[:-1], points[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
    return np.asarray(out)


def flip_about_approach(quat) -> np.ndarray:
    """``quat`` turned by pi about its approach (z) axis: the same grasp for a parallel gripper."""
    return canonical_quat(quat_multiply(quat, quat_from_axis_angle([0, 0, 1], np.pi)))

HIDDEN = (0.0, 0.0, -2.0)  # parking spot below the table for bodies until _place moves them
#: The six standard cameras of the scene (``energyaction.render.STANDARD_CAMERAS``).
CAMERAS = tuple(_render.STANDARD_CAMERAS)


class Body:
    """A body of the task scene: scene id, slot type, size (full extents, m) for the observation."""

    def __init__(self, body_id: int, type: str, size: Sequence[float], link: int = -1):
        self.id = int(body_id)
        self.type = type
        self.size = np.asarray(size, dtype=np.float64)
        self.link = link  # link whose frame is the slot pose (-1 = base)


class SimTask(Task):
    """Task on the dual-Panda Bullet scene. Subclasses implement ``_create`` (add bodies once),
    ``_place(rng)`` (randomise), ``_slots()``, ``_expert()``, ``_success()``, ``_instruction()``.

    Args (besides Task's): grasp_assist: enable the scene's grasp assist (weld held objects; off
    by default, the built-in experts do not use it). physics: a named preset of physics and
    executor settings (``sim.PHYSICS_PRESETS``: "default", "fast", "reference"). scene_options:
    DualPandaScene options (physics settings, e.g. ``solver_iterations``) overriding the preset's.
    executor_options: ``execute_keyposes`` options (e.g. ``velocity_scale``); a keypose runs with
    the preset's, then the task class's ``executor``, then these.
    """

    #: ExecutorOptions overrides for this task's keyposes.
    executor: ClassVar[Dict[str, object]] = {}
    #: Physics steps after placing the objects (let them settle).
    settle_steps: ClassVar[int] = 24

    def __init__(self, seed: int = 0, *, arm: Optional[str] = None, variation: Optional[int] = None,
                 grasp_assist: bool = False, physics: str = "default",
                 scene_options: Optional[Dict[str, object]] = None,
                 executor_options: Optional[Dict[str, object]] = None):
        from .. import sim
        self._sim = sim
        if scene_options is not None and not isinstance(scene_options, dict):
            raise ValueError(f"scene_options: expected a dict of DualPandaScene options, got {scene_options!r}")
        preset_scene, self._preset_executor = sim.physics_preset(physics)
        #: Name of the physics preset (``sim.PHYSICS_PRESETS``).
        self.physics = physics
        #: Executor options given to this instance (over the preset's and the class's ``executor``).
        self.executor_options = sim.check_executor_options(executor_options or {})
        self.world = sim.DualPandaScene(grasp_assist=bool(grasp_assist), **{**preset_scene, **(scene_options or {})})
        self.scene = self.world.scene
        from ..kinematics import HOME_Q
        self._executor_ik = dict(num_restarts=8, position_tolerance=1e-4, orientation_tolerance=1e-3,
                                 max_iterations=300, rest_pose=HOME_Q)
        self._create()
        self._home = self.world.snapshot()
        super().__init__(seed, arm=arm, variation=variation)

    # ------------------------------------------------------------------ scene helpers
    def add_box(self, size, position=HIDDEN, *, mass=0.1, rgba=(0.8, 0.3, 0.2, 1.0), friction=0.8, name="") -> int:
        return self.scene.add_box(size, position, mass=mass, rgba=rgba, name=name, lateral_friction=friction)

    def add_cylinder(self, radius, length, position=HIDDEN, *, mass=0.1, rgba=(0.8, 0.3, 0.2, 1.0), friction=0.8,
                     name="") -> int:
        return self.scene.add_cylinder(radius, length, position, mass=mass, rgba=rgba, name=name,
                                       lateral_friction=friction)

    def add_sphere(self, radius, position=HIDDEN, *, mass=0.1, rgba=(0.8, 0.3, 0.2, 1.0), friction=0.8,
                   name="", **contact) -> int:
        return self.scene.add_sphere(radius, position, mass=mass, rgba=rgba, name=name, lateral_friction=friction,
                                     **contact)

    def add_asset(self, file_name: str, position=HIDDEN, *, fixed_base=False, name="") -> int:
        """Load ``scenes/tasks/<file_name>``."""
        return self.scene.load_urdf(_scene_files.path(f"tasks/{file_name}"), position, fixed_base=fixed_base, name=name)

    def pose(self, body_id: int, link: int = -1) -> Tuple[np.ndarray, np.ndarray]:
        """World (position (3,), quaternion xyzw (4,)) of a link frame (-1 = base)."""
        m = np.asarray(self.scene.link_pose(body_id, link))
        return m[:3, 3].copy(), matrix_to_quat(m[:3, :3])

    def position(self, body_id: int, link: int = -1) -> np.ndarray:
        return self.pose(body_id, link)[0]

    def set_pose(self, body_id: int, position, quat=(0, 0, 0, 1)) -> None:
        self.scene.set_base_pose(body_id, np.asarray(position, float), canonical_quat(quat))
        if not self.scene.is_fixed_base(body_id):
            self.scene.set_base_velocity(body_id, np.zeros(3), np.zeros(3))

    def joint(self, body_id: int, name: str) -> float:
        return float(self.scene.joint_positions(body_id)[self.scene.joint_index(body_id, name)])

    def set_joint(self, body_id: int, name: str, value: float) -> None:
        q = np.array(self.scene.joint_positions(body_id), dtype=float)
        q[self.scene.joint_index(body_id, name)] = value
        self.scene.set_joint_positions(body_id, q)

    def link(self, body_id: int, name: str) -> int:
        return int(self.scene.link_index(body_id, name))

    def set_color(self, body_id: int, rgba, link=None) -> None:
        """Recolour a body (every link, or ``link``)."""
        self.scene.set_rgba(body_id, rgba, link=link)

    def arm(self, name: str):
        return self.world.arm(name)

    def held(self, arm: str) -> int:
        """Body id held by ``arm``'s gripper (-1 if none)."""
        held = self.world.arm(arm).held_object()
        return -1 if held is None else int(held)

    def touching(self, arm: str) -> List[int]:
        """Bodies touching ``arm``'s fingers."""
        return [int(b) for b in self.world.arm(arm).finger_contacts()]

    def tcp(self, arm: str) -> Tuple[np.ndarray, np.ndarray]:
        m = np.asarray(self.world.arm(arm).tcp_pose())
        return m[:3, 3].copy(), matrix_to_quat(m[:3, :3])

    def current_arm_pose(self, arm: str) -> np.ndarray:
        """8-D keypose of ``arm`` now (g = commanded gripper state)."""
        p, q = self.tcp(arm)
        return keypose(p, q, self.world.arm(arm).gripper_command)

    def path_cost(self, arm: str, poses, reference_q=None, *, continuous_after_first: bool = False) -> float:
        """Joint travel (rad, L2) of ``arm`` through ``poses`` ((position (3,), quaternion (4,)) in
        order, each IK warm-started at the previous solution, the first at ``reference_q`` (default
        the current joints)); inf if any pose is unreachable, folds the arm into the table or
        touches the scene with a link other than the fingers. The IK settings are the executor's
        (same tolerances, restarts, null-space pull towards home), so the solutions are the ones the
        executor will move to. A solution that needed random IK restarts (a jump to another arm
        configuration) costs 2 rad extra; with ``continuous_after_first`` such a jump, or any joint
        moving more than 1 rad, after the first pose makes the path infeasible (for motions that must
        keep the arm's configuration, e.g. while holding a door)."""
        a = self.world.arm(arm)
        q = a.joint_positions() if reference_q is None else np.asarray(reference_q, dtype=float)
        cost = 0.0
        for k, (position, quat) in enumerate(poses):
            target = np.eye(4)
            target[:3, :3] = quat_to_matrix(quat)
            target[:3, 3] = position
            r = a.chain.ik(target, q, **self._executor_ik)
            if not (r.converged and self._clear_of_table(a, r.q) and not self._collides(arm, r.q)):
                return np.inf
            if continuous_after_first and k > 0 and (r.restarts > 0 or np.abs(r.q - q).max() > 1.0):
                return np.inf
            cost += float(np.linalg.norm(r.q - q)) + (2.0 if r.restarts > 0 else 0.0)
            q = r.q
        return cost

    def orient(self, arm: str, positions, quats, *, reference_q=None, step: float = 0.01,
               fallback=()) -> np.ndarray:
        """Pick a reachable grasp orientation for a motion through ``positions``.

        ``positions``: (3,) or (N, 3) TCP positions visited in order with the same orientation; the
        straight segments between them are checked every ``step`` m (as the executor's Cartesian
        mode follows them).
        ``quats``: candidate quaternions, each also tried turned by pi about its approach axis (the
        same grasp for the parallel gripper). Among candidates feasible along the whole motion
        (see :meth:`path_cost`) the one with the least joint travel wins; ``fallback`` candidates are
        tried the same way only when none of ``quats`` is feasible. If none is feasible the first
        candidate is returned (the executor then reports the failure)."""
        points = _densify(np.atleast_2d(np.asarray(positions, dtype=float)), step)
        cands = [quats] if np.ndim(quats) == 1 else list(quats)
        for tier in (cands, list(fallback)):
            best, best_cost = None, np.inf
            for quat in tier:
                for cand in (canonical_quat(quat), flip_about_approach(quat)):
                    cost = self.path_cost(arm, [(p, cand) for p in points], reference_q)
                    if cost < best_cost:
                        best, best_cost = cand, cost
            if best is not None:
                return best
        return canonical_quat(cands[0])

    def _collides(self, arm: str, q) -> bool:
        """True when ``arm`` at joint positions ``q`` (the rest of the scene as it is) would touch
        anything with a link other than its fingers (probe: teleport, one step, restore)."""
        a = self.world.arm(arm)
        fingers = set(a.finger_links)
        snap = self.world.snapshot()
        try:
            a.set_joint_positions(q)
            self.world.step(1)
            hits = [c for c in self.scene.contacts(a.body_id)
                    if (c.link_a if c.body_a == a.body_id else c.link_b) not in fingers]
        finally:
            self.world.restore(snap)
        return bool(hits)

    @staticmethod
    def _clear_of_table(arm, q, margin: float = 0.06) -> bool:
        """True when the elbow and wrist link origins (panda_link3..panda_link7) are at least
        ``margin`` m above the table top (rejects IK solutions that fold the arm into the table)."""
        poses = arm.chain.link_poses(q)
        names = arm.chain.link_names
        return all(poses[names.index(f"panda_link{i}")][2, 3] > margin for i in range(3, 8))

    def side_grasps(self, heading: float, roll: float = 0.0, pitches=(0.0, 0.3, 0.6),
                    yaws=(0.0,)) -> List[np.ndarray]:
        """Horizontal-approach orientations along ``heading`` (+ each of ``yaws``), tilted down by
        each of ``pitches``."""
        return [horizontal(heading + y, pitch=p, roll=roll) for y in yaws for p in pitches]

    def arm_y(self, arm: Optional[str] = None) -> float:
        return ARM_Y[arm or self.arm]

    def side(self, arm: Optional[str] = None) -> float:
        return side_sign(arm or self.arm)

    # ------------------------------------------------------------------ Task hooks
    def _build(self, rng: np.random.Generator) -> None:
        self.world.restore(self._home)
        self._place(rng)
        self.world.step(self.settle_steps)

    def _objects(self) -> List[ObjectState]:
        out = []
        for body in self._slots():
            p, q = self.pose(body.id, body.link)
            out.append(ObjectState(body.type, p, q, body.size))
        return out

    def _proprio(self) -> np.ndarray:
        out = np.zeros((2, 16))
        for k, name in enumerate(ARMS):
            a = self.world.arm(name)
            out[k, :8] = self.current_arm_pose(name)
            out[k, 8:15] = np.asarray(a.joint_positions())
            out[k, 15] = a.gripper_opening()
        return out

    def _current_keypose(self) -> np.ndarray:
        return np.concatenate([self.current_arm_pose("left"), self.current_arm_pose("right")])

    def keypose_executor_options(self, cartesian: bool) -> Dict[str, object]:
        """``execute_keyposes`` options of one keypose: the physics preset's, then the class's
        ``executor`` (what the task needs), then this instance's ``executor_options``."""
        return {"stop_on_failure": False, **self._preset_executor, **self.executor, **self.executor_options,
                "cartesian": bool(cartesian)}

    def _execute(self, action: np.ndarray, cartesian: bool) -> Dict[str, object]:
        # Canonical world before every keypose: the outcome depends only on the physical state and
        # the action, not on probes made since the last keypose (see orient), so replaying the
        # recorded actions reproduces an episode bit for bit.
        self.world.restore(self.world.snapshot())
        r = self.world.execute_keyposes(action[None, :], **self.keypose_executor_options(cartesian))
        return {"reached": bool(r.success), "why": ",".join(f"{a}:{s}" for a, s in zip(ARMS, r.status)),
                "reached_left": bool(r.reached[0]), "reached_right": bool(r.reached[1]),
                "duration": float(r.duration), "steps": int(r.steps),
                "phase_steps": [sum(getattr(s, k) for s in r.segments)
                                for k in ("move_steps", "settle_steps", "gripper_steps")],
                "arm_contacts": int(r.arm_arm_contact_events), "arm_contact_steps": int(r.arm_arm_contact_steps),
                "peak_arm_force": float(r.peak_arm_arm_force), "peak_force": float(r.peak_contact_force)}

    def render(self, cameras: Sequence[str], size: int = 128) -> Dict[str, np.ndarray]:
        """Images of the named cameras (``energyaction.render`` over the scene's camera rig):
        ``{"<camera>_rgb": (size, size, 3) uint8, "<camera>_depth": (size, size) float32 m (0 = nothing)}``.
        Raises ValueError for unknown cameras and RuntimeError without EGL."""
        images = self._camera_images(cameras, size)
        out = {}
        for cam, im in images.items():
            out[f"{cam}_rgb"] = np.asarray(im.rgb, dtype=np.uint8)
            out[f"{cam}_depth"] = np.asarray(im.depth, dtype=np.float32)
        return out

    def point_cloud(self, cameras: Sequence[str], size: int = 128, *, crop_min=None, crop_max=None,
                    voxel_size: float = 0.0, num_points: int = 0, seed: int = 0):
        """World-frame point cloud fused over ``cameras`` (``energyaction.render.fused_point_cloud``:
        crop to [crop_min, crop_max] m, voxel downsampling, seeded resampling to ``num_points``).
        Returns (points (N, 3) float64 m, colors (N, 3) uint8)."""
        from .. import render
        images = self._camera_images(cameras, size)
        cloud = render.fused_point_cloud(list(images.values()), crop_min=crop_min, crop_max=crop_max,
                                         voxel_size=voxel_size, num_points=num_points, seed=seed)
        return np.asarray(cloud.points), np.asarray(cloud.colors, dtype=np.uint8)

    def _camera_images(self, cameras: Sequence[str], size: int):
        cameras = [cameras] if isinstance(cameras, str) else list(cameras)
        unknown = [c for c in cameras if c not in CAMERAS]
        if unknown:
            raise ValueError(f"cameras: unknown camera(s) {unknown}; valid: {', '.join(CAMERAS)}")
        if int(size) < 16:
            raise ValueError(f"size: expected >= 16 pixels, got {size}")
        return self.world.render(cameras, width=int(size), height=int(size), segmentation=False)

    # ------------------------------------------------------------------ subclass hooks
    @abc.abstractmethod
    def _create(self) -> None:
        """Add the task's bodies to the scene (called once)."""

    @abc.abstractmethod
    def _place(self, rng: np.random.Generator) -> None:
        """Teleport the bodies to a seeded random initial state (self.arm, self.variation are set)."""

    @abc.abstractmethod
    def _slots(self) -> List[Body]:
        """Bodies of the observation, in slot order."""
