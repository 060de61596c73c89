"""The actors of the evaluated methods, all built from the same trained weights of one stage-2 run.

Which methods exist and what each is made of (field, prior, coordination terms, sampler, arm
kinds) is the registry :mod:`energyaction.methods`; :func:`build_actor` turns a registered spec
into an actor over a :class:`~energyaction.modelset.ModelSet`.

Fixed-step methods use the arms' default sampler (flow Euler; DDIM 50; DDPM 100; mixed kinds: the
kind with the most steps). Flow-Euler step counts come from the held-out sampling measurement
(``python -m energyaction.eval.accuracy``, docs/results/README.md): the joint policy and the
independent arms reach their error floor at 20 steps; the composition with the bimanual prior is a
curved field (where prior and arms disagree) that needs 50 steps to come within 0.3-0.5 cm of the
independent arms (5 steps: 5.8 cm vs 2.0 cm). The explicit midpoint rule was worse than Euler at
equal field evaluations on these fields, so Euler stays the default. Algorithms 1-2 are
flow-Euler based with K_max = 50, the fixed-step count of the composed methods. Grippers are thresholded at 0.5 (open/closed),
like the demonstrations' binary gripper states.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Mapping, Optional, Tuple

import numpy as np

from .. import denoise, energy
from .. import methods as method_registry
from ..action import LEFT_BASE, RIGHT_BASE, ArmCodec, BimanualCodec
from ..modelset import ModelSet
from ..policies.features import observation_batch
from ..policies.sampling import run_sampler, sampler_for
from .rollout import Decision

_BIMANUAL_CODEC = BimanualCodec()

#: Defaults of the evaluated methods (one home: energyaction.defaults, where each is explained):
#: FLOW_STEPS (flow-Euler steps of the fixed-step methods), EE_WEIGHT (fixed guidance weight of the
#: hand-clearance term; 0 is the paper's guidance), ALG_K_MIN / ALG_TAU_LOW_QUANTILE (Algorithms
#: 1-2: with K_MIN 1, the paper's, Algorithm 1 lost 28 points on the tuning seeds, 49.3 vs 77.3 %
#: at 50 fixed steps; with 30 none, 77.3 % at 36.7 steps on average), PRIOR_UNTIL (prior interval).
from ..defaults import ALG_K_MIN, ALG_TAU_LOW_QUANTILE, EE_WEIGHT, FLOW_STEPS, GAMMA_MAX, PRIOR_UNTIL  # noqa: F401


@dataclass(frozen=True)
class MethodOptions:
    """Knobs shared by the methods. steps: sampling steps of the fixed-step methods (None: the
    arm kinds' default); gamma_max: peak guidance strength of gamma(s) (None: GammaSchedule's
    default 1.0); k_max: step cap of Algorithms 1-2; learned_weights: trained coordination
    weights (False: uniform 1/6).

    Default gamma_max = 0.03, chosen by measured ablation (flow arms, 20 demos, 3 bimanual
    tasks, held-out validation demos): median keypose position error 5.4 cm without guidance,
    5.1 cm at 0.03, 5.9 cm at 0.1, 6.6 cm at 0.3, 9.4 cm at 1.0 (5 Euler steps); in closed loop
    gamma_max = 1.0 took coordinated_lift_ball from 50% to 0% success."""

    steps: Optional[int] = None
    gamma_max: Optional[float] = GAMMA_MAX
    k_max: int = FLOW_STEPS["composed"]
    learned_weights: bool = True
    ee_weight: float = EE_WEIGHT
    #: Algorithms 1-2: fewest steps (Alg. 1: the count below tau_low; Alg. 2: earliest stop);
    #: None: energyaction.defaults.ALG_K_MIN capped at k_max (see :attr:`effective_k_min`).
    k_min: Optional[int] = None
    #: Algorithms 1-2: quantiles of the calibration energies used as tau_low / tau_high (None: the
    #: ones the thresholds were calibrated at, calibration.json's q_low / q_high).
    tau_low_quantile: Optional[float] = ALG_TAU_LOW_QUANTILE
    tau_high_quantile: Optional[float] = None
    #: Composed methods: the bimanual prior is used for s <= prior_until (1: at every s, the paper's).
    prior_until: float = PRIOR_UNTIL

    def __post_init__(self):
        if self.steps is not None and int(self.steps) < 1:
            raise ValueError(f"steps: expected >= 1 or None, got {self.steps}")
        if self.gamma_max is not None and not float(self.gamma_max) >= 0:
            raise ValueError(f"gamma_max: expected >= 0 or None, got {self.gamma_max}")
        if int(self.k_max) < 1:
            raise ValueError(f"k_max: expected >= 1, got {self.k_max}")
        if self.k_min is not None and not 1 <= int(self.k_min) <= int(self.k_max):
            raise ValueError(f"k_min: expected 1 <= k_min <= k_max ({self.k_max}) or None, got {self.k_min}")
        if not 0.0 <= float(self.prior_until) <= 1.0:
            raise ValueError(f"prior_until: expected a value in [0, 1], got {self.prior_until}")
        for name in ("tau_low_quantile", "tau_high_quantile"):
            q = getattr(self, name)
            if q is not None and not 0.0 <= float(q) <= 1.0:
                raise ValueError(f"{name}: expected a quantile in [0, 1] or None, got {q}")
        if not (np.isfinite(float(self.ee_weight)) and float(self.ee_weight) >= 0):
            raise ValueError(f"ee_weight: expected a finite value >= 0, got {self.ee_weight}")

    @property
    def effective_k_min(self) -> int:
        """The step floor Algorithms 1-2 use: ``k_min``, or ALG_K_MIN capped at ``k_max``."""
        return int(self.k_min) if self.k_min is not None else min(int(ALG_K_MIN), int(self.k_max))


def _binarize_grippers(action: np.ndarray) -> np.ndarray:
    a = np.array(action, dtype=np.float64)
    for i in (7, 15):
        a[i] = 1.0 if a[i] >= 0.5 else 0.0
    return a


def _obs_batch(obs: Mapping[str, np.ndarray]):
    o = observation_batch(obs)
    hist = np.asarray(obs["history"], np.float64).reshape(1, 3, 16)
    return o, hist


@dataclass
class FieldActor:
    """Fixed-step sampling of a 20-D field; ``cond_fn(obs, history) -> (1, cond_dim)``."""

    field: object
    cond_fn: Callable
    sampler: str
    steps: int
    schedule: Optional[object] = None

    def act(self, obs: Mapping[str, np.ndarray], seed: int) -> Decision:
        t0 = time.perf_counter()
        o, hist = _obs_batch(obs)
        cond = self.cond_fn(o, hist)
        x0 = denoise.standard_normal(1, 20, int(seed))
        res = run_sampler(self.field, self.sampler, self.steps, schedule=self.schedule, cond=cond, x0=x0,
                          seed=int(seed) ^ 0x9E37)
        x = np.asarray(res.samples)[0]
        action = _binarize_grippers(_BIMANUAL_CODEC.decode(x))
        return Decision(action, int(res.steps), int(res.field_evaluations), 1e3 * (time.perf_counter() - t0), x)


@dataclass
class EnergyAwareActor:
    """Algorithm 1 (``adaptive``) or 2 (early stop) on the guided field over the coordination
    ``terms`` with ``E_total`` over the same terms."""

    models: ModelSet
    algorithm: int
    options: MethodOptions = MethodOptions()
    terms: Tuple[str, ...] = energy.ALL_TERMS

    def __post_init__(self):
        if self.algorithm not in (1, 2):
            raise ValueError(f"algorithm: expected 1 or 2, got {self.algorithm}")
        o = self.options
        self.tau_low, self.tau_high = self.models.thresholds(o.tau_low_quantile, o.tau_high_quantile)
        if self.tau_high < self.tau_low:
            raise ValueError(f"tau_high_quantile: gives tau_high {self.tau_high} below tau_low {self.tau_low}")
        self.k_max, self.k_min = int(o.k_max), o.effective_k_min
        self.field = self.models.guided(self.terms, learned=o.learned_weights, gamma_max=o.gamma_max,
                                        ee_weight=o.ee_weight, prior_until=o.prior_until)
        self.energy = self.models.total_energy(self.terms, learned=o.learned_weights)

    def act(self, obs: Mapping[str, np.ndarray], seed: int) -> Decision:
        t0 = time.perf_counter()
        o, hist = _obs_batch(obs)
        cond = self.models.guided_cond(o, hist)
        x0 = denoise.standard_normal(1, 20, int(seed))
        if self.algorithm == 1:
            res = energy.sample_adaptive(self.field, self.energy, cond=cond, x0=x0, tau_low=self.tau_low,
                                    tau_high=self.tau_high, k_max=self.k_max, k_min=self.k_min)
        else:
            res = energy.sample_early_stop(self.field, self.energy, cond=cond, x0=x0, tau_low=self.tau_low,
                                      k_max=self.k_max, k_min=self.k_min)
        x = np.asarray(res.samples)[0]
        action = _binarize_grippers(_BIMANUAL_CODEC.decode(x))
        return Decision(action, int(np.asarray(res.steps)[0]), int(np.asarray(res.field_evaluations)[0]),
                        1e3 * (time.perf_counter() - t0), x)


@dataclass
class UnimanualActor:
    """One arm policy on a unimanual task: the acting arm (from the env's reset info, or fixed)
    samples its keypose with the policy's default sampler; the idle arm holds its pose."""

    policy: object            # TrainedPolicy (10-D conditional arm policy with its encoder)
    arm: Optional[int] = None

    def __post_init__(self):
        self.field = self.policy.export()
        self.sampler, self.steps = self.policy.policy.default_sampler()
        self.schedule = self.policy.policy.config.schedule() if self.sampler != "flow" else None
        self.codecs = [ArmCodec(base=b) for b in (LEFT_BASE, RIGHT_BASE)]
        self._fixed = self.arm

    def reset(self, info: Mapping) -> None:
        if self._fixed is None:
            a = info.get("arm")
            if a not in ("left", "right"):
                raise ValueError(f"info['arm']: a unimanual task reports 'left' or 'right', got {a!r}")
            self.arm = ("left", "right").index(a)

    def act(self, obs: Mapping[str, np.ndarray], seed: int) -> Decision:
        if self.arm is None:
            raise ValueError("arm: unknown acting arm (call reset(info) or pass arm=)")
        t0 = time.perf_counter()
        o, hist = _obs_batch(obs)
        cond = self.policy.encoder.arm(o, hist, self.arm).astype(np.float64)
        x0 = denoise.standard_normal(1, 10, int(seed))
        res = run_sampler(self.field, self.sampler, self.steps, schedule=self.schedule, cond=cond, x0=x0,
                          seed=int(seed) ^ 0x9E37)
        action = hist[0, -1].copy()
        action[8 * self.arm:8 * self.arm + 8] = self.codecs[self.arm].decode(res.samples[0])
        return Decision(_binarize_grippers(action), int(res.steps), int(res.field_evaluations),
                        1e3 * (time.perf_counter() - t0))


def build_actor(method: str, models: ModelSet, options: MethodOptions = MethodOptions()):
    """The actor of ``method`` (a name of :mod:`energyaction.methods`) over ``models``; a kind swap
    ``full[L+R]`` needs models loaded with those kinds (``ModelSet.for_method``), else ValueError."""
    spec = method_registry.get(method)
    models.check_method(method)
    if spec.field == "joint":
        if models.joint is None:
            raise ValueError(f"method {method!r}: no joint policy in {models.folder}")
        name, k = models.joint.policy.default_sampler()
        k = FLOW_STEPS[spec.flow_steps_key] if name == "flow" else k
        k = int(options.steps) if options.steps is not None else k
        sched = models.joint.policy.config.schedule() if name != "flow" else None
        return FieldActor(models.field("joint"), models.joint_cond, name, k, sched)
    if spec.algorithm:
        return EnergyAwareActor(models, spec.algorithm, options, spec.terms)
    sampler, steps, schedule = sampler_for([models.left.policy, models.right.policy])
    if sampler == "flow":
        steps = FLOW_STEPS[spec.flow_steps_key]
    if options.steps is not None:
        steps = int(options.steps)
    if spec.field == "composed":
        return FieldActor(models.composed(with_prior=spec.prior, prior_until=options.prior_until),
                          models.composed_cond, sampler, steps, schedule)
    return FieldActor(models.guided(spec.terms, options.learned_weights, options.gamma_max, options.ee_weight,
                                    options.prior_until),
                      models.guided_cond, sampler, steps, schedule)
