"""Gripper orientations and keypose helpers for scripted experts (TCP frame panda_grasptarget:
z along the fingers (approach), y the finger closing axis)."""
from __future__ import annotations

import numpy as np

from ..action import LEFT_BASE, RIGHT_BASE
from .geometry import canonical_quat, quat_from_axis_angle, quat_multiply, quat_to_matrix

__all__ = ["down", "horizontal", "keypose", "closest_symmetric", "ARM_Y", "side_sign", "rotation_angle"]

#: Lateral base offset of each arm (m), from energyaction.action's bases.
ARM_Y = {"left": float(LEFT_BASE[1]), "right": float(RIGHT_BASE[1])}
_DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # rotation pi about x: approach -z, fingers close along world y


def side_sign(arm: str) -> float:
    """+1 for the left arm (y > 0), -1 for the right arm."""
    return 1.0 if arm == "left" else -1.0


def down(yaw: float = 0.0) -> np.ndarray:
    """Top-down grasp: approach along -z; fingers close along (-sin yaw, cos yaw, 0) (world y at yaw 0)."""
    return canonical_quat(quat_multiply(quat_from_axis_angle([0, 0, 1], yaw), _DOWN))


def horizontal(heading: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """Side grasp: approach along the horizontal direction ``heading`` (rad from +x), tilted down by
    ``pitch``; fingers close horizontally (roll 0) or rotated by ``roll`` about the approach axis
    (roll pi/2: fingers close vertically)."""
    q = quat_from_axis_angle([0, 1, 0], np.pi / 2 + pitch)  # approach +x (tilted down), fingers along y
    q = quat_multiply(q, quat_from_axis_angle([0, 0, 1], roll))
    return canonical_quat(quat_multiply(quat_from_axis_angle([0, 0, 1], heading), q))


def keypose(position, quat, gripper: float) -> np.ndarray:
    """8-D keypose [p, q xyzw, g]."""
    return np.concatenate([np.asarray(position, dtype=np.float64), canonical_quat(quat), [float(gripper)]])


def rotation_angle(q1, q2) -> float:
    """Angle (rad) of the rotation between two quaternions."""
    d = abs(float(np.dot(canonical_quat(q1), canonical_quat(q2))))
    return 2.0 * float(np.arccos(min(1.0, d)))


def closest_symmetric(quat, reference) -> np.ndarray:
    """Of ``quat`` and ``quat`` turned by pi about its approach axis (same grasp for a parallel
    gripper), the one closest to ``reference``."""
    flipped = canonical_quat(quat_multiply(quat, quat_from_axis_angle([0, 0, 1], np.pi)))
    return flipped if rotation_angle(flipped, reference) < rotation_angle(quat, reference) else canonical_quat(quat)


def approach_axis(quat) -> np.ndarray:
    """World direction of the TCP z axis (the approach direction)."""
    return quat_to_matrix(quat)[:, 2]
