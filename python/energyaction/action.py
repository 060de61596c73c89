"""Keypose action codec (docs/design.md §2): external actions <-> internal denoising vectors.

Per arm, external ``a = [p (3, m, world), q (4, xyzw), g (1, 1 open / 0 closed)]`` (8 numbers)
and internal ``x = [p_n (3), r6 (6), g_n (1)]`` (10 numbers):

* ``p_n = 2 (p - lower) / (upper - lower) - 1``: position normalised by the arm's world-frame
  workspace box (affine, not clamped).
* ``r6``: the first two columns of ``R(q / |q|)`` (column-major, ``[R[:, 0]; R[:, 1]]``).
* ``g_n = 2 g - 1`` (affine, not clamped).

Decoding Gram–Schmidt-projects ``r6`` back to a rotation and returns the unit quaternion with
``w >= 0``. Bimanual vectors are ``[a_L; a_R]`` (16) and ``[x_L; x_R]`` (20), left first.

Default workspace box, relative to the arm base (base frame = world orientation), metres:
``x in [-0.1, 0.9]``, ``y in [-1.0, 1.0]``, ``z in [-0.1, 0.9]`` (:data:`DEFAULT_BOX_LOWER`,
:data:`DEFAULT_BOX_UPPER`). With the dual-arm layout (left base at (0, +0.37, 0), right at
(0, -0.37, 0)) both arms' internal vectors are base-frame normalised on one scale, so one
network can serve either arm.
"""
from __future__ import annotations

from typing import Any, Optional, Tuple

import numpy as np

from . import _core

_e = _core.energy

__all__ = [
    "ACTION_DIM", "INTERNAL_DIM", "BIMANUAL_ACTION_DIM", "BIMANUAL_INTERNAL_DIM", "DEFAULT_BOX_LOWER",
    "DEFAULT_BOX_UPPER", "LEFT_BASE", "RIGHT_BASE", "ArmCodec", "BimanualCodec",
]

ACTION_DIM = 8
INTERNAL_DIM = 10
BIMANUAL_ACTION_DIM = 16
BIMANUAL_INTERNAL_DIM = 20
#: Default workspace box relative to an arm base, (3,) metres.
DEFAULT_BOX_LOWER = np.asarray(_e.default_box_lower_relative(), dtype=np.float64)
DEFAULT_BOX_UPPER = np.asarray(_e.default_box_upper_relative(), dtype=np.float64)
DEFAULT_BOX_LOWER.setflags(write=False)
DEFAULT_BOX_UPPER.setflags(write=False)
#: World positions of the arm bases (docs/design.md §6), from the C++ layout constant
#: (cpp/common/dual_arm_layout.hpp): left (0, +0.37, 0), right (0, -0.37, 0). The one source for Python.
_BASE_Y = float(_core.kinematics.dual_arm_base_y)
LEFT_BASE = np.array([0.0, _BASE_Y, 0.0])
RIGHT_BASE = np.array([0.0, -_BASE_Y, 0.0])
LEFT_BASE.setflags(write=False)
RIGHT_BASE.setflags(write=False)
#: The same bases by arm name.
ARM_BASES = {"left": LEFT_BASE, "right": RIGHT_BASE}


def _rows(name: str, value: Any, cols: int) -> Tuple[np.ndarray, bool]:
    """(B, cols) float64 C-contiguous array and whether the input was a single (cols,) vector."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a float array of shape (B, {cols}) or ({cols},)") from exc
    single = a.ndim == 1
    if single:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != cols:
        raise ValueError(f"{name}: expected shape (B, {cols}) or ({cols},), got {np.shape(value)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values (found NaN or Inf)")
    return np.ascontiguousarray(a), single


def _point(name: str, value: Any) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (3,):
        raise ValueError(f"{name}: expected shape (3,), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values (found NaN or Inf)")
    return a


class _CodecBase:
    _adim: int
    _xdim: int
    _c: Any

    def encode(self, action) -> np.ndarray:
        """External ``(B, A)`` or ``(A,)`` -> internal ``(B, X)`` or ``(X,)``. Quaternions need not be unit
        (they are normalised) but must be non-zero."""
        a, single = _rows("action", action, self._adim)
        x = np.asarray(self._c.encode(a))
        return x[0] if single else x

    def decode(self, x) -> np.ndarray:
        """Internal ``(B, X)`` or ``(X,)`` -> external ``(B, A)`` or ``(A,)`` with unit quaternions (w >= 0)."""
        xx, single = _rows("x", x, self._xdim)
        a = np.asarray(self._c.decode(xx))
        return a[0] if single else a

    def decode_jacobian(self, x) -> np.ndarray:
        """``d decode / d x``: ``(B, A, X)`` (or ``(A, X)`` for one vector)."""
        xx, single = _rows("x", x, self._xdim)
        J = np.asarray(self._c.decode_jacobian(xx)).reshape(-1, self._adim, self._xdim)
        return J[0] if single else J

    def decode_vjp(self, x, grad_action) -> np.ndarray:
        """``J_dec(x)^T grad_action``: gradient w.r.t. the internal vector from one w.r.t. the action."""
        xx, single = _rows("x", x, self._xdim)
        g, gsingle = _rows("grad_action", grad_action, self._adim)
        if g.shape[0] != xx.shape[0]:
            raise ValueError(f"grad_action: expected {xx.shape[0]} rows (as x), got {g.shape[0]}")
        out = np.asarray(self._c.decode_vjp(xx, g))
        return out[0] if (single and gsingle) else out


class ArmCodec(_CodecBase):
    """Per-arm codec, 8 <-> 10 (module docstring).

    Args:
        lower, upper: world-frame workspace box (3,) metres, ``upper > lower``; default: the
            default box around ``base`` (``base + DEFAULT_BOX_LOWER``, ``base + DEFAULT_BOX_UPPER``).
        base: arm base position (3,) for the default box (default the world origin).
    """

    _adim = ACTION_DIM
    _xdim = INTERNAL_DIM

    def __init__(self, lower=None, upper=None, *, base=None):
        if (lower is None) != (upper is None):
            raise ValueError("lower: give both lower and upper, or neither (default box around base)")
        if lower is not None:
            if base is not None:
                raise ValueError("base: only used for the default box; do not combine with lower/upper")
            self._c = _e.ArmCodec(_point("lower", lower), _point("upper", upper))
        else:
            b = np.zeros(3) if base is None else _point("base", base)
            self._c = _e.ArmCodec.for_base(b)

    @classmethod
    def _wrap(cls, core) -> "ArmCodec":
        obj = cls.__new__(cls)
        obj._c = core
        return obj

    @property
    def lower(self) -> np.ndarray:
        return np.array(self._c.lower)

    @property
    def upper(self) -> np.ndarray:
        return np.array(self._c.upper)

    def __repr__(self) -> str:
        return f"ArmCodec(lower={self.lower.tolist()}, upper={self.upper.tolist()})"


class BimanualCodec(_CodecBase):
    """Bimanual codec, 16 <-> 20 (``[a_L; a_R]`` <-> ``[x_L; x_R]``).

    Args:
        left, right: :class:`ArmCodec` per arm; default the default boxes around
            :data:`LEFT_BASE` and :data:`RIGHT_BASE`.
    """

    _adim = BIMANUAL_ACTION_DIM
    _xdim = BIMANUAL_INTERNAL_DIM

    def __init__(self, left: Optional[ArmCodec] = None, right: Optional[ArmCodec] = None):
        left = ArmCodec(base=LEFT_BASE) if left is None else left
        right = ArmCodec(base=RIGHT_BASE) if right is None else right
        for name, c in (("left", left), ("right", right)):
            if not isinstance(c, ArmCodec):
                raise ValueError(f"{name}: expected an ArmCodec, got {type(c).__name__}")
        self._c = _e.BimanualCodec(left._c, right._c)

    @classmethod
    def _wrap(cls, core) -> "BimanualCodec":
        obj = cls.__new__(cls)
        obj._c = core
        return obj

    @property
    def left(self) -> ArmCodec:
        return ArmCodec._wrap(self._c.left)

    @property
    def right(self) -> ArmCodec:
        return ArmCodec._wrap(self._c.right)

    def __repr__(self) -> str:
        return f"BimanualCodec(left={self.left!r}, right={self.right!r})"
