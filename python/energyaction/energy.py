"""Energies of EnergyAction (docs/design.md §4-5, paper §3.3-3.5), computed by the C++ core.

Actions and context (per decision, per batch row):

* candidate ``a = [a_L; a_R]`` (16): external keyposes ``[p (m, world), q xyzw, g]`` per arm;
* ``history`` (48): ``[a_{t-3}; a_{t-2}; a_{t-1}]``, oldest first, each 16 (:func:`pad_history`
  repeats the first pose at episode start);
* ``joints`` (14): current joints ``[j_L (7); j_R (7)]`` in rad (IK warm start).

Coordination terms (:data:`TERM_NAMES` order), on positions ``p`` unless stated:
``velocity`` ``sum_i |p_t - p_{t-1}|^2``; ``acceleration`` ``sum_i |p_t - 2p_{t-1} + p_{t-2}|^2``;
``jerk`` ``sum_i |p_t - 3p_{t-1} + 3p_{t-2} - p_{t-3}|^2``; ``sync`` ``(n_L - n_R)^2 + |v_L/n_L - v_R/n_R|^2``
with ``v_i = p_t - p_{t-1}``, ``n_i = sqrt(|v_i|^2 + sync_eps^2)`` (finite gradients at zero
velocity); ``ee`` ``max(0, d_ee - |p_L - p_R|)^2`` (``ee_mode="tcp_distance"``, the paper's) or
``max(0, d_hand - hand clearance)^2`` (``"hand_capsules"``: each Panda hand a capsule rigidly attached
to its commanded TCP pose, segment along the finger-opening axis; orientation-aware, no IK;
:attr:`CoordinationEval.hand_clearance`); ``joint``: ``max(0, d_joint - |j_L - j_R|)^2``
(``joint_mode="joint_space"``, the paper's) or ``max(0, d_link - min capsule distance)^2``
(``"link_distance"``), with ``j_i`` the full-pose IK of the candidate from the current joints and
the gradient through the IK solution ``dj = J^+ [dp; dw]`` (implicit function theorem).
``E_coord = lam * sum_k w_k E_k`` with ``w = softmax(MLP([a_L; a_R; v_L; v_R]) / temperature)``
(22 inputs, 6 outputs; uniform 1/6 without a network), ``w`` held constant for the gradient.

Safety distances default to the authors' released code (``d_ee = 0.15`` m, ``d_joint = 0.12``);
the paper states 0.001 m. Measured ablation (full method, flow arms, 20 demos, gamma_max 0.03,
dual_push_buttons / coordinated_lift_ball / coordinated_push_box x 20 episodes, ``energyaction
eval ... --methods full --d-ee D --d-joint J``): (0.001, 0.001) 16.7% success / 30.0% arm-arm
collisions, (0.05, 0.06) 16.7 / 31.7, (0.10, 0.12) 18.3 / 30.0, (0.15, 0.12) 15.0 / 30.0,
(0.20, 0.20) 18.3 / 30.0: no setting differs by more than one standard error (about 5 points),
so the authors' values stay the default; rerun the sweep with ``--d-ee/--d-joint`` when the
guidance strength or the policies change.

``E_comp(x1) = sum_i mean_m |v_i(x_m, s_m | c_i) - (x1_i - eps_m)|^2`` over fixed seeded probes
(default ``s_m in {0.3, 0.7}``), and ``E_total = E_comp + E_coord``.

Condition layout of :class:`GuidedField` and of every energy condition ``energy_cond``
(:func:`guided_condition` builds it), per row, C = C_L + C_R::

    [ c_L (C_L) ; c_R (C_R) ; history (48) ; joints (14) ]

Energy-aware samplers (:func:`sample_adaptive` = Algorithm 1, :func:`sample_early_stop` =
Algorithm 2, :func:`calibrate_thresholds`) live here, beside the energies they need (C++
``cpp/energy/energy_aware.hpp``); ``energyaction.denoise`` has the fixed-step samplers.
"""
from __future__ import annotations

import dataclasses
import numbers
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core, kinematics, nn
from .action import BimanualCodec
from ._validate import integer, real
from ._validate import seed as seed_arg
from .denoise import MAX_STEPS, FieldMixin, as_field, prepare_sampler_inputs

_e = _core.energy

__all__ = [
    "TERM_NAMES", "TEMPORAL_TERMS", "SPATIAL_TERMS", "ALL_TERMS", "term_indices", "TRACE_COLUMNS", "HISTORY_DIM", "JOINTS_DIM", "CONTEXT_DIM", "WEIGHT_INPUT_DIM", "ACTION_AXES",
    "CoordinationParams", "CoordinationEnergy", "CoordinationEval", "CoordinationResult", "CompositionalEnergy", "TotalEnergy",
    "TotalResult", "hand_clearance", "GammaSchedule", "GuidedField", "guided_condition", "split_condition", "pad_history",
    "Landscape", "landscape", "EnergyAwareResult", "Calibration", "adaptive_step_count", "sample_adaptive",
    "sample_early_stop", "calibrate_thresholds", "quantile",
]

TERM_NAMES = tuple(_e.term_names)
#: The paper's two groups of coordination terms: temporal smoothness and synchrony (velocity,
#: acceleration, jerk, sync) and spatial separation (ee, joint); ALL_TERMS: every term.
TEMPORAL_TERMS = ("velocity", "acceleration", "jerk", "sync")
SPATIAL_TERMS = ("ee", "joint")
ALL_TERMS = TERM_NAMES
if sorted(TEMPORAL_TERMS + SPATIAL_TERMS) != sorted(TERM_NAMES):   # the C++ core defines the names
    raise ImportError(f"energyaction.energy: term groups {TEMPORAL_TERMS} + {SPATIAL_TERMS} do not cover the "
                      f"core's coordination terms {TERM_NAMES}")
#: Columns of :attr:`EnergyAwareResult.term_trace`.
TRACE_COLUMNS = ("total", "comp", "coord") + TERM_NAMES
HISTORY_DIM = int(_e.history_dim)
JOINTS_DIM = int(_e.joints_dim)
CONTEXT_DIM = int(_e.context_dim)
WEIGHT_INPUT_DIM = int(_e.weight_input_dim)
#: Names of the 16 external action coordinates (for :func:`landscape` axes).
ACTION_AXES = tuple(f"{arm}.{c}" for arm in ("left", "right") for c in ("x", "y", "z", "qx", "qy", "qz", "qw", "g"))


# ---------------------------------------------------------------------- validation helpers
def _matrix(name: str, value: Any, cols: int, rows: Optional[int] = None, broadcast: bool = False) -> np.ndarray:
    """(B, cols) float64. A 1-D (cols,) value becomes one row; with ``broadcast`` 1 row is allowed
    where ``rows`` are expected (the C++ core broadcasts it)."""
    raw = value if isinstance(value, np.ndarray) else None
    try:
        if raw is None:
            raw = np.asarray(value)
        if raw.dtype.kind not in "biuf":  # complex (silently dropped imaginary part), strings, objects
            raise TypeError(f"dtype {raw.dtype}")
        a = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a real float array with {cols} columns ({exc})") from None
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != cols:
        raise ValueError(f"{name}: expected shape (B, {cols}) or ({cols},), got {np.shape(value)}")
    if rows is not None and a.shape[0] != rows and not (broadcast and a.shape[0] == 1):
        raise ValueError(f"{name}: expected {rows}{' or 1' if broadcast else ''} rows, got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values (found NaN or Inf)")
    return np.ascontiguousarray(a)


def pad_history(past: Any) -> np.ndarray:
    """History vector (48,) from the executed keyposes so far, ``past`` (n, 16) oldest first, n >= 1:
    the last three, padded at the front by repeating the first one (docs/design.md §2)."""
    p = _matrix("past", past, 16)
    if p.shape[0] < 1:
        raise ValueError("past: expected at least one keypose")
    last = p[-3:]
    pad = np.repeat(last[:1], 3 - last.shape[0], axis=0)
    return np.concatenate([pad, last], axis=0).reshape(-1)


def guided_condition(composed_cond: Any, history: Any, joints: Any) -> np.ndarray:
    """Condition ``[composed_cond ; history ; joints]`` of :class:`GuidedField` / energies.

    ``composed_cond`` (B, C) or (C,) (C may be 0: pass ``np.zeros((B, 0))``), ``history`` (B, 48)
    or (48,), ``joints`` (B, 14) or (14,); single rows broadcast to B. Returns (B, C + 62)."""
    c = np.asarray(composed_cond, dtype=np.float64)
    c = c[None, :] if c.ndim == 1 else c
    if c.ndim != 2:
        raise ValueError(f"composed_cond: expected shape (B, C) or (C,), got {np.shape(composed_cond)}")
    h = _matrix("history", history, HISTORY_DIM)
    j = _matrix("joints", joints, JOINTS_DIM)
    B = max(c.shape[0], h.shape[0], j.shape[0])
    for name, m in (("composed_cond", c), ("history", h), ("joints", j)):
        if m.shape[0] not in (1, B):
            raise ValueError(f"{name}: expected {B} or 1 rows, got {m.shape[0]}")
    parts = [np.broadcast_to(m, (B, m.shape[1])) for m in (c, h, j)]
    out = np.ascontiguousarray(np.concatenate(parts, axis=1))
    if not np.all(np.isfinite(out)):
        raise ValueError("composed_cond: expected finite values (found NaN or Inf)")
    return out


def split_condition(cond: Any, composed_cond_dim: int) -> Dict[str, np.ndarray]:
    """Inverse of :func:`guided_condition`: dict ``composed_cond``, ``history``, ``joints``."""
    C = integer("composed_cond_dim", composed_cond_dim, 0)
    c = _matrix("cond", cond, C + CONTEXT_DIM)
    return {"composed_cond": c[:, :C], "history": c[:, C:C + HISTORY_DIM], "joints": c[:, C + HISTORY_DIM:]}


# ---------------------------------------------------------------------- coordination energy
#: Parameters of E_coord: the C++ struct ``ea::energy::CoordinationParams`` bound as a value type
#: (keyword construction over the C++ defaults, validated on construction and assignment,
#: ``replace``, ``to_dict``, ``fields``, equality, pickling); ``help(CoordinationParams)`` lists
#: the fields, units and defaults.
CoordinationParams = _e.CoordinationParams

def hand_clearance(action, params: Optional[CoordinationParams] = None) -> np.ndarray:
    """(B,) hand-capsule clearance (m) of bimanual actions ``action`` (B, 16) or (16,): the surface
    distance between the two hands' capsules at the commanded TCP poses (``params``' hand geometry,
    default :class:`CoordinationParams`); negative where the capsules overlap."""
    p = CoordinationParams() if params is None else params
    if not isinstance(p, CoordinationParams):
        raise ValueError(f"params: expected CoordinationParams, got {type(p).__name__}")
    return np.asarray(_e.hand_clearance(_matrix("action", action, 16), p))


#: Output of :meth:`CoordinationEnergy.evaluate` (the C++ ``CoordinationEval``): ``energy`` (B,),
#: ``terms`` / ``weights`` (B, 6), ``grad`` (B, 16) or None, ``term_grads`` (B, 6, 16) or None,
#: ``joints`` (B, 14), ``ik_converged`` (B, 2) bool, ``ik_error`` (B, 2) m, ``link_distance`` /
#: ``hand_clearance`` (B,) or None, ``term(name)``.
CoordinationEval = _e.CoordinationEval
#: Former name of :data:`CoordinationEval`.
CoordinationResult = CoordinationEval


def _term_index(name: str) -> int:
    if name not in TERM_NAMES:
        raise ValueError(f"name: expected one of {TERM_NAMES}, got {name!r}")
    return TERM_NAMES.index(name)


def term_indices(terms: Sequence[Union[str, int]]) -> Tuple[int, ...]:
    """Indices into :data:`TERM_NAMES` of ``terms`` (names, or indices 0-5), distinct, in the order
    given; ValueError naming the valid ones otherwise."""
    if isinstance(terms, (str, bytes)):
        raise ValueError(f"terms: expected a sequence of term names or indices, got the string {terms!r}")
    out = []
    for t in terms:
        if isinstance(t, str):
            out.append(_term_index(t))
        elif isinstance(t, numbers.Integral) and not isinstance(t, bool) and 0 <= int(t) < len(TERM_NAMES):
            out.append(int(t))
        else:
            raise ValueError(f"terms: expected names from {TERM_NAMES} or indices 0-{len(TERM_NAMES) - 1}, got {t!r}")
    if len(set(out)) != len(out):
        raise ValueError(f"terms: expected distinct terms, got {list(terms)!r}")
    return tuple(out)


def _core_chain(chain, name: str):
    if isinstance(chain, kinematics.Chain):
        return chain._c
    if isinstance(chain, _core.kinematics.Chain):
        return chain
    raise ValueError(f"{name}: expected an energyaction.kinematics.Chain, got {type(chain).__name__}")


def _core_network(network, name: str):
    if network is None:
        return None
    if isinstance(network, nn.Network):
        return network.core
    if isinstance(network, _core.nn.Network):
        return network
    raise ValueError(f"{name}: expected an energyaction.nn.Network or None, got {type(network).__name__}")


class CoordinationEnergy:
    """E_coord of docs/design.md §4 with both arms' kinematics and optional adaptive weights.

    Args:
        params: :class:`CoordinationParams` (default values if None).
        left_chain, right_chain: :class:`energyaction.kinematics.Chain` of each arm, base poses set
            (default ``kinematics.panda("left")`` / ``panda("right")``, TCP ``panda_grasptarget``).
            Copied: later changes to them do not affect the energy.
        weight_network: :class:`energyaction.nn.Network` with input_dim 22 ``[a_L; a_R; v_L; v_R]``
            (external, metres), output_dim 6 (logits in :data:`TERM_NAMES` order), cond_dim 0;
            None: uniform weights 1/6.
    """

    def __init__(self, params: Optional[CoordinationParams] = None, *, left_chain=None, right_chain=None,
                 weight_network=None):
        params = CoordinationParams() if params is None else params
        if not isinstance(params, CoordinationParams):
            raise ValueError(f"params: expected CoordinationParams, got {type(params).__name__}")
        left = kinematics.panda("left") if left_chain is None else left_chain
        right = kinematics.panda("right") if right_chain is None else right_chain
        self.weight_network = weight_network
        self._c = _e.CoordinationEnergy(params, _core_chain(left, "left_chain"),
                                        _core_chain(right, "right_chain"),
                                        _core_network(weight_network, "weight_network"))

    @property
    def params(self) -> CoordinationParams:
        """A copy of the energy's parameters (the energy is immutable: changing the copy changes
        nothing; build a new energy with ``params.replace(...)``)."""
        return self._c.params

    def evaluate(self, action, history, joints, gradient: str = "total") -> CoordinationEval:
        """E_coord of candidates ``action`` (B, 16); ``history`` (B, 48) and ``joints`` (B, 14), or one
        row / 1-D vector broadcast to all candidates. ``gradient``: "none", "total" or "per_term"."""
        a = _matrix("action", action, 16)
        h = _matrix("history", history, HISTORY_DIM, a.shape[0], broadcast=True)
        j = _matrix("joints", joints, JOINTS_DIM, a.shape[0], broadcast=True)
        if gradient not in ("none", "total", "per_term"):
            raise ValueError(f"gradient: expected 'none', 'total' or 'per_term', got {gradient!r}")
        return self._c.evaluate(a, h, j, gradient)

    def weights(self, action, history) -> np.ndarray:
        """(B, 6) adaptive weights of the candidates (uniform without a weight network)."""
        a = _matrix("action", action, 16)
        return np.asarray(self._c.weights(a, _matrix("history", history, HISTORY_DIM, a.shape[0], broadcast=True)))

    def __repr__(self) -> str:
        return f"CoordinationEnergy({self.params!r}, weight_network={'yes' if self.weight_network else 'None'})"


# ---------------------------------------------------------------------- compositional / total
class CompositionalEnergy:
    """E_comp: the flow-matching loss of a candidate under each arm's conditional field.

    Args:
        left, right: arm fields (dim 10; any kind, see :mod:`energyaction.denoise`).
        probe_times: FM times s_m in (0, 1) of the M probes (default (0.3, 0.7)).
        seed: seed of the probe noises eps_m (M × 20 standard normal, fixed).
    """

    def __init__(self, left, right, probe_times: Sequence[float] = (0.3, 0.7), seed: int = 0):
        if left is None:
            raise ValueError("left: expected a field, got None")
        if right is None:
            raise ValueError("right: expected a field, got None")
        try:
            times = [float(t) for t in probe_times]
        except (TypeError, ValueError) as exc:
            raise ValueError("probe_times: expected a sequence of floats in (0, 1)") from exc
        self._c = _e.CompositionalEnergy(as_field(left), as_field(right), times, seed_arg(seed))

    @property
    def cond_dim(self) -> int:
        """C = C_L + C_R (condition ``[c_L; c_R]``)."""
        return self._c.cond_dim

    @property
    def probe_times(self) -> List[float]:
        return list(self._c.probe_times)

    @property
    def probe_noise(self) -> np.ndarray:
        """(M, 20) probe noises [eps_L; eps_R]."""
        return np.asarray(self._c.probe_noise)

    def _inputs(self, x1, cond):
        x = _matrix("x1", x1, 20)
        if self.cond_dim == 0 and cond is None:
            cond = np.zeros((x.shape[0], 0))
        c = _matrix("cond", cond, self.cond_dim, x.shape[0], broadcast=True)
        return x, np.ascontiguousarray(np.broadcast_to(c, (x.shape[0], self.cond_dim)))

    def evaluate(self, x1, cond=None) -> np.ndarray:
        """(B,) E_comp of internal candidates ``x1`` (B, 20) under ``cond`` (B, C) or (C,)."""
        return np.asarray(self._c.evaluate(*self._inputs(x1, cond)))

    def evaluate_per_arm(self, x1, cond=None) -> np.ndarray:
        """(B, 2) per-arm parts [E_L, E_R]."""
        return np.asarray(self._c.evaluate_per_arm(*self._inputs(x1, cond)))


@dataclasses.dataclass
class TotalResult:
    """Output of :meth:`TotalEnergy.evaluate`: (B,) ``total``, ``comp``, ``coord``; (B, 6) ``terms``
    and ``weights``; (B, 16) decoded ``action``."""

    total: np.ndarray
    comp: np.ndarray
    coord: np.ndarray
    terms: np.ndarray
    weights: np.ndarray
    action: np.ndarray


class TotalEnergy:
    """E_total = E_comp + E_coord on internal candidates (either part may be None: it counts 0).

    Args:
        compositional: :class:`CompositionalEnergy` or None.
        coordination: :class:`CoordinationEnergy` or None.
        codec: :class:`energyaction.action.BimanualCodec` (default layout if None).
        composed_cond_dim: C at the front of the condition; default ``compositional.cond_dim``
            (required without a compositional energy).

    The condition is ``[c_L; c_R; history (48); joints (14)]`` (:func:`guided_condition`).
    """

    def __init__(self, compositional: Optional[CompositionalEnergy] = None,
                 coordination: Optional[CoordinationEnergy] = None, codec: Optional[BimanualCodec] = None,
                 composed_cond_dim: Optional[int] = None):
        if compositional is not None and not isinstance(compositional, CompositionalEnergy):
            raise ValueError(f"compositional: expected a CompositionalEnergy or None, got {type(compositional).__name__}")
        if coordination is not None and not isinstance(coordination, CoordinationEnergy):
            raise ValueError(f"coordination: expected a CoordinationEnergy or None, got {type(coordination).__name__}")
        if composed_cond_dim is None:
            if compositional is None:
                raise ValueError("composed_cond_dim: required without a compositional energy")
            composed_cond_dim = compositional.cond_dim
        self.compositional = compositional
        self.coordination = coordination
        self.codec = BimanualCodec() if codec is None else codec
        if not isinstance(self.codec, BimanualCodec):
            raise ValueError(f"codec: expected a BimanualCodec, got {type(self.codec).__name__}")
        self._c = _e.TotalEnergy(None if compositional is None else compositional._c,
                                 None if coordination is None else coordination._c, self.codec._c,
                                 integer("composed_cond_dim", composed_cond_dim, 0))

    @property
    def cond_dim(self) -> int:
        return self._c.cond_dim

    @property
    def composed_cond_dim(self) -> int:
        return self._c.composed_cond_dim

    def evaluate(self, x1, cond) -> TotalResult:
        """Energies of internal candidates ``x1`` (B, 20); ``cond`` (B, cond_dim), or one row / 1-D
        vector broadcast."""
        x = _matrix("x1", x1, 20)
        c = _matrix("cond", cond, self.cond_dim, x.shape[0], broadcast=True)
        r = self._c.evaluate(x, c)
        return TotalResult(**{k: r[k] for k in ("total", "comp", "coord", "terms", "weights", "action")})


# ---------------------------------------------------------------------- guidance
#: Guidance strength gamma(s) and the guidance clip: the C++ struct ``ea::energy::GammaSchedule``
#: bound as an immutable value type (``replace`` for a changed copy; ``g(s)`` evaluates it);
#: ``help(GammaSchedule)`` has the formula, the fields and the defaults.
GammaSchedule = _e.GammaSchedule


class GuidedField(FieldMixin, _e.GuidedField):
    """Composition plus coordination guidance, itself a field (every sampler runs on it):

    ``v_total(x, s) = v_comp(x, s) - clip(gamma(s) J_dec(x1_hat)^T grad_a E_coord(decode(x1_hat)))``

    with ``x1_hat`` the composed field's one-step estimate. ``cond`` is ``[c_L; c_R; history (48);
    joints (14)]`` (:func:`guided_condition`), ``cond_dim = composed.cond_dim + 62``. With
    ``use_condition=False`` (no context) it returns the composed unconditional output; where
    ``gamma(s) == 0`` the composed output unchanged (bit for bit).

    Args:
        composed: 20-D bimanual field (e.g. :class:`energyaction.compose.ComposedField`).
        energy: :class:`CoordinationEnergy`.
        codec: :class:`energyaction.action.BimanualCodec` (default layout if None).
        gamma: :class:`GammaSchedule` (default if None).
        split_ik: the coordination energy's IK solves (2 per candidate) are split in halves, the
            second run on the composed field's helper thread when it has one (a
            :class:`~energyaction.compose.ComposedField` with ``parallel`` on; the same thread and
            back-off, no second thread); bit-identical either way. False: all on the caller.
    """

    def __init__(self, composed, energy: CoordinationEnergy, codec: Optional[BimanualCodec] = None,
                 gamma: Optional[GammaSchedule] = None, split_ik: bool = True):
        if composed is None:
            raise ValueError("composed: expected a field, got None")
        if not isinstance(energy, CoordinationEnergy):
            raise ValueError(f"energy: expected a CoordinationEnergy, got {type(energy).__name__}")
        codec = BimanualCodec() if codec is None else codec
        if not isinstance(codec, BimanualCodec):
            raise ValueError(f"codec: expected a BimanualCodec, got {type(codec).__name__}")
        gamma = GammaSchedule() if gamma is None else gamma
        if not isinstance(gamma, GammaSchedule):
            raise ValueError(f"gamma: expected a GammaSchedule, got {type(gamma).__name__}")
        if not isinstance(split_ik, (bool, np.bool_)):
            raise ValueError(f"split_ik: expected a bool, got {split_ik!r}")
        super().__init__(as_field(composed), energy._c, codec._c, gamma, bool(split_ik))
        self._energy = energy
        self._codec = codec
        self._gamma = gamma

    @property
    def coordination(self) -> CoordinationEnergy:
        return self._energy

    @property
    def gamma_schedule(self) -> GammaSchedule:
        return self._gamma

    @property
    def bimanual_codec(self) -> BimanualCodec:
        return self._codec


# ---------------------------------------------------------------------- landscapes
@dataclasses.dataclass
class Landscape:
    """Energies over a grid of two external action coordinates.

    Arrays have shape ``(len(values1), len(values0))``: entry ``[i, j]`` is at
    ``action[axis0] = values0[j]``, ``action[axis1] = values1[i]`` (``np.meshgrid`` / matplotlib
    ``contour(values0, values1, Z)`` order). ``terms`` maps each of :data:`TERM_NAMES` to its array.
    """

    axis0: int
    axis1: int
    values0: np.ndarray
    values1: np.ndarray
    action: np.ndarray
    total: np.ndarray
    comp: np.ndarray
    coord: np.ndarray
    terms: Dict[str, np.ndarray]

    def quantity(self, name: str) -> np.ndarray:
        """"total", "comp", "coord" or a term name."""
        if name in ("total", "comp", "coord"):
            return getattr(self, name)
        if name in self.terms:
            return self.terms[name]
        raise ValueError(f"quantity: expected 'total', 'comp', 'coord' or one of {TERM_NAMES}, got {name!r}")


def _axis(name: str, value: Union[int, str]) -> int:
    if isinstance(value, str):
        if value not in ACTION_AXES:
            raise ValueError(f"{name}: expected an index in [0, 16) or one of {ACTION_AXES}, got {value!r}")
        return ACTION_AXES.index(value)
    v = integer(name, value)
    if not 0 <= v < 16:
        raise ValueError(f"{name}: expected an index in [0, 16), got {v}")
    return v


def _values(name: str, value: Any) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.ndim != 1 or a.size < 1:
        raise ValueError(f"{name}: expected a non-empty 1-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values (found NaN or Inf)")
    return np.ascontiguousarray(a)


def landscape(energy: TotalEnergy, action, cond, axis0: Union[int, str], values0, axis1: Union[int, str],
              values1, chunk: int = 4096) -> Landscape:
    """E_total, E_comp, E_coord and every term over a grid of two action coordinates.

    Args:
        energy: :class:`TotalEnergy`.
        action: (16,) external base candidate; coordinates other than the two axes stay fixed
            (quaternions are renormalised when encoded).
        cond: (cond_dim,) or (1, cond_dim) energy condition (:func:`guided_condition`).
        axis0, axis1: coordinate indices 0..15 or names from :data:`ACTION_AXES` (e.g. "left.y").
        values0, values1: grid values (1-D).
        chunk: candidates per batched C++ evaluation (GIL released).
    """
    if not isinstance(energy, TotalEnergy):
        raise ValueError(f"energy: expected a TotalEnergy, got {type(energy).__name__}")
    a = _matrix("action", action, 16, 1)[0]
    c = _matrix("cond", cond, energy.cond_dim, 1)
    i0, i1 = _axis("axis0", axis0), _axis("axis1", axis1)
    if i0 == i1:
        raise ValueError(f"axis1: expected an axis different from axis0 ({i0})")
    v0, v1 = _values("values0", values0), _values("values1", values1)
    r = _e.landscape(energy._c, a, c, i0, v0, i1, v1, integer("chunk", chunk, 1))
    return Landscape(i0, i1, v0, v1, a, r["total"], r["comp"], r["coord"],
                     {n: np.asarray(t) for n, t in zip(TERM_NAMES, r["terms"])})


# ---------------------------------------------------------------------- energy-aware denoising
@dataclasses.dataclass
class EnergyAwareResult:
    """Output of :func:`sample_adaptive` / :func:`sample_early_stop` (B rows).

    Attributes:
        samples: (B, 20) internal samples (decode with the codec).
        steps: (B,) Euler updates taken (including the final one) = field evaluations.
        field_evaluations, energy_evaluations: (B,) per row.
        energy_trace: per row, (n,) E_total at each energy evaluation.
        term_trace: per row, (n, 9) with columns :data:`TRACE_COLUMNS`.
        trajectory: per row, (steps + 1, 20): x_0, intermediate states, the returned sample.
        x1_hat_trace: per row, (field evaluations, 20) one-step estimates.
        wall_time_us: C++ wall time. batched_field_calls: Field.evaluate calls (row subsets).
    """

    samples: np.ndarray
    steps: np.ndarray
    field_evaluations: np.ndarray
    energy_evaluations: np.ndarray
    energy_trace: List[np.ndarray]
    term_trace: List[np.ndarray]
    trajectory: List[np.ndarray]
    x1_hat_trace: List[np.ndarray]
    wall_time_us: float
    batched_field_calls: int

    @property
    def mean_steps(self) -> float:
        return float(np.mean(self.steps))

    @classmethod
    def _from_core(cls, r) -> "EnergyAwareResult":
        return cls(np.asarray(r.samples), np.asarray(r.steps), np.asarray(r.field_evaluations),
                   np.asarray(r.energy_evaluations), list(r.energy_trace), list(r.term_trace), list(r.trajectory),
                   list(r.x1_hat_trace), float(r.wall_time_us), int(r.batched_field_calls))


def _params(tau_low, tau_high, k_max, k_min=1):
    return _e.EnergyAwareParams(real("tau_low", tau_low), real("tau_high", tau_high),
                                integer("k_max", k_max, 1, MAX_STEPS), integer("k_min", k_min, 1, MAX_STEPS))


def adaptive_step_count(energy: float, tau_low: float = 4.0, tau_high: float = 10.0, k_max: int = 5,
                        k_min: int = 1) -> int:
    """Algorithm 1's step count: ``k_min`` if ``energy < tau_low``; ``k_max`` if ``energy > tau_high``
    or not finite; otherwise ``floor(k_min + (k_max - k_min) (energy - tau_low) / (tau_high - tau_low)
    + 0.5)`` (linear, rounded half up), clamped to [k_min, k_max]. ``k_min = 1`` is the paper's."""
    if not isinstance(energy, numbers.Real):
        raise ValueError(f"energy: expected a real number, got {type(energy).__name__}")
    return int(_e.adaptive_step_count(float(energy), _params(tau_low, tau_high, k_max, k_min)))


def _energy_inputs(field, energy, cond, energy_cond, x0, batch_size, seed):
    if not isinstance(energy, TotalEnergy):
        raise ValueError(f"energy: expected a TotalEnergy, got {type(energy).__name__}")
    f, c, x0, _, _ = prepare_sampler_inputs(field, cond, x0, batch_size, seed, True)
    if energy_cond is None:
        if c.shape[1] != energy.cond_dim:
            raise ValueError(f"energy_cond: required, shape ({x0.shape[0]}, {energy.cond_dim}) (cond has "
                             f"{c.shape[1]} columns; it is used only when the field's condition has the energy "
                             f"layout, e.g. a GuidedField)")
        ec = c
    else:
        ec = _matrix("energy_cond", energy_cond, energy.cond_dim, x0.shape[0], broadcast=True)
    return f, c, x0, ec


def sample_adaptive(field, energy: TotalEnergy, *, cond=None, energy_cond=None, x0=None,
                    batch_size: Optional[int] = None, seed: int = 0, tau_low: float = 4.0, tau_high: float = 10.0,
                    k_max: int = 5, k_min: int = 1) -> EnergyAwareResult:
    """Algorithm 1 (adaptive denoising) with flow-Euler steps.

    One field evaluation at s = 0 gives ``x1_hat`` and ``E_total(x1_hat)``; ``K =``
    :func:`adaptive_step_count` per row; then K uniform steps (ds = 1/K) from the same x0, the first
    reusing that evaluation (K field evaluations, 1 energy evaluation per row).

    Args:
        field: 20-D bimanual field (ComposedField, GuidedField, ...).
        energy: :class:`TotalEnergy`.
        cond: the field's condition (B, cond_dim) or (cond_dim,).
        energy_cond: energy condition (B, energy.cond_dim) or one row; default ``cond`` (valid when
            the field takes the energy layout, as a :class:`GuidedField` does).
        x0, batch_size, seed: initial noise as in :func:`energyaction.denoise.sample_flow`.
        tau_low, tau_high, k_max: thresholds (use :func:`calibrate_thresholds`) and step cap.
        k_min: the step count below ``tau_low`` (1, the paper's, by default; 1 <= k_min <= k_max).
    """
    p = _params(tau_low, tau_high, k_max, k_min)
    f, c, x0, ec = _energy_inputs(field, energy, cond, energy_cond, x0, batch_size, seed)
    return EnergyAwareResult._from_core(_e.sample_adaptive(f, energy._c, x0, c, ec, p))


def sample_early_stop(field, energy: TotalEnergy, *, cond=None, energy_cond=None, x0=None,
                      batch_size: Optional[int] = None, seed: int = 0, tau_low: float = 4.0,
                      k_max: int = 5, k_min: int = 1) -> EnergyAwareResult:
    """Algorithm 2 (early-stop denoising) on the uniform grid ``s_k = k / k_max``.

    At each k: evaluate the field, ``x1_hat_k = x_k + (1 - s_k) v_k``, ``E_k = E_total(x1_hat_k)``;
    stop and return ``x1_hat_k`` as soon as ``E_k < tau_low`` and at least ``k_min`` evaluations
    were made (or at k = k_max - 1), else take the Euler step. Stopping after evaluation k costs
    k + 1 field and energy evaluations (<= k_max). Arguments as :func:`sample_adaptive`.
    """
    p = _params(tau_low, tau_low, k_max, k_min)  # tau_high is not used by Algorithm 2
    f, c, x0, ec = _energy_inputs(field, energy, cond, energy_cond, x0, batch_size, seed)
    return EnergyAwareResult._from_core(_e.sample_early_stop(f, energy._c, x0, c, ec, p))


@dataclasses.dataclass
class Calibration:
    """Thresholds from :func:`calibrate_thresholds` and the (N·S,) initial-step energies."""

    tau_low: float
    tau_high: float
    energies: np.ndarray


def calibrate_thresholds(field, energy: TotalEnergy, cond, energy_cond=None, samples_per_observation: int = 1,
                         seed: int = 0, q_low: float = 0.5, q_high: float = 0.9) -> Calibration:
    """Thresholds from data: the initial-step energies ``E_total(x1_hat(x0, s = 0))`` over N
    observations (rows of ``cond`` (N, field.cond_dim) / ``energy_cond`` (N, energy.cond_dim),
    default ``cond``), ``samples_per_observation`` seeded noises each (row ``n * S + j``);
    ``tau_low`` / ``tau_high`` are their ``q_low`` / ``q_high`` quantiles (linear interpolation,
    numpy's default; defaults 50th / 90th)."""
    if not isinstance(energy, TotalEnergy):
        raise ValueError(f"energy: expected a TotalEnergy, got {type(energy).__name__}")
    f = as_field(field)
    c = _matrix("cond", cond, f.cond_dim)
    if energy_cond is None:
        if c.shape[1] != energy.cond_dim:
            raise ValueError(f"energy_cond: required, shape ({c.shape[0]}, {energy.cond_dim})")
        ec = c
    else:
        ec = _matrix("energy_cond", energy_cond, energy.cond_dim, c.shape[0], broadcast=True)
    lo, hi, e = _e.calibrate_thresholds(f, energy._c, c, ec, integer("samples_per_observation", samples_per_observation, 1),
                                        seed_arg(seed), real("q_low", q_low), real("q_high", q_high))
    return Calibration(float(lo), float(hi), np.asarray(e))


def quantile(values, q: float) -> float:
    """Quantile with linear interpolation (numpy's default), as used by :func:`calibrate_thresholds`."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    return float(_e.quantile(v, real("q", q)))
