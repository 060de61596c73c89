"""The trained models of one stage-2 run and the C++ objects built from them.

:class:`ModelSet` loads a stage-2 folder (see :mod:`energyaction.train.transfer`) and builds, once,
everything a method needs: the exported arm/prior/joint fields, the composed field, the
coordination energy (Panda chains at the dual-arm bases, adaptive weight network), the guided
field ``v_total``, the compositional energy ``E_comp`` and ``E_total``.

Conditions (docs/design.md §3-5): composed fields take ``[c_L; c_R]`` (each arm's own encoder); guided
fields and energies take ``[c_L; c_R; history (48); joints (14)]``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import energy
from . import methods as method_registry
from .backends import run_setup
from .checkpoint import verify_manifest
from .compose import ComposedField
from .data import read_json
from .energy import ALL_TERMS, term_indices
from .methods import ARM_KINDS, method_kinds
from .policies.features import observation_batch
from .policies.sampling import sampler_for
from .policies.trained import TrainedPolicy, load_policy
from .policies.weights import TrainedWeights, load_coordination_weights, masked_weight_network
from .tasks.base import PROPRIO_JOINTS


def workspace_violation(action: np.ndarray, margin: float = 0.0) -> Optional[str]:
    """None when both TCP positions of a (16,) keypose action lie inside the box every arm
    can reach (``energyaction.envs.ACTION_POSITION_BOUNDS``, m, world frame; widened by
    ``margin``), else a message naming the arm, the position and the box."""
    from .envs import ACTION_POSITION_BOUNDS   # envs imports the tasks: loaded on first use
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    lo, hi = ACTION_POSITION_BOUNDS[:, 0] - margin, ACTION_POSITION_BOUNDS[:, 1] + margin
    bad = []
    for i, arm in enumerate(("left", "right")):
        p = a[8 * i:8 * i + 3]
        if not np.all(np.isfinite(p)) or np.any(p < lo) or np.any(p > hi):
            bad.append(f"{arm} TCP at {np.round(p, 3).tolist()} m")
    if not bad:
        return None
    return (f"{' and '.join(bad)} outside the reachable workspace box x {ACTION_POSITION_BOUNDS[0].tolist()}, "
            f"y {ACTION_POSITION_BOUNDS[1].tolist()}, z {ACTION_POSITION_BOUNDS[2].tolist()} m")


#: ``parallel`` argument of every ComposedField built here (None: the machine default, i.e. the
#: right arm on a helper thread when there is more than one core). Worker processes of a parallel
#: experiment set it to False: each of them owns one core.
COMPOSE_PARALLEL: Optional[bool] = None


def init_single_core_worker(setup: Sequence[str] = ()) -> None:
    """Initialiser of a worker process that owns one core (parallel studies and sweeps): one
    PyTorch thread, no helper thread in composed fields (:data:`COMPOSE_PARALLEL`), then the
    ``setup`` plug-ins (``energyaction.backends.run_setup``)."""
    global COMPOSE_PARALLEL
    import torch
    torch.set_num_threads(1)
    COMPOSE_PARALLEL = False
    run_setup(setup)


#: Coordination settings of every energy built in training (weight calibration) and evaluation,
#: on top of the energy module's defaults (d_ee 0.15 m, d_joint 0.12 rad, joint-space mode, lam 1,
#: temperature 1). E_ee on the hands' capsules instead of the TCP distance: the arm-arm contacts of
#: the composed policy are hand against hand, parallel Panda hands touch at a TCP distance of about
#: 0.2 m while hands facing each other keep clear far closer (lift_ball's expert: 0.167 m), so no
#: single d_ee separates them (docs/results/README.md, "Why the composed policy collides").
SANDBOX_COORDINATION: Dict[str, object] = {"ee_mode": "hand_capsules"}


def coordination_params(**overrides):
    """Coordination parameters used everywhere in training and evaluation:
    :data:`SANDBOX_COORDINATION` over the energy module's defaults, then ``overrides``."""
    return energy.CoordinationParams(**{**SANDBOX_COORDINATION, **overrides})


def _terms(terms) -> Tuple[int, ...]:
    """Sorted term indices (the cache key of every object built over a subset of terms)."""
    return tuple(sorted(term_indices(terms)))


def _ee_term() -> int:
    return energy.TERM_NAMES.index("ee")


def gamma_schedule(gamma_max: Optional[float] = None, ee_weight: Optional[float] = None):
    """Guidance schedule gamma(s): the energy module's shape (quadratic in s, clipped to norm 1)
    with peak ``gamma_max`` (None: the module's default 1.0) and the fixed guidance weight
    ``ee_weight`` of the ``ee`` (hand-clearance) term (None or 0: the paper's guidance)."""
    kw = {} if gamma_max is None else {"gamma_max": float(gamma_max)}
    if ee_weight:
        fixed = [0.0] * len(energy.TERM_NAMES)
        fixed[_ee_term()] = float(ee_weight)
        kw["fixed_weights"] = tuple(fixed)
    return energy.GammaSchedule(**kw)


def coordination_energy(weight_network=None, **params):
    """``energyaction.energy.CoordinationEnergy`` with the Panda chains at the dual-arm bases
    (``weight_network``: ``energyaction.nn.Network`` or None for uniform weights)."""
    return energy.CoordinationEnergy(coordination_params(**params), weight_network=weight_network)


def coordination_terms(candidates: np.ndarray, history: np.ndarray, joints: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """Raw coordination terms of candidates: (N, M, 16) actions with (N, 3, 16) history and
    (N, 2, 7) current joints → (N, M, 6) (the raw terms do not depend on any weight network)."""
    coord = coordination_energy(None)
    n, m, _ = candidates.shape
    act = np.ascontiguousarray(candidates.reshape(n * m, 16), dtype=np.float64)
    hist = np.ascontiguousarray(np.repeat(np.asarray(history, np.float64).reshape(n, energy.HISTORY_DIM), m, axis=0))
    jnt = np.ascontiguousarray(np.repeat(np.asarray(joints, np.float64).reshape(n, energy.JOINTS_DIM), m, axis=0))
    out = np.empty((n * m, len(energy.TERM_NAMES)))
    for a in range(0, n * m, chunk):
        b = min(n * m, a + chunk)
        out[a:b] = coord.evaluate(action=act[a:b], history=hist[a:b], joints=jnt[a:b], gradient="none").terms
    return out.reshape(n, m, len(energy.TERM_NAMES))


@dataclass
class ModelSet:
    """Trained models of one (seed, N) cell; fields are exported on first use."""

    folder: Path
    left: TrainedPolicy
    right: TrainedPolicy
    prior: Optional[TrainedPolicy]
    joint: Optional[TrainedPolicy]
    weights: Optional[TrainedWeights]
    calibration: Dict
    #: CoordinationParams fields overriding the defaults in every coordination energy built here
    #: (e.g. ``{"d_ee": 0.001, "d_joint": 0.001}`` for the paper's safety distances).
    coordination_overrides: Dict = field(default_factory=dict)
    _cache: Dict = field(default_factory=dict, repr=False)

    @classmethod
    def load(cls, folder, kinds: Tuple[str, str] = ("flow", "flow"),
             coordination: Optional[Mapping[str, object]] = None) -> "ModelSet":
        overrides = dict(coordination or {})
        try:
            coordination_params(**overrides)   # unknown names / bad values fail here, not mid-run
        except TypeError as e:
            raise ValueError(f"coordination: expected CoordinationParams fields, got {sorted(overrides)} ({e})") from None
        folder = Path(folder)
        verify_manifest(folder)  # CheckpointError naming a file whose content hash changed
        kinds = tuple(kinds)
        if len(kinds) != 2 or any(k not in ARM_KINDS for k in kinds):
            raise ValueError(f"kinds: expected (left, right) kinds from {ARM_KINDS}, got {kinds!r}")
        left = cls._load_arm(folder, "left", kinds[0])
        right = cls._load_arm(folder, "right", kinds[1])
        prior = load_policy(folder / "prior.pt") if (folder / "prior.pt").exists() else None
        joint = load_policy(folder / "joint.pt") if (folder / "joint.pt").exists() else None
        weights = load_coordination_weights(folder / "coord_weights.pt") \
            if (folder / "coord_weights.pt").exists() else None
        calib = read_json(folder / "calibration.json") if (folder / "calibration.json").exists() else {}
        return cls(folder, left, right, prior, joint, weights, calib, overrides)

    @classmethod
    def for_method(cls, folder, method: str, kind: str = "flow",
                   coordination: Optional[Mapping[str, object]] = None) -> "ModelSet":
        """The models ``method`` needs: the arm kinds its name says (``full[ddpm+flow]`` loads
        ``left_ddpm.pt`` and ``right_flow.pt``), else ``kind`` for both arms."""
        return cls.load(folder, kinds=method_kinds(method, kind), coordination=coordination)

    @staticmethod
    def _load_arm(folder: Path, arm: str, kind: str) -> TrainedPolicy:
        path = folder / f"{arm}_{kind}.pt"
        if not path.exists():
            have = sorted(p.stem.split("_", 1)[1] for p in folder.glob(f"{arm}_*.pt"))
            raise ValueError(f"kinds: no {kind} {arm} arm in {folder} ({path.name} missing; {arm} arm kinds "
                             f"trained there: {have or 'none'})")
        tp = load_policy(path)
        if tp.policy.kind != kind:
            raise ValueError(f"kinds: {path} holds a {tp.policy.kind} policy, not the {kind} policy its name says")
        return tp

    @property
    def kinds(self) -> Tuple[str, str]:
        """(left, right) kinds of the loaded arm policies (read from the checkpoints)."""
        return self.left.policy.kind, self.right.policy.kind

    def check_method(self, method: str) -> None:
        """Raise ValueError when ``method`` names arm kinds (``full[L+R]``) other than the loaded ones."""
        kinds = method_registry.get(method).kinds
        if kinds is not None and kinds != self.kinds:
            raise ValueError(f"method {method!r}: names arm kinds {kinds} but the loaded arms are "
                             f"{self.kinds}; load them with ModelSet.for_method(folder, {method!r}) "
                             f"(or ModelSet.load(folder, kinds={kinds}))")

    def arm_sampler(self):
        """(sampler, steps, schedule) of the composed arms: each kind's own default sampler and
        step count (flow Euler, DDIM 50, DDPM 100); mixed kinds share one integration of the
        composed field at one time s, on the sampler of the kind with the most default steps
        (``energyaction.policies.sampling.sampler_for``)."""
        return sampler_for([self.left.policy, self.right.policy])

    # ------------------------------------------------------------------ cached C++ objects
    def _get(self, key, make):
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    def field(self, which: str):
        """Exported C++ field of ``left``/``right``/``prior``/``joint``."""
        tp = getattr(self, which)
        if tp is None:
            raise ValueError(f"{which}: not trained in {self.folder}")
        return self._get(("field", which), tp.export)

    def composed(self, with_prior: bool = True, prior_until: float = 1.0):
        """ComposedField of the two arms, with the bimanual prior for s <= ``prior_until``."""
        prior_until = float(prior_until) if with_prior else 1.0
        return self._get(("composed", with_prior, prior_until), lambda: ComposedField(
            self.field("left"), self.field("right"), self.field("prior") if with_prior else None,
            parallel=COMPOSE_PARALLEL, prior_until=prior_until))

    def weight_network(self, terms: Sequence[Union[str, int]] = ALL_TERMS, learned: bool = True):
        """C++ weight network over ``terms`` (names or indices of ``energy.TERM_NAMES``; learned MLP
        when trained, else uniform)."""
        terms = _terms(terms)
        spec_weights = self.weights.export() if (learned and self.weights is not None) else None
        return self._get(("weights", tuple(terms), learned and self.weights is not None),
                         lambda: masked_weight_network(spec_weights, terms))

    def coordination(self, terms: Sequence[Union[str, int]] = ALL_TERMS, learned: bool = True):
        terms = _terms(terms)
        return self._get(("coord", tuple(terms), learned),
                         lambda: coordination_energy(self.weight_network(terms, learned),
                                                     **self.coordination_overrides))

    def guided(self, terms: Sequence[Union[str, int]] = ALL_TERMS, learned: bool = True, gamma_max: Optional[float] = None,
               ee_weight: Optional[float] = None, prior_until: float = 1.0):
        """Guided field over the coordination ``terms``; ``ee_weight`` (fixed guidance weight of the ee
        term) applies only when ``ee`` is one of ``terms`` (the temporal-only ablation has none);
        ``prior_until``: see :meth:`composed`."""
        terms = _terms(terms)
        if _ee_term() not in terms:
            ee_weight = None
        key = ("guided", tuple(terms), learned, gamma_max, ee_weight, float(prior_until))
        return self._get(key, lambda: energy.GuidedField(
            self.composed(True, prior_until), self.coordination(terms, learned),
            gamma=gamma_schedule(gamma_max, ee_weight)))

    def compositional(self):
        return self._get("comp", lambda: energy.CompositionalEnergy(self.field("left"), self.field("right")))

    def total_energy(self, terms: Sequence[Union[str, int]] = ALL_TERMS, learned: bool = True):
        terms = _terms(terms)
        return self._get(("total", tuple(terms), learned), lambda: energy.TotalEnergy(
            self.compositional(), self.coordination(terms, learned), composed_cond_dim=self.composed_cond_dim))

    @property
    def composed_cond_dim(self) -> int:
        return self.left.encoder.arm_dim + self.right.encoder.arm_dim

    # ------------------------------------------------------------------ conditions
    def composed_cond(self, obs: Mapping[str, np.ndarray], history: np.ndarray) -> np.ndarray:
        """(B, C_L + C_R) float64 ``[c_L; c_R]``."""
        return np.concatenate([self.left.encoder.arm(obs, history, 0), self.right.encoder.arm(obs, history, 1)],
                              axis=-1).astype(np.float64)

    @staticmethod
    def context(history: np.ndarray, proprio: np.ndarray) -> np.ndarray:
        """(B, CONTEXT_DIM = 62) ``[history (48); joints (14)]`` (``energy.guided_condition``'s layout)
        from history (B, 3, 16) and proprio (B, 2, PROPRIO_DIM)."""
        return energy.guided_condition(np.zeros((1, 0)), *ModelSet._history_joints(history, proprio))

    @staticmethod
    def _history_joints(history: np.ndarray, proprio: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        history = np.asarray(history, np.float64).reshape(-1, energy.HISTORY_DIM)
        joints = np.asarray(proprio, np.float64)[..., PROPRIO_JOINTS].reshape(-1, energy.JOINTS_DIM)
        return history, joints

    def guided_cond(self, obs: Mapping[str, np.ndarray], history: np.ndarray) -> np.ndarray:
        """(B, C_L + C_R + CONTEXT_DIM) condition of the guided field and of the energies
        (``energy.guided_condition``)."""
        o = observation_batch(obs)
        return energy.guided_condition(self.composed_cond(obs, history), *self._history_joints(history, o["proprio"]))

    def joint_cond(self, obs: Mapping[str, np.ndarray], history: np.ndarray) -> np.ndarray:
        return self.joint.encoder.joint(obs, history).astype(np.float64)

    def thresholds(self, q_low: Optional[float] = None, q_high: Optional[float] = None) -> Tuple[float, float]:
        """(tau_low, tau_high) of Algorithms 1-2: the calibrated ones, or the calibration energies'
        ``q_low`` / ``q_high`` quantiles (one of the stored quantiles, calibration.json
        ``energy_quantiles``)."""
        if "tau_low" not in self.calibration:
            raise ValueError(f"calibration: {self.folder} has no calibrated thresholds (stage 2 calibration)")
        stored = self.calibration.get("energy_quantiles", {})

        def pick(name: str, q: Optional[float], default: float) -> float:
            if q is None:
                return default
            for key, value in stored.items():
                if abs(float(key) - float(q)) < 1e-9:
                    return float(value)
            raise ValueError(f"{name}: {q} is not among the stored calibration quantiles of {self.folder} "
                             f"({sorted(float(k) for k in stored)})")
        return (pick("tau_low_quantile", q_low, float(self.calibration["tau_low"])),
                pick("tau_high_quantile", q_high, float(self.calibration["tau_high"])))


#: Quantiles of the initial-step energies stored in calibration.json (MethodOptions.tau_*_quantile).
CALIBRATION_QUANTILES = (0.05, 0.1, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.7, 0.75, 0.8, 0.9, 0.95, 0.99)


def calibrate(models: ModelSet, samples: Mapping[str, np.ndarray], samples_per_observation: int = 4, seed: int = 0,
              q_low: float = 0.5, q_high: float = 0.9, k_max: int = 50) -> Dict:
    """Thresholds of Algorithms 1-2 from the initial-step energy E_total(x1_hat(x_0, s=0)) of the
    full guided field on the training observations (quantiles q_low, q_high)."""
    cond = models.guided_cond(samples, samples["history"])
    cal = energy.calibrate_thresholds(models.guided(), models.total_energy(), cond,
                                         samples_per_observation=int(samples_per_observation), seed=int(seed),
                                         q_low=float(q_low), q_high=float(q_high))
    tau_low, tau_high, e = cal.tau_low, cal.tau_high, np.asarray(cal.energies)
    return {"tau_low": float(tau_low), "tau_high": float(tau_high), "k_max": int(k_max), "q_low": q_low,
            "q_high": q_high, "observations": int(len(cond)), "energy_quantiles": {
                str(q): float(np.quantile(e, q)) for q in CALIBRATION_QUANTILES}}
