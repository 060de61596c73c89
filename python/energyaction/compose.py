"""Bimanual composition of two arm fields (docs/design.md §3, paper §3.2).

``v(x, s) = v_bi(x, s | none) + w_L lift_L(v_L(x_L, s | c_L) - v_L(x_L, s | none))
+ w_R lift_R(v_R(x_R, s | c_R) - v_R(x_R, s | none))`` with ``x = [x_L; x_R]`` and
``cond = [c_L, c_R]`` (concatenated columns).
"""
from __future__ import annotations

import numpy as np

from . import _core
from ._validate import real
from .denoise import FieldMixin, as_field

__all__ = ["ComposedField"]


def _flag(name, value) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ValueError(f"{name}: expected a bool, got {value!r}")


class ComposedField(FieldMixin, _core.compose.ComposedField):
    """Composed bimanual field; itself a field, so every sampler runs on it.

    Args:
        left, right: arm fields of any kind (FlowPolicy, DiffusionPolicy, analytic, Python
            objects with ``dim``/``cond_dim``/``evaluate``), dims ``D_L``, ``D_R`` (10 each for
            the arms), conditions ``C_L``, ``C_R``.
        prior: unconditional field over the joint ``D_L + D_R`` vector (evaluated with the
            condition dropped), or None: then the prior is ``[v_L(x_L|none); v_R(x_R|none)]``
            and, with unit weights, the result is the two independent conditional policies
            ``[v_L(x_L|c_L); v_R(x_R|c_R)]`` (the unconditional evaluations are shared, and
            skipped entirely at unit weight).
        w_left, w_right: finite weights of the arms' conditional-minus-unconditional terms.
        parallel: bool, or None (default) for ``ComposedField.default_parallel()`` (True on a
            machine with more than one hardware thread). When True the right arm is evaluated on
            a persistent helper thread while the calling thread evaluates the prior and the left
            arm (each core keeps its networks' weights in its own cache); results are
            bit-identical to ``parallel=False``. It applies only when ``right`` is a different
            object from ``left`` and ``prior``. Exceptions of either arm (Python ones included)
            propagate unchanged to the caller.
        prior_until: the prior is used for ``s <= prior_until`` only (in [0, 1]; 1, the default,
            is the paper's composition at every s); above it the default prior
            ``[v_L(x_L|none); v_R(x_R|none)]`` takes its place, so the low-noise end of the
            integration is the arms' own (docs/design.md §3).

    ``dim = D_L + D_R``; ``cond_dim = C_L + C_R``; ``use_condition=False`` gives the prior alone.
    All kinds are combined in the common frame, where ``x1_hat``, ``eps_hat`` and ``v`` are affine
    in each other, so the same combination holds for all three outputs.
    """

    def __init__(self, left, right, prior=None, w_left: float = 1.0, w_right: float = 1.0, parallel=None,
                 prior_until: float = 1.0):
        if left is None:
            raise ValueError("left: expected a field, got None")
        if right is None:
            raise ValueError("right: expected a field, got None")
        # One adapter per object, so an object passed for both arms is recognised as one field.
        left_field = as_field(left)
        right_field = left_field if right is left else as_field(right)
        super().__init__(left_field, right_field, None if prior is None else as_field(prior),
                         real("w_left", w_left), real("w_right", w_right),
                         None if parallel is None else _flag("parallel", parallel), real("prior_until", prior_until))

    def set_weights(self, w_left: float, w_right: float) -> None:
        """Set both arm weights (finite; negative subtracts that arm's guidance)."""
        super().set_weights(real("w_left", w_left), real("w_right", w_right))

    @property
    def parallel(self) -> bool:
        """Whether the right arm is evaluated on the helper thread (see the class docstring)."""
        return _core.compose.ComposedField.parallel.fget(self)

    @parallel.setter
    def parallel(self, value) -> None:
        _core.compose.ComposedField.parallel.fset(self, _flag("parallel", value))

    @property
    def prior_until(self) -> float:
        """Largest s at which the prior is used (see the class docstring)."""
        return _core.compose.ComposedField.prior_until.fget(self)

    @prior_until.setter
    def prior_until(self, value) -> None:
        _core.compose.ComposedField.prior_until.fset(self, real("prior_until", value))

    @property
    def helper_evaluations(self) -> int:
        """Number of right-arm evaluations that ran on the helper thread so far."""
        return _core.compose.ComposedField.helper_evaluations.fget(self)

    @property
    def weights(self):
        """(w_left, w_right)."""
        return (self.w_left, self.w_right)

    @weights.setter
    def weights(self, value):
        w_left, w_right = value
        self.set_weights(w_left, w_right)
