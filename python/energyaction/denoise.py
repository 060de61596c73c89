"""Denoising policies as common-frame fields, single steps, and samplers (docs/design.md §2).

Conventions: flow-matching time ``s`` in [0, 1], ``s = 0`` pure noise, ``s = 1`` data,
``x_s = (1 - s) eps + s x1``. Every field is evaluated at ``s`` and returns
``(x1_hat, eps_hat, v)``, each ``(B, dim)`` float64, with ``x1_hat = x + (1 - s) v`` and
``eps_hat = x - s v``. Diffusion (VP, epsilon-prediction) models are queried at the train
level whose signal-to-noise ratio matches ``s`` (:meth:`DiffusionSchedule.level_for_time`).

Fields:
    :class:`FlowPolicy`, :class:`DiffusionPolicy` (wrap an :class:`energyaction.nn.Network`),
    :class:`GaussianField`, :class:`GaussianMixtureField`, :class:`GaussianEpsilonField`
    (closed forms), :class:`energyaction.compose.ComposedField`, and any Python object with
    ``dim``, ``cond_dim`` and ``evaluate(x, s, cond, use_condition) -> (x1_hat, eps_hat, v)``
    (numpy ``(B, dim)`` float64; ``cond`` is ``(B, cond_dim)``, or empty when the condition is
    dropped). Such objects work in every sampler; exceptions they raise propagate unchanged.

Condition dropped (``use_condition=False``): learned policies receive a zero condition vector,
which is how classifier-free condition dropout must be trained (zero the condition of the
dropped training samples).

Samplers (:func:`sample_flow`, :func:`sample_ddim`, :func:`sample_ddpm`) run in C++ with the GIL
released (reacquired only to call Python-implemented fields) and return a :class:`SampleResult`.
"""
from __future__ import annotations

import dataclasses
from typing import Any, List, Optional, Tuple

import numpy as np

from . import _core
from ._validate import integer, real
from ._validate import seed as seed_arg

_d = _core.denoise

__all__ = [
    "DiffusionSchedule", "Field", "FlowPolicy", "DiffusionPolicy", "GaussianField", "GaussianMixtureField",
    "GaussianEpsilonField", "ConditionSwitchField", "FieldMixin", "as_field", "flow_euler_step", "ddim_step",
    "ddim_sigma", "ddpm_step", "ddpm_sigma", "vp_timesteps", "standard_normal", "sample_flow", "sample_flow_midpoint", "sample_ddim",
    "sample_ddpm", "SampleResult", "prepare_sampler_inputs", "MAX_STEPS", "MAX_BATCH_SIZE",
]

Field = _d.Field
"""Base class of every C++ field (``isinstance(f, Field)``); see :func:`as_field`."""


# ---------------------------------------------------------------------- validation helpers
def _float_array(name: str, value: Any, ndim: int, check_finite: bool = True) -> np.ndarray:
    """float64 C-contiguous copy of a real floating array of rank ``ndim``; ValueError naming ``name``.
    ``check_finite=False`` skips the NaN/Inf scan of an array that is already float64 and
    C-contiguous, for callers whose C++ side checks finiteness itself (the samplers)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == ndim and value.flags.c_contiguous:
        if check_finite and not np.isfinite(value).all():
            raise ValueError(f"{name}: expected finite values (found NaN or Inf)")
        return value
    if value is None:
        raise ValueError(f"{name}: expected a float array, got None")
    try:
        a = np.asarray(value)
    except Exception as exc:  # ragged nested lists etc.
        raise ValueError(f"{name}: cannot be converted to an array ({exc})") from None
    if a.dtype.kind != "f":
        raise ValueError(f"{name}: expected a floating-point array, got dtype {a.dtype}")
    if a.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values (found NaN or Inf)")
    return np.ascontiguousarray(a, dtype=np.float64)


def _matrix(name: str, value: Any, rows: Optional[int] = None, cols: Optional[int] = None,
            check_finite: bool = True) -> np.ndarray:
    a = _float_array(name, value, 2, check_finite)
    if (rows is not None and a.shape[0] != rows) or (cols is not None and a.shape[1] != cols):
        want = f"({'B' if rows is None else rows}, {'D' if cols is None else cols})"
        raise ValueError(f"{name}: expected shape {want}, got {a.shape}")
    return a


def _vector(name: str, value: Any, size: Optional[int] = None) -> np.ndarray:
    a = _float_array(name, value, 1)
    if size is not None and a.shape[0] != size:
        raise ValueError(f"{name}: expected shape ({size},), got {a.shape}")
    if a.shape[0] < 1:
        raise ValueError(f"{name}: expected at least one entry")
    return a


#: Caps on the work of one call (README "Errors"): sampler steps ``num_steps`` / ``k_max`` and
#: diffusion train levels, and rows per sampler call ``batch_size``. Larger values are ValueErrors.
MAX_STEPS = 10_000
MAX_BATCH_SIZE = 65_536


def _time(name: str, value: Any) -> float:
    v = real(name, value)
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name}: expected a FM time in [0, 1], got {v}")
    return v


def _condition(cond: Any, cond_dim: int, batch: int, use_condition: bool, check_finite: bool = True) -> np.ndarray:
    """(B, cond_dim) float64 condition; a 1-D (cond_dim,) or one-row (1, cond_dim) condition is
    broadcast to all rows. ``check_finite`` as in :func:`_float_array`."""
    if not use_condition or cond_dim == 0:
        if use_condition and cond is not None:
            c = np.asarray(cond)
            if c.size != 0:
                raise ValueError(f"cond: the field takes no condition (cond_dim 0), got shape {c.shape}")
        return np.zeros((batch if use_condition else 0, 0))
    if cond is None:
        raise ValueError(f"cond: required, shape ({batch}, {cond_dim}) (or use_condition=False)")
    c = np.asarray(cond)
    if c.ndim == 2 and c.shape[0] == 1 and batch != 1:
        c = c[0]
    if c.ndim == 1:
        c = _vector("cond", c, cond_dim)
        return np.ascontiguousarray(np.broadcast_to(c, (batch, cond_dim)))
    return _matrix("cond", c, batch, cond_dim, check_finite)


def as_field(field: Any) -> "Field":
    """A C++ :class:`Field` as is; any other object with ``dim``, ``cond_dim`` and
    ``evaluate(x, s, cond, use_condition)`` wrapped in the C++ adapter ``PythonField``."""
    if isinstance(field, _d.Field):
        return field
    if field is None:
        raise ValueError("field: expected a field, got None")
    missing = [a for a in ("dim", "cond_dim", "evaluate") if not hasattr(field, a)]
    if missing:
        raise ValueError(f"field: expected an object with dim, cond_dim and evaluate(x, s, cond, use_condition); "
                         f"{type(field).__name__} lacks {', '.join(missing)}")
    integer("field.dim", field.dim, 1)
    integer("field.cond_dim", field.cond_dim, 0)
    return _d.PythonField(field)


class FieldMixin:
    """Mixin giving a Python subclass of a C++ field class (``_core.*.<Field>``) the validated
    numpy ``evaluate(x, s, cond=None, use_condition=True)``; list it first among the bases."""

    def evaluate(self, x, s, cond=None, use_condition: bool = True) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Field at FM time ``s`` on ``x`` (B, dim). ``cond`` (B, cond_dim) or (cond_dim,) when
        ``use_condition``; ignored otherwise. Returns ``(x1_hat, eps_hat, v)``, each (B, dim)."""
        x = _matrix("x", x, cols=self.dim)
        s = _time("s", s)
        c = _condition(cond, self.cond_dim, x.shape[0], bool(use_condition))
        return _d.Field.evaluate(self, x, s, c, bool(use_condition))


# ---------------------------------------------------------------------- schedule
class DiffusionSchedule(_d.DiffusionSchedule):
    """VP schedule over ``num_train_steps`` levels k = 0..K-1 (k = 0 least noise).

    Args:
        num_train_steps: K >= 2.
        beta_schedule: ``"linear"`` (``linspace(beta_start, beta_end, K)``, Ho et al. 2020) or
            ``"squaredcos_cap_v2"`` (improved DDPM / diffusers; betas clipped at 0.999;
            ``beta_start``/``beta_end`` unused).

    Attributes ``betas``, ``alphas`` (1 - beta), ``alpha_bars`` (cumulative products),
    ``log_snr`` (log(ab / (1 - ab))) are (K,) arrays.

    Common frame: ``level_for_time(s) -> (level, alpha_bar, clamped)`` is the continuous level
    whose SNR ``sqrt(ab / (1 - ab))`` equals ``s / (1 - s)`` (log-SNR interpolated linearly
    between integer levels). Times outside the schedule's SNR range, i.e.
    ``s < time_for_level(K - 1)`` or ``s > time_for_level(0)`` (including s = 0 and s = 1),
    clamp to level K-1 resp. 0 and report ``clamped=True``. ``time_for_level(level)`` is the
    inverse inside the range.
    """

    def __init__(self, num_train_steps: int, beta_schedule: str = "linear", beta_start: float = 1e-4,
                 beta_end: float = 0.02):
        if not isinstance(beta_schedule, str):
            raise ValueError(f"beta_schedule: expected 'linear' or 'squaredcos_cap_v2', got {beta_schedule!r}")
        super().__init__(integer("num_train_steps", num_train_steps, None, MAX_STEPS), beta_schedule, real("beta_start", beta_start),
                         real("beta_end", beta_end))

    def alpha_bar(self, k: int) -> float:
        """alpha_bar at integer level k in [-1, K-1] (k = -1: 1, the clean end)."""
        return super().alpha_bar(integer("k", k))

    def level_for_time(self, s: float) -> Tuple[float, float, bool]:
        return super().level_for_time(_time("s", s))

    def time_for_level(self, level: float) -> float:
        return super().time_for_level(real("level", level))

    def alpha_bar_at(self, level: float) -> float:
        return super().alpha_bar_at(real("level", level))


def _schedule(schedule: Any) -> _d.DiffusionSchedule:
    if not isinstance(schedule, _d.DiffusionSchedule):
        raise ValueError(f"schedule: expected a DiffusionSchedule, got {type(schedule).__name__}")
    return schedule


# ---------------------------------------------------------------------- fields
def _core_network(network: Any):
    core = getattr(network, "core", network)
    if not isinstance(core, _core.nn.Network):
        raise ValueError(f"network: expected an energyaction.nn.Network, got {type(network).__name__}")
    return core


class FlowPolicy(FieldMixin, _d.FlowPolicy):
    """Flow-matching policy: ``network(x_s, t = s, cond)`` predicts the velocity ``v``.

    Args:
        network: :class:`energyaction.nn.Network` with ``input_dim == output_dim`` (= ``dim``);
            its ``cond_dim`` is the policy's. Condition dropped = zero condition vector.
    """

    def __init__(self, network):
        super().__init__(_core_network(network))
        self._network_wrapper = network

    @property
    def network(self):
        return self._network_wrapper


class DiffusionPolicy(FieldMixin, _d.DiffusionPolicy):
    """Diffusion (DDPM/DDIM) policy: ``network(x_k, t = k, cond)`` predicts the noise ``eps``,
    with ``t`` the continuous train level as a float (0..K-1) of ``schedule``.

    In the common frame at time ``s``: level with matching SNR (alpha_bar ``ab``), input
    ``x_k = x_s sqrt(ab) / s``, ``x1_hat = (x_s - (1 - s) eps) / s``, ``v = (x_s - eps) / s``
    (computed without dividing by s for s < 1/2; finite at s = 0 and s = 1, where the level is
    clamped to the schedule's end levels). Condition dropped = zero condition vector.
    """

    def __init__(self, network, schedule: DiffusionSchedule):
        super().__init__(_core_network(network), _schedule(schedule))
        self._network_wrapper = network

    @property
    def network(self):
        return self._network_wrapper


class GaussianField(FieldMixin, _d.GaussianField):
    """Exact flow-matching field of data ``N(mean, cov)`` (no condition; cond_dim 0).

    ``x_s ~ N(s m, S)``, ``S = s^2 cov + (1-s)^2 I``; ``x1_hat = m + s cov S^-1 (x - s m)``,
    ``eps_hat = (1-s) S^-1 (x - s m)``, ``v = x1_hat - eps_hat``.

    Args:
        mean: (D,). cov: (D, D) symmetric positive definite.
    """

    def __init__(self, mean, cov):
        mean = _vector("mean", mean)
        super().__init__(mean, _matrix("cov", cov, mean.size, mean.size))


class GaussianMixtureField(FieldMixin, _d.GaussianMixtureField):
    """Exact flow-matching field of ``sum_j w_j N(means[j], covs[j])`` (no condition).

    Args:
        weights: (J,) positive (normalised internally). means: (J, D). covs: (J, D, D), each SPD.
    """

    def __init__(self, weights, means, covs):
        w = _vector("weights", weights)
        m = _matrix("means", means, rows=w.size)
        c = _float_array("covs", covs, 3)
        if c.shape != (w.size, m.shape[1], m.shape[1]):
            raise ValueError(f"covs: expected shape ({w.size}, {m.shape[1]}, {m.shape[1]}), got {c.shape}")
        super().__init__(w, m, [np.ascontiguousarray(ci) for ci in c])


class ConditionSwitchField(FieldMixin, _d.ConditionSwitchField):
    """An analytic policy with a condition-dropped variant: ``conditioned`` when
    ``use_condition`` (condition passed on; ``cond_dim = conditioned.cond_dim``), else
    ``unconditioned`` (evaluated with the condition dropped). E.g. an arm whose conditional and
    unconditional action distributions are two :class:`GaussianField` instances."""

    def __init__(self, conditioned, unconditioned):
        if conditioned is None or unconditioned is None:
            raise ValueError(f"{'conditioned' if conditioned is None else 'unconditioned'}: expected a field, got None")
        super().__init__(as_field(conditioned), as_field(unconditioned))


class GaussianEpsilonField(FieldMixin, _d.GaussianEpsilonField):
    """Exact VP epsilon predictor of ``N(mean, cov)`` on ``schedule`` (a diffusion-kind analytic
    field, queried through the common frame like :class:`DiffusionPolicy`):
    ``eps_hat = sqrt(1-ab) (ab cov + (1-ab) I)^-1 (x_k - sqrt(ab) mean)``."""

    def __init__(self, mean, cov, schedule: DiffusionSchedule):
        mean = _vector("mean", mean)
        super().__init__(mean, _matrix("cov", cov, mean.size, mean.size), _schedule(schedule))


# ---------------------------------------------------------------------- steps
def standard_normal(rows: int, cols: int, seed: int = 0) -> np.ndarray:
    """(rows, cols) i.i.d. N(0, 1) from ``std::mt19937_64(seed)`` (what the samplers use for x0)."""
    return _d.standard_normal(integer("rows", rows, 0), integer("cols", cols, 0), seed_arg(seed))


def vp_timesteps(num_train_steps: int, num_steps: int, timestep_spacing: str = "trailing") -> List[int]:
    """Decreasing levels of an N-step VP sampler (see :func:`sample_ddim`)."""
    return _d.vp_timesteps(integer("num_train_steps", num_train_steps), integer("num_steps", num_steps),
                           str(timestep_spacing))


def flow_euler_step(x, v, s: float, ds: float) -> np.ndarray:
    """``x + ds * v`` (x, v: (B, D)); requires ``0 <= s`` and ``s + ds <= 1``."""
    x = _matrix("x", x)
    return _d.flow_euler_step(x, _matrix("v", v, *x.shape), _time("s", s), real("ds", ds))


def _noise(noise, shape) -> np.ndarray:
    return np.zeros((0, 0)) if noise is None else _matrix("noise", noise, *shape)


def ddim_sigma(schedule: DiffusionSchedule, k: int, k_prev: int, eta: float) -> float:
    """``eta * sqrt((1-ab_prev)/(1-ab_k)) * sqrt(1 - ab_k/ab_prev)`` (ab_prev = 1 for k_prev = -1)."""
    return _d.ddim_sigma(_schedule(schedule), integer("k", k), integer("k_prev", k_prev), real("eta", eta))


def ddim_step(schedule: DiffusionSchedule, x_t, eps, k: int, k_prev: int, eta: float = 0.0, noise=None) -> np.ndarray:
    """DDIM step (Song et al. 2021 eq. 12) from level ``k`` to ``k_prev`` (``-1``: final step to
    alpha_bar = 1): ``x0 = (x_t - sqrt(1-ab_k) eps) / sqrt(ab_k)``,
    ``x_prev = sqrt(ab_prev) x0 + sqrt(1 - ab_prev - sigma^2) eps + sigma * noise``,
    sigma = :func:`ddim_sigma`. ``x_t``, ``eps``, ``noise``: (B, D); ``noise`` may be None when
    sigma = 0 (eta = 0)."""
    x_t = _matrix("x_t", x_t)
    return _d.ddim_step(_schedule(schedule), x_t, _matrix("eps", eps, *x_t.shape), integer("k", k),
                        integer("k_prev", k_prev), real("eta", eta), _noise(noise, x_t.shape))


def ddpm_sigma(schedule: DiffusionSchedule, k: int, k_prev: Optional[int] = None) -> float:
    """"fixed_small" standard deviation ``sqrt((1-ab_prev)/(1-ab_k) * (1 - ab_k/ab_prev))``."""
    k = integer("k", k)
    return _d.ddpm_sigma(_schedule(schedule), k, k - 1 if k_prev is None else integer("k_prev", k_prev))


def ddpm_step(schedule: DiffusionSchedule, x_t, eps, k: int, noise=None, clip_sample: bool = False,
              k_prev: Optional[int] = None) -> np.ndarray:
    """DDPM ancestral step (Ho et al. 2020): posterior mean
    ``sqrt(ab_prev) beta / (1-ab_k) x0 + sqrt(alpha) (1-ab_prev) / (1-ab_k) x_t`` with
    ``alpha = ab_k / ab_prev``, ``beta = 1 - alpha``, ``x0 = (x_t - sqrt(1-ab_k) eps) / sqrt(ab_k)``
    (clipped to [-1, 1] if ``clip_sample``), plus :func:`ddpm_sigma` ``* noise``. ``k_prev``
    defaults to ``k - 1``; no noise is added at k = 0 (``noise`` may then be None)."""
    x_t = _matrix("x_t", x_t)
    return _d.ddpm_step(_schedule(schedule), x_t, _matrix("eps", eps, *x_t.shape), integer("k", k),
                        _noise(noise, x_t.shape), bool(clip_sample), None if k_prev is None else integer("k_prev", k_prev))


# ---------------------------------------------------------------------- samplers
@dataclasses.dataclass
class SampleResult:
    """Output of a sampler.

    Attributes:
        samples: (B, dim) in the data frame (s = 1).
        steps: denoising steps taken. field_evaluations: calls of the field's evaluate.
        wall_time_us: C++ wall time of the run, microseconds.
        trajectory: with ``return_trajectory=True``, the common-frame state x_s (B, dim) before
            every step and after the last (steps + 1 arrays), else None.
        trajectory_times: FM time of each trajectory entry ((steps + 1,) array) or None.
    """

    samples: np.ndarray
    steps: int
    field_evaluations: int
    wall_time_us: float
    trajectory: Optional[List[np.ndarray]] = None
    trajectory_times: Optional[np.ndarray] = None

    @classmethod
    def _from_core(cls, r, with_trajectory: bool) -> "SampleResult":
        return cls(r.samples, r.steps, r.field_evaluations, r.wall_time_us,
                   r.trajectory if with_trajectory else None, r.trajectory_times if with_trajectory else None)


def prepare_sampler_inputs(field, cond, x0, batch_size, seed, use_condition):
    """Checked inputs of a sampler call: (field, cond (B, cond_dim), x0 (B, dim), seed,
    use_condition); x0 None draws B standard-normal rows from ``seed`` (B: ``batch_size``, else
    cond's rows, else 1). Shared by these samplers and ``energy``'s energy-aware ones."""
    f = as_field(field)
    use_condition = bool(use_condition)
    seed = seed_arg(seed)
    if batch_size is not None:
        batch_size = integer("batch_size", batch_size, 1, MAX_BATCH_SIZE)
    if x0 is not None:
        # The C++ samplers check x0 and cond for NaN/Inf themselves (ValueError naming them), so
        # ready float64 arrays skip the second scan here.
        x0 = _matrix("x0", x0, cols=f.dim, check_finite=False)
        if x0.shape[0] < 1:
            raise ValueError("x0: expected at least one row")
        if x0.shape[0] > MAX_BATCH_SIZE:
            raise ValueError(f"x0: {x0.shape[0]} rows exceed the batch cap MAX_BATCH_SIZE = {MAX_BATCH_SIZE}")
        if batch_size is not None and batch_size != x0.shape[0]:
            raise ValueError(f"batch_size: {batch_size} does not match x0 with {x0.shape[0]} rows")
        batch = x0.shape[0]
    else:
        batch = batch_size
        if batch is None:
            c = None if cond is None else np.asarray(cond)
            batch = c.shape[0] if (use_condition and c is not None and c.ndim == 2) else 1
            if batch > MAX_BATCH_SIZE:
                raise ValueError(f"cond: {batch} rows exceed the batch cap MAX_BATCH_SIZE = {MAX_BATCH_SIZE}")
        x0 = _d.standard_normal(batch, f.dim, seed)
    return f, _condition(cond, f.cond_dim, batch, use_condition, check_finite=False), x0, seed, use_condition


def sample_flow(field, num_steps: int, *, cond=None, x0=None, batch_size: Optional[int] = None, seed: int = 0,
                use_condition: bool = True, return_trajectory: bool = False) -> SampleResult:
    """Flow-matching Euler: ``num_steps`` uniform steps ``s_i = i/N``, ``x <- x + v(x, s_i) / N``.

    Args:
        field: any field (C++ or Python-implemented; diffusion fields via the common frame).
        num_steps: N >= 1 (N field evaluations).
        cond: (B, cond_dim), or (cond_dim,) broadcast to every row; required when the field takes
            a condition and ``use_condition``.
        x0: (B, dim) initial noise; default ``standard_normal(B, dim, seed)`` with B from
            ``batch_size``, else cond's rows, else 1.
        use_condition: False drops the condition (unconditional field).
        return_trajectory: record the states for plotting.
    """
    f, c, x0, _, use_condition = prepare_sampler_inputs(field, cond, x0, batch_size, seed, use_condition)
    r = _d.sample_flow(f, x0, c, integer("num_steps", num_steps, 1, MAX_STEPS), use_condition, bool(return_trajectory))
    return SampleResult._from_core(r, bool(return_trajectory))


def sample_flow_midpoint(field, num_steps: int, *, cond=None, x0=None, batch_size: Optional[int] = None,
                         seed: int = 0, use_condition: bool = True, return_trajectory: bool = False) -> SampleResult:
    """Flow-matching explicit midpoint (second order): ``num_steps`` steps of size ``h = 1/N``,
    ``x <- x + h v(x + h/2 v(x, s_i), s_i + h/2)``; 2N field evaluations, never at ``s = 1``.
    Arguments as :func:`sample_flow`. Curved (composed) fields integrate more accurately per
    field evaluation than with Euler (see docs/results/sampling.md)."""
    f, c, x0, _, use_condition = prepare_sampler_inputs(field, cond, x0, batch_size, seed, use_condition)
    r = _d.sample_flow_midpoint(f, x0, c, integer("num_steps", num_steps, 1, MAX_STEPS), use_condition, bool(return_trajectory))
    return SampleResult._from_core(r, bool(return_trajectory))


def sample_ddim(field, schedule: DiffusionSchedule, num_steps: int, *, eta: float = 0.0,
                timestep_spacing: str = "trailing", cond=None, x0=None, batch_size: Optional[int] = None,
                seed: int = 0, use_condition: bool = True, return_trajectory: bool = False) -> SampleResult:
    """DDIM (Song et al. 2021) with ``num_steps`` steps on ``schedule``'s levels.

    Levels (like diffusers): ``"trailing"`` (default) ``k_i = round(K - i K/N) - 1`` starts at the
    noisiest level K-1, which is what x0 ~ N(0, I) matches and what keeps few-step sampling
    accurate (Lin et al. 2024); ``"leading"`` ``k_i = (N-1-i) floor(K/N)`` ends at level 0. Each
    step goes to the next level in the list, the last to alpha_bar = 1 (returns x0_hat).
    ``eta`` in [0, 1]: 0 deterministic, 1 DDPM-like; per-step noise is seeded by ``seed``
    (a stream independent of x0's). Flow fields work through the common frame. Other arguments
    as :func:`sample_flow`.
    """
    f, c, x0, seed, use_condition = prepare_sampler_inputs(field, cond, x0, batch_size, seed, use_condition)
    r = _d.sample_ddim(f, _schedule(schedule), x0, c, integer("num_steps", num_steps, 1, MAX_STEPS), real("eta", eta),
                       str(timestep_spacing), seed, use_condition, bool(return_trajectory))
    return SampleResult._from_core(r, bool(return_trajectory))


def sample_ddpm(field, schedule: DiffusionSchedule, num_steps: Optional[int] = None, *,
                timestep_spacing: str = "trailing", clip_sample: bool = False, cond=None, x0=None,
                batch_size: Optional[int] = None, seed: int = 0, use_condition: bool = True,
                return_trajectory: bool = False) -> SampleResult:
    """DDPM ancestral sampling (Ho et al. 2020, "fixed_small" variance).

    ``num_steps=None`` (or K) runs every train level K-1..0; ``1 <= num_steps < K`` runs the
    strided subset of :func:`vp_timesteps` with the posterior between consecutive levels. No noise
    is added at the final step. ``clip_sample`` clips x0_hat to [-1, 1] in each step. Per-step
    noise is seeded by ``seed``. Other arguments as :func:`sample_flow`.
    """
    f, c, x0, seed, use_condition = prepare_sampler_inputs(field, cond, x0, batch_size, seed, use_condition)
    n = 0 if num_steps is None else integer("num_steps", num_steps, 1, MAX_STEPS)
    r = _d.sample_ddpm(f, _schedule(schedule), x0, c, n, str(timestep_spacing), seed, bool(clip_sample),
                       use_condition, bool(return_trajectory))
    return SampleResult._from_core(r, bool(return_trajectory))
