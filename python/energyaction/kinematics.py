"""Serial kinematic chains from URDF (C++ core, urdfdom): forward kinematics, Jacobians,
damped-least-squares IK with joint limits, link capsules and arm-to-arm distances.

Units: metres, radians. Poses are 4x4 homogeneous transforms (float64) in the world frame.
The Panda helpers follow the project's dual-arm layout: bases at (0, +0.37, 0) (left) and
(0, -0.37, 0) (right), both facing +x; the TCP is ``panda_grasptarget``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

from . import _core, assets
from ._validate import vector

_k = _core.kinematics

__all__ = [
    "Chain",
    "IkResult",
    "HOME_Q",
    "PANDA_URDF",
    "PANDA_ARM_JOINTS",
    "PANDA_FINGER_JOINTS",
    "DUAL_ARM_BASE_Y",
    "panda",
    "dual_arm_base_pose",
    "segment_distance",
    "min_link_distance",
]

#: Panda home configuration [0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4] (rad), shape (7,).
HOME_Q = np.asarray(_k.panda_home_q(), dtype=np.float64)
HOME_Q.setflags(write=False)
#: Scene-relative path of the project's Panda description (see ``assets.path``).
PANDA_URDF = "robots/panda.urdf"
PANDA_ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
#: Finger joints (prismatic, 0..0.04 m each); joint2 mimics joint1.
PANDA_FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
#: Lateral base offset of the dual-arm layout (m).
DUAL_ARM_BASE_Y = float(_k.dual_arm_base_y)

_DEFAULT_IK_OPTIONS = _k.IkOptions()
_IK_OPTIONS = (
    "max_iterations",
    "position_tolerance",
    "orientation_tolerance",
    "damping",
    "use_orientation",
    "rest_pose",
    "null_space_gain",
    "max_step",
    "limit_margin",
    "num_restarts",
    "seed",
)


#: Caps of Chain.ik's integer options (C++ int / uint64 ranges; more iterations than this never help).
_IK_INT_CAPS = {"max_iterations": 100_000, "num_restarts": 10_000, "seed": 2 ** 64 - 1}


def _pose(x, name: str) -> np.ndarray:
    """Shape check; the C++ core checks finiteness, the last row and the rotation part."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected a 4x4 pose, got {type(x).__name__}") from e
    if a.shape != (4, 4):
        raise ValueError(f"{name}: expected shape (4, 4), got {a.shape}")
    return a


def _renamed(error: ValueError, core_name: str, name: str) -> ValueError:
    msg = str(error)
    if msg.startswith(core_name + ":"):
        return ValueError(name + msg[len(core_name):])
    return error


@dataclass(frozen=True)
class IkResult:
    """Result of :meth:`Chain.ik`. ``q`` (n,) always lies within the joint limits and is finite."""

    q: np.ndarray
    converged: bool
    position_error: float  # m
    orientation_error: float  # rad (0 for position-only IK)
    iterations: int  # total over all attempts
    restarts: int  # restarts used by the returned solution (0 = from q_init)
    status: str  # "converged", "max_iterations" or "stalled"


class Chain:
    """A serial chain base_link -> tip_link of a URDF (n actuated joints, L links on the path).

    Build with :meth:`from_urdf` or :func:`panda`.
    """

    def __init__(self, core_chain: "_k.Chain"):
        if not isinstance(core_chain, _k.Chain):
            raise TypeError("core_chain: expected an energyaction._core.kinematics.Chain (use Chain.from_urdf)")
        self._c = core_chain

    # ------------------------------------------------------------ construction
    @classmethod
    def from_urdf(cls, path: str, base_link: str, tip_link: str) -> "Chain":
        """Parse the URDF at ``path`` and extract the chain ``base_link`` -> ``tip_link``.

        Raises FileNotFoundError (missing file), :class:`energyaction.errors.FileFormatError` (a
        ValueError: malformed URDF, non-finite or non-positive inertial/geometry values, unsupported
        joint; the simulator's loader, so the same checks and messages as
        :meth:`energyaction.sim.Scene.load_urdf`) or ValueError naming ``base_link``/``tip_link``
        (unknown link, tip not reachable from base); messages name the file.
        """
        import os

        if not os.path.isfile(path):
            raise FileNotFoundError(f"{path}: URDF file not found")
        return cls(_k.Chain.from_urdf(str(path), base_link, tip_link))

    @classmethod
    def from_urdf_string(cls, xml: str, base_link: str, tip_link: str, source_name: str = "<string>") -> "Chain":
        """Same as :meth:`from_urdf` for a URDF document in memory."""
        return cls(_k.Chain.from_urdf_string(xml, base_link, tip_link, source_name))

    def copy(self) -> "Chain":
        """Independent copy (own base pose and capsules)."""
        return Chain(self._c.copy())

    # ------------------------------------------------------------ description
    @property
    def num_joints(self) -> int:
        """Number n of actuated (non-fixed) joints."""
        return self._c.num_joints

    @property
    def joint_names(self) -> list:
        return list(self._c.joint_names)

    @property
    def joint_types(self) -> list:
        """'revolute', 'continuous' or 'prismatic' per actuated joint."""
        return [t.name for t in self._c.joint_types]

    @property
    def link_names(self) -> list:
        """Links on the chain, base first, tip last (L names; fixed-joint links included)."""
        return list(self._c.link_names)

    def link_index(self, link: Union[str, int]) -> int:
        """Index in :attr:`link_names` of a link given by name or index."""
        if isinstance(link, (int, np.integer)):
            if not 0 <= int(link) < len(self._c.link_names):
                raise ValueError(f"link: index {int(link)} out of range [0, {len(self._c.link_names)})")
            return int(link)
        return self._c.link_index(link)

    @property
    def lower_limits(self) -> np.ndarray:
        """(n,) lower position limits (rad or m; -inf for continuous joints)."""
        return np.array(self._c.lower_limits)

    @property
    def upper_limits(self) -> np.ndarray:
        """(n,) upper position limits (rad or m; +inf for continuous joints)."""
        return np.array(self._c.upper_limits)

    @property
    def velocity_limits(self) -> np.ndarray:
        return np.array(self._c.velocity_limits)

    @property
    def effort_limits(self) -> np.ndarray:
        return np.array(self._c.effort_limits)

    @property
    def base_pose(self) -> np.ndarray:
        """(4, 4) world pose of the base link (identity by default)."""
        return np.array(self._c.base_pose())

    @base_pose.setter
    def base_pose(self, world_from_base) -> None:
        t = _pose(world_from_base, "world_from_base")
        r = t[:3, :3]
        if np.max(np.abs(r.T @ r - np.eye(3))) > 1e-5 or np.linalg.det(r) <= 0:
            raise ValueError("world_from_base: rotation part is not a proper rotation matrix (orthonormal, det = +1)")
        self._c.set_base_pose(t)

    def set_base_pose(self, world_from_base) -> None:
        self.base_pose = world_from_base

    # ------------------------------------------------------------ kinematics
    def _q(self, q, name: str = "q") -> np.ndarray:
        return vector(name, q, self._c.num_joints)

    def forward(self, q) -> np.ndarray:
        """(4, 4) world pose of the tip link at joint values q (n,)."""
        return self._c.forward(self._q(q))

    def link_poses(self, q) -> np.ndarray:
        """(L, 4, 4) world pose of every link on the chain (order of :attr:`link_names`)."""
        return self._c.link_poses(self._q(q))

    def jacobian(self, q) -> np.ndarray:
        """(6, n) geometric Jacobian at the tip origin, world frame, rows [linear v; angular w]."""
        return self._c.jacobian(self._q(q))

    def jacobian_pseudo_inverse(self, q, damping: float = 0.0) -> np.ndarray:
        """(n, 6) pseudo-inverse of :meth:`jacobian`: the IK sensitivity dq = J^+ [dp; dw].
        damping = 0: exact Moore–Penrose; damping > 0: J^T (J J^T + damping I)^-1."""
        return self._c.jacobian_pseudo_inverse(self._q(q), float(damping))

    def point_jacobian(self, q, link: Union[str, int], point_world) -> np.ndarray:
        """(3, n) world-frame Jacobian of a point rigidly attached to ``link`` (name or index),
        given in world coordinates (3,) at configuration q."""
        p = vector("point_world", point_world, 3)
        if not np.all(np.isfinite(p)):
            raise ValueError(f"point_world: expected finite values (found NaN or Inf), got {p.tolist()}")
        return np.asarray(self._c.point_jacobian(self._q(q), self.link_index(link), p))

    def ik(self, target_pose, q_init, **options) -> IkResult:
        """Inverse kinematics of the tip to ``target_pose`` (4, 4, world) from ``q_init`` (n,).

        Levenberg–Marquardt damped least squares with joint-limit clamping (active set),
        a null-space pull toward ``rest_pose`` and away from the limits, and optional seeded
        random restarts. Options (defaults): max_iterations=200, position_tolerance=1e-5 (m),
        orientation_tolerance=1e-4 (rad), damping=1e-4, use_orientation=True, rest_pose=None (n,),
        null_space_gain=0.1, max_step=0.4, limit_margin=0.05, num_restarts=0, seed=0.
        Unreachable targets give ``converged=False`` with a finite residual; nothing is thrown.
        """
        target = _pose(target_pose, "target_pose")
        q0 = self._q(q_init, "q_init")
        opts = _k.IkOptions() if options else _DEFAULT_IK_OPTIONS
        for key, value in options.items():
            if key not in _IK_OPTIONS:
                raise TypeError(f"ik() got an unknown option {key!r}; valid: {', '.join(_IK_OPTIONS)}")
            if key == "rest_pose":
                value = np.zeros(0) if value is None else self._q(value, "rest_pose")
            elif key in ("max_iterations", "num_restarts", "seed"):
                cap = _IK_INT_CAPS[key]
                try:
                    ok = (not isinstance(value, (bool, np.bool_)) and np.isfinite(value) and int(value) == value
                          and 0 <= int(value) <= cap)
                except (TypeError, ValueError, OverflowError):
                    ok = False
                if not ok:
                    raise ValueError(f"{key}: expected an integer in [0, {cap}], got {value!r}")
                value = int(value)
            elif key == "use_orientation":
                value = bool(value)
            else:
                try:
                    ok = not isinstance(value, (bool, np.bool_, str, bytes)) and np.isfinite(float(value)) \
                        and float(value) >= 0
                except (TypeError, ValueError, OverflowError):
                    ok = False
                if not ok:
                    raise ValueError(f"{key}: expected a finite value >= 0, got {value!r}")
                value = float(value)
            setattr(opts, key, value)
        try:
            r = self._c.ik(target, q0, opts)
        except ValueError as e:
            raise _renamed(e, "target", "target_pose") from None
        return IkResult(
            q=r.q,
            converged=bool(r.converged),
            position_error=float(r.position_error),
            orientation_error=float(r.orientation_error),
            iterations=int(r.iterations),
            restarts=int(r.restarts),
            status=str(r.status),
        )

    def clamp(self, q) -> np.ndarray:
        """q (n,) clamped into the joint limits."""
        return np.array(self._c.clamp(self._q(q)))

    def within_limits(self, q, tolerance: float = 0.0) -> bool:
        return bool(self._c.within_limits(self._q(q), float(tolerance)))

    def random_configuration(self, seed: int) -> np.ndarray:
        """(n,) uniform random configuration within the limits (continuous joints in [-pi, pi])."""
        return np.array(self._c.random_configuration(int(seed)))

    # ------------------------------------------------------------ capsules
    def capsules(self) -> dict:
        """Link capsules in link frames: ``link_index`` (K,), ``a`` (K, 3), ``b`` (K, 3), ``radius`` (K,) m.

        Default: from the chain links' URDF collision primitives (cylinder -> its axis segment,
        sphere -> a point, box -> enclosing capsule along its longest axis)."""
        return self._c.capsules()

    def set_capsules(self, link_index, a, b, radius) -> None:
        """Replace the capsules (arrays as returned by :meth:`capsules`)."""
        li = np.asarray(link_index, dtype=np.int32).reshape(-1)
        self._c.set_capsules(li, np.asarray(a, np.float64).reshape(-1, 3), np.asarray(b, np.float64).reshape(-1, 3),
                             np.asarray(radius, np.float64).reshape(-1))

    def link_capsules(self, q) -> dict:
        """Capsules in the world frame at q: ``link_index`` (K,), ``a`` (K, 3), ``b`` (K, 3), ``radius`` (K,)."""
        return self._c.link_capsules(self._q(q))

    def __repr__(self) -> str:
        return (f"Chain({self.link_names[0]!r} -> {self.link_names[-1]!r}, {self.num_joints} joints, "
                f"source={self._c.source!r})")


def dual_arm_base_pose(arm: str) -> np.ndarray:
    """(4, 4) world pose of the Panda base of ``arm`` ('left' at y=+0.37 m, 'right' at y=-0.37 m)."""
    if arm not in ("left", "right"):
        raise ValueError(f"arm: expected 'left' or 'right', got {arm!r}")
    return np.asarray(_k.dual_arm_base_pose(arm))


def panda(arm: str = "left", tip: str = "panda_grasptarget", urdf: Optional[str] = None) -> Chain:
    """Panda chain ``panda_link0`` -> ``tip`` with the dual-arm base pose of ``arm``.

    ``tip``: 'panda_grasptarget' (TCP, 7 joints), 'panda_hand', 'panda_link8' (flange), or
    'panda_leftfinger' / 'panda_rightfinger' (8 joints: the arm and that finger).
    ``urdf`` defaults to the packaged ``robots/panda.urdf``.
    """
    if arm not in ("left", "right"):
        raise ValueError(f"arm: expected 'left' or 'right', got {arm!r}")
    chain = Chain.from_urdf(urdf if urdf is not None else assets.path(PANDA_URDF), "panda_link0", tip)
    chain.base_pose = dual_arm_base_pose(arm)
    return chain


def segment_distance(p0, p1, q0, q1):
    """Closest points of segments p0-p1 and q0-q1 (each (3,)): (distance, s, t, point_a, point_b)."""
    args = [vector(n, v, 3) for v, n in ((p0, "p0"), (p1, "p1"), (q0, "q0"), (q1, "q1"))]
    d, s, t, pa, pb = _k.segment_distance(*args)
    return float(d), float(s), float(t), np.asarray(pa), np.asarray(pb)


def min_link_distance(chain_a: Chain, q_a, chain_b: Chain, q_b, with_gradient: bool = True) -> dict:
    """Minimum signed capsule distance (m) between two chains (e.g. the two arms) at q_a, q_b.

    Returns dict: distance, capsule_a, capsule_b, point_a (3,), point_b (3,), and with_gradient:
    gradient_a (n_a,), gradient_b (n_b,) = d distance / d q.
    """
    qa = chain_a._q(q_a, "q_a")
    qb = chain_b._q(q_b, "q_b")
    out = _k.min_link_distance(chain_a._c, qa, chain_b._c, qb, bool(with_gradient))
    return {k: (np.asarray(v) if not isinstance(v, (int, float)) else v) for k, v in out.items()}
