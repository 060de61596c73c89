"""An inspectable episode: the state of one task, the current decision of a method, its energies.

:class:`EpisodeSession` is what the web viewer shows, usable on its own from Python and notebooks:

- ``reset(seed)`` / ``step()`` run an episode of a Bullet task (the next keypose is the sampled
  action, or the scripted expert's with ``source="expert"``); ``on_frame`` callbacks receive the
  intermediate physics frames (``energyaction.sim.DualPandaScene.set_frame_callback``).
- ``decide(settings)`` samples the current decision with a :class:`DecisionSettings` (method,
  per-arm weights ``w_L``/``w_R``, guidance peak ``gamma``, sampler and steps, arm kinds) and
  returns a :class:`DecisionView`: ``candidates`` keyposes, each sampler step's one-step estimate
  ``x1_hat`` of the executed candidate, E_total / E_comp / E_coord with the six weighted terms,
  and a landscape over two chosen action coordinates.

Models: a stage-2 folder (``energyaction experiment`` / ``make demo``: ``runs/demo/stage2/seed0_n20``)
or, with ``models=None``, *untrained* arms (freshly initialised policies of the chosen kinds, with
condition statistics fitted on one expert episode), so that everything works without training; then
the expert drives the episode by default.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
from ..defaults import GAMMA_MAX

__all__ = ["EpisodeSession", "DecisionSettings", "DecisionView", "METHODS", "SAMPLERS", "KINDS", "untrained_models"]

#: Methods the viewer samples (eval.methods names; ``joint`` only with a trained joint policy).
METHODS = ("full", "ecompose", "independent", "joint")
#: Samplers: flow Euler, explicit midpoint (second order), DDIM, DDPM, and Algorithm 1 (adaptive).
SAMPLERS = ("euler", "midpoint", "ddim", "ddpm", "adaptive")
KINDS = ("flow", "ddpm", "ddim")
_RUNNER = {"euler": "flow", "midpoint": "midpoint", "ddim": "ddim", "ddpm": "ddpm"}


@dataclass(frozen=True)
class DecisionSettings:
    """Knobs of one decision. ``steps``/``sampler`` None: the method's evaluation default
    (eval.methods). ``gamma``: peak guidance strength (``full`` only); ``ee_weight``: fixed guidance
    weight of the hand-clearance term (None: eval.methods.EE_WEIGHT, as evaluated). ``axes``: landscape
    coordinates (``energyaction.energy.ACTION_AXES``), ``half_width`` (m) around the sample,
    ``resolution`` points per axis. ``candidates``: samples drawn (row 0 is executed)."""

    method: str = "full"
    w_left: float = 1.0
    w_right: float = 1.0
    gamma: float = GAMMA_MAX
    ee_weight: Optional[float] = None
    steps: Optional[int] = None
    sampler: Optional[str] = None
    left_kind: str = "flow"
    right_kind: str = "flow"
    candidates: int = 8
    axes: Tuple[str, str] = ("left.x", "left.y")
    half_width: float = 0.15
    resolution: int = 31
    seed: Optional[int] = None

    def validated(self) -> "DecisionSettings":
        from ..energy import ACTION_AXES
        if self.method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {self.method!r}")
        if self.sampler is not None and self.sampler not in SAMPLERS:
            raise ValueError(f"sampler: expected one of {SAMPLERS} or None, got {self.sampler!r}")
        for name in ("left_kind", "right_kind"):
            if getattr(self, name) not in KINDS:
                raise ValueError(f"{name}: expected one of {KINDS}, got {getattr(self, name)!r}")
        for name in ("w_left", "w_right", "gamma", "half_width"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {v!r}")
        if self.ee_weight is not None and not (isinstance(self.ee_weight, (int, float)) and np.isfinite(self.ee_weight)
                                               and self.ee_weight >= 0):
            raise ValueError(f"ee_weight: expected a finite number >= 0 or None, got {self.ee_weight!r}")
        if self.steps is not None and (not isinstance(self.steps, (int, np.integer)) or not 1 <= self.steps <= 1000):
            raise ValueError(f"steps: expected an integer in [1, 1000] or None, got {self.steps!r}")
        if not isinstance(self.candidates, (int, np.integer)) or not 1 <= self.candidates <= 256:
            raise ValueError(f"candidates: expected an integer in [1, 256], got {self.candidates!r}")
        if not isinstance(self.resolution, (int, np.integer)) or not 3 <= self.resolution <= 201:
            raise ValueError(f"resolution: expected an integer in [3, 201], got {self.resolution!r}")
        if len(self.axes) != 2 or any(a not in ACTION_AXES for a in self.axes) or self.axes[0] == self.axes[1]:
            raise ValueError(f"axes: expected two different names of {ACTION_AXES}, got {self.axes!r}")
        return self


@dataclass
class DecisionView:
    """One sampled decision. ``candidates`` (N, 16) external keyposes ``[a_L; a_R]`` (row 0 is
    the one executed, grippers thresholded), ``x1_hat`` (K + 1, 16): the one-step estimate at each
    sampler step of candidate 0 (the last row is the sample), ``states`` (K + 1, 16): the decoded
    sampler states, ``energies``: ``{"total", "comp", "coord"}`` of candidate 0 and
    ``terms``/``weights``/``weighted`` ((6,) in ``energy.TERM_NAMES`` order), ``landscape``:
    :class:`energyaction.energy.Landscape` around candidate 0 (None when not computed),
    ``steps`` (sampler steps taken), ``ms`` (sampling wall time)."""

    settings: DecisionSettings
    candidates: np.ndarray
    x1_hat: np.ndarray
    states: np.ndarray
    energies: Dict[str, float]
    terms: np.ndarray
    weights: np.ndarray
    weighted: np.ndarray
    landscape: Optional[object]
    steps: int
    ms: float
    sampler: str

    @property
    def action(self) -> np.ndarray:
        return self.candidates[0]


def _fit_encoder(task_name: str, seed: int):
    """Condition statistics from one expert episode of the task (both arms' views)."""
    from .. import tasks
    from ..envs import make_env
    from ..policies.features import ObservationLayout
    from ..train.stages import bimanual_encoder
    env = make_env(task_name)
    obs, _ = env.reset(seed=int(seed))
    rows = [obs]
    for step in env.task.expert():
        obs, *_ = env.step(step.action)
        rows.append(obs)
    samples = {k: np.stack([np.asarray(r[k]) for r in rows]) for k in ("object_slots", "object_mask", "proprio",
                                                                     "history", "task_id")}
    samples["target"] = np.zeros((len(rows), 16))
    layout = ObservationLayout.from_observation(samples, num_tasks=len(tasks.names()))
    return bimanual_encoder(samples, layout), layout


def untrained_models(task: str, kinds: Sequence[str] = KINDS, seed: int = 0, hidden: int = 64, depth: int = 2):
    """``{kind: ModelSet}`` of freshly initialised (untrained) left/right arms and prior of each
    kind (weights seeded by ``seed``), with condition statistics fitted on one expert episode of
    ``task`` and uniform coordination weights: the viewer's mode without trained models."""
    from .. import policies as P
    from ..modelset import ModelSet
    from ..policies.trained import TrainedPolicy
    encoder, layout = _fit_encoder(task, seed)
    net = {"hidden": int(hidden), "depth": int(depth)}
    out = {}
    for kind in kinds:
        arm = lambda s: P.unimanual_policy(kind, cond_dim=layout.arm_cond_dim, network=net, init_seed=s)
        left = TrainedPolicy(arm(seed * 3 + 1), encoder, "left")
        right = TrainedPolicy(arm(seed * 3 + 2), encoder, "right")
        prior = TrainedPolicy(P.bimanual_prior(kind, network=net, init_seed=seed * 3 + 3), None, "prior")
        out[kind] = ModelSet(Path(f"<untrained {kind}>"), left, right, prior, None, None, {})
    return out


class EpisodeSession:
    """One episode of a Bullet task with inspectable decisions (see the module docstring).

    Args:
        task: registered bimanual (or unimanual) Bullet task name.
        models: stage-2 folder, or None for untrained arms (:func:`untrained_models`).
        seed: first episode's task seed.
        source: who picks the executed keypose: "policy" (the sampled action) or "expert";
            default "policy" with trained models, "expert" without.
    """

    def __init__(self, task: str, models: Optional[Union[str, os.PathLike]] = None, seed: int = 0,
                 source: Optional[str] = None):
        from .. import tasks as registry
        from ..envs import make_env
        if not isinstance(task, str) or task not in registry.names():
            raise ValueError(f"task: expected a registered task name, got {task!r}")
        self.task_name = task
        self.models_dir = None if models is None else Path(os.fspath(models))
        if self.models_dir is not None and not self.models_dir.is_dir():
            raise OSError(f"models: no such folder {str(self.models_dir)!r}")
        self.source = source or ("policy" if models is not None else "expert")
        if self.source not in ("policy", "expert"):
            raise ValueError(f"source: expected 'policy' or 'expert', got {self.source!r}")
        self.env = make_env(task)
        self.world = self.env.task.world
        self._models: Dict[Tuple[str, str], object] = {}
        self._untrained = None
        self.on_frame: List[Callable[[float], None]] = []
        self.executed: List[np.ndarray] = []
        self.last_decision: Optional[DecisionView] = None
        self.success = False
        self.done = False
        self.reset(seed)

    # ------------------------------------------------------------------ models
    @property
    def trained(self) -> bool:
        return self.models_dir is not None

    def available_kinds(self) -> Dict[str, List[str]]:
        """Kinds per arm: the ``left_<kind>.pt``/``right_<kind>.pt`` files of the folder (all kinds untrained)."""
        if not self.trained:
            return {"left": list(KINDS), "right": list(KINDS)}
        return {arm: [k for k in KINDS if (self.models_dir / f"{arm}_{k}.pt").exists()] for arm in ("left", "right")}

    def has_joint(self) -> bool:
        return self.trained and (self.models_dir / "joint.pt").exists()

    def models(self, left_kind: str = "flow", right_kind: str = "flow"):
        """The ModelSet of these arm kinds (cached)."""
        key = (left_kind, right_kind)
        if key not in self._models:
            if self.trained:
                from ..modelset import ModelSet
                kinds = self.available_kinds()
                for arm, k in zip(("left", "right"), key):
                    if k not in kinds[arm]:
                        raise ValueError(f"{arm}_kind: {self.models_dir} has no {arm}_{k}.pt "
                                         f"(available: {kinds[arm]})")
                self._models[key] = ModelSet.load(self.models_dir, kinds=key)
            else:
                if self._untrained is None:
                    self._untrained = untrained_models(self.task_name, KINDS, seed=0)
                left, right = self._untrained[left_kind], self._untrained[right_kind]
                from ..modelset import ModelSet
                self._models[key] = ModelSet(Path(f"<untrained {left_kind}+{right_kind}>"), left.left, right.right,
                                             left.prior, None, None, {})
        return self._models[key]

    # ------------------------------------------------------------------ episode
    def reset(self, seed: Optional[int] = None) -> Dict[str, np.ndarray]:
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
            self.seed = int(seed)
        self.obs, self.info = self.env.reset(seed=self.seed)
        self.t = 0
        self.executed = [self.env.task.current_keypose().copy()]
        self._expert = None
        self.success = bool(self.info.get("success", False))
        self.done = False
        self.last_decision = None
        return self.obs

    def _frame(self, t: float) -> None:
        for cb in list(self.on_frame):
            cb(t)

    def expert_action(self) -> Optional[np.ndarray]:
        """The scripted expert's next keypose from the current state (None when it is finished)."""
        if self._expert is None:
            self._expert = iter(self.env.task.expert())
        try:
            return np.asarray(next(self._expert).action, np.float64)
        except StopIteration:
            return None

    def step(self, action: Optional[np.ndarray] = None, frame_every: int = 8) -> Dict[str, object]:
        """Execute ``action`` (16,), or the next keypose of :attr:`source` (the last decision's
        action, sampled now if needed, or the expert's). ``on_frame`` callbacks run every
        ``frame_every`` physics steps. Returns the env's step info (plus ``action``)."""
        if self.done:
            raise RuntimeError("step: the episode is over (success or horizon); call reset()")
        if action is None:
            if self.source == "expert":
                action = self.expert_action()
                if action is None:
                    self.done = True
                    return {"success": self.success, "action": None}
            else:
                action = (self.last_decision or self.decide()).action
                self._expert = None
        elif self._expert is not None:
            self._expert = None
        if self.on_frame:
            self.world.set_frame_callback(self._frame, every=int(frame_every))
        try:
            self.obs, _, terminated, truncated, info = self.env.step(np.asarray(action, np.float64))
        finally:
            self.world.set_frame_callback(None)
        self.t += 1
        self.executed.append(self.env.task.current_keypose().copy())
        self.success = bool(info["success"])
        self.done = bool(terminated or truncated)
        self.last_decision = None
        return {**info, "action": np.asarray(action)}

    # ------------------------------------------------------------------ decisions
    def decision_seed(self) -> int:
        from ..eval.rollout import decision_seed
        return decision_seed(self.seed, self.t)

    def decide(self, settings: Optional[DecisionSettings] = None, landscape: bool = True) -> DecisionView:
        """Sample the current decision (see :class:`DecisionSettings`); stored as :attr:`last_decision`."""
        import time

        from .. import denoise, energy
        from ..action import BimanualCodec
        from ..compose import ComposedField
        from ..eval.methods import EE_WEIGHT, FLOW_STEPS, _binarize_grippers, _obs_batch
        from ..modelset import COMPOSE_PARALLEL, gamma_schedule
        from ..policies.sampling import sampler_for
        s = (settings or DecisionSettings()).validated()
        if s.method == "joint" and not self.has_joint():
            raise ValueError("method: 'joint' needs a trained joint policy (joint.pt) in the models folder")
        ms = self.models(s.left_kind, s.right_kind)
        codec = BimanualCodec()
        o, hist = _obs_batch(self.obs)
        default_sampler, default_steps, schedule = sampler_for([ms.left.policy, ms.right.policy])
        if default_sampler == "flow":
            default_steps = FLOW_STEPS["independent" if s.method == "independent" else "composed"]
        if s.method == "joint":
            fld, cond = ms.field("joint"), ms.joint_cond(o, hist)
            name, k = ms.joint.policy.default_sampler()
            default_sampler, default_steps = name, (FLOW_STEPS["joint"] if name == "flow" else k)
            schedule = ms.joint.policy.config.schedule() if name != "flow" else None
        else:
            composed = ComposedField(ms.field("left"), ms.field("right"),
                                     ms.field("prior") if s.method != "independent" and ms.prior is not None else None,
                                     w_left=float(s.w_left), w_right=float(s.w_right), parallel=COMPOSE_PARALLEL)
            if s.method == "full":
                ee_weight = EE_WEIGHT if s.ee_weight is None else float(s.ee_weight)
                fld = energy.GuidedField(composed, ms.coordination(), gamma=gamma_schedule(float(s.gamma), ee_weight))
                cond = ms.guided_cond(o, hist)
            else:
                fld, cond = composed, ms.composed_cond(o, hist)
        sampler = s.sampler or {"flow": "euler"}.get(default_sampler, default_sampler)
        steps = int(s.steps or default_steps)
        if sampler in ("ddim", "ddpm") and schedule is None:
            schedule = denoise.DiffusionSchedule(100, beta_schedule="squaredcos_cap_v2")
        if sampler in ("ddim", "ddpm"):
            steps = min(steps, int(schedule.num_train_steps))
        seed = self.decision_seed() if s.seed is None else int(s.seed)
        n = int(s.candidates)
        x0 = denoise.standard_normal(n, 20, seed)
        cond_b = np.repeat(np.asarray(cond, np.float64).reshape(1, -1), n, axis=0)
        total = ms.total_energy()
        energy_cond = np.repeat(ms.guided_cond(o, hist).reshape(1, -1), n, axis=0)
        t0 = time.perf_counter()
        if sampler == "adaptive":
            tau = ms.thresholds() if "tau_low" in ms.calibration else (4.0, 10.0)
            res = energy.sample_adaptive(fld, total, cond=cond_b, energy_cond=energy_cond, x0=x0, tau_low=tau[0],
                                         tau_high=tau[1], k_max=steps)
            samples = np.asarray(res.samples)
            states = np.asarray(res.trajectory[0])
            x1 = np.asarray(res.x1_hat_trace[0])
            x1_hat = np.vstack([x1, samples[:1]])
            taken = int(np.asarray(res.steps)[0])
        else:
            from ..policies.sampling import run_sampler
            res = run_sampler(fld, _RUNNER[sampler], steps, schedule=schedule, cond=cond_b, x0=x0, seed=seed ^ 0x9E37,
                              return_trajectory=True)
            samples = np.asarray(res.samples)
            states = np.stack([np.asarray(t)[0] for t in res.trajectory])
            times = np.asarray(res.trajectory_times, np.float64)
            x1_hat = []
            for x, tt in zip(states, times):
                if tt >= 1.0 - 1e-9:
                    x1_hat.append(x)
                else:
                    x1_hat.append(np.asarray(fld.evaluate(x[None], float(tt), cond_b[:1], True)[0])[0])
            x1_hat = np.asarray(x1_hat)
            taken = int(res.steps)
        ms_elapsed = 1e3 * (time.perf_counter() - t0)
        candidates = np.stack([_binarize_grippers(a) for a in codec.decode(samples)])
        r = total.evaluate(samples[:1], energy_cond[:1])
        terms, weights = np.asarray(r.terms)[0], np.asarray(r.weights)[0]
        land = None
        if landscape:
            action = codec.decode(samples[0])
            i0, i1 = (energy.ACTION_AXES.index(a) for a in s.axes)
            grid = np.linspace(-s.half_width, s.half_width, int(s.resolution))
            land = energy.landscape(total, action, energy_cond[0], i0, action[i0] + grid, i1, action[i1] + grid)
        view = DecisionView(s, candidates, codec.decode(x1_hat), codec.decode(states),
                            {"total": float(np.asarray(r.total)[0]), "comp": float(np.asarray(r.comp)[0]),
                             "coord": float(np.asarray(r.coord)[0])}, terms, weights, weights * terms, land, taken,
                            ms_elapsed, sampler)
        self.last_decision = view
        return view

    def landscape_figure(self, view: Optional[DecisionView] = None, quantity: str = "total", size=(5.0, 4.0)):
        """Matplotlib Figure of the decision's landscape with the x1_hat path (start marked)."""
        from .. import viz
        view = view or self.last_decision
        if view is None or view.landscape is None:
            raise ValueError("view: no decision with a landscape (call decide() first)")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        fig = Figure(figsize=size)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
        viz.plot_energy_landscape(view.landscape, quantity, trajectory=view.x1_hat, ax=ax, log=True,
                                  title=f"E_{quantity} ({view.sampler}, {view.steps} steps)")
        fig.tight_layout()
        return fig
