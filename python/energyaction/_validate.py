"""Argument checks shared by the Python wrappers (private: the one home of the scalar checks the
wrapper modules ``denoise``, ``compose`` and ``energy`` apply before calling the C++ core).

Each raises ValueError naming the argument and what was expected."""
from __future__ import annotations

import numbers
from typing import Any, Optional

import numpy as np

#: Largest C++ ``int``.
INT_MAX = 2 ** 31 - 1


def integer(name: str, value: Any, minimum: Optional[int] = None, maximum: Optional[int] = INT_MAX) -> int:
    """An integer in [minimum, maximum] (default maximum: the C++ int range)."""
    if type(value) is int and (minimum is None or value >= minimum) and (maximum is None or value <= maximum):
        return value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name}: expected an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {v}")
    if maximum is not None and v > maximum:
        cap = f"the cap {maximum}" if maximum != INT_MAX else f"2**31 - 1 ({maximum})"
        raise ValueError(f"{name}: expected an integer <= {cap}, got {v}")
    return v


def real(name: str, value: Any) -> float:
    """A finite real number."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}: expected a real number, got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name}: expected a finite number, got {v}")
    return v


def seed(value: Any, name: str = "seed") -> int:
    """A random seed: an integer in [0, 2**64)."""
    v = integer(name, value, 0, None)
    if v >= 2 ** 64:
        raise ValueError(f"{name}: expected an integer < 2**64, got {v}")
    return v


def vector(name: str, value: Any, size: int) -> np.ndarray:
    """A (size,) float64 array of real numbers (shape and dtype check only: the C++ core checks
    finiteness, ValueError "<name>: expected finite ...")."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,):
        return value
    try:
        raw = np.asarray(value)
        if raw.dtype.kind not in "biuf":   # strings, objects, complex (a silently dropped imaginary part)
            raise TypeError(f"dtype {raw.dtype}")
        a = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected {size} real numbers, got {type(value).__name__}") from e
    if a.shape != (size,):
        raise ValueError(f"{name}: expected shape ({size},), got {a.shape}")
    return a
