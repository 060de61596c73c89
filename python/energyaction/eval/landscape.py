"""Energy landscape of a real decision: the first keypose of an evaluation episode.

Resets the task's environment at the episode seed, samples the decision of ``method`` exactly as
the closed-loop evaluation does (:func:`energyaction.eval.methods.build_actor`: the models the
method's name says, each kind's own sampler and step count, the method's guidance), and draws
E_total, E_comp and E_coord over two action axes around the sampled action, with the denoising
trajectory overlaid. A sampled action outside the reachable workspace is reported (a
``RuntimeWarning`` and ``LandscapeResult.outside_workspace``), and the figure's title says so.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Tuple

import numpy as np
from ..defaults import GAMMA_MAX


@dataclass
class LandscapeResult:
    """What :func:`decision_landscape_result` drew. action: (16,) sampled keypose ``[a_L; a_R]``
    (world frame, m); sampler / steps: how it was sampled; outside_workspace: the message of
    :func:`energyaction.modelset.workspace_violation` or None."""

    path: Path
    action: np.ndarray
    method: str
    kinds: Tuple[str, str]
    sampler: str
    steps: int
    outside_workspace: Optional[str]


def decision_landscape(models_dir, task: str, seed: int, path, kind: str = "flow", half_width: float = 0.15,
                       resolution: int = 61, axes: Tuple[str, str] = ("left.x", "left.y"),
                       gamma_max: Optional[float] = GAMMA_MAX, method: str = "full",
                       steps: Optional[int] = None) -> Path:
    """Write a 1×3 PNG (E_total, E_comp, E_coord) to ``path``; returns the path (see
    :func:`decision_landscape_result` for the arguments and the workspace report)."""
    return decision_landscape_result(models_dir, task, seed, path, kind=kind, half_width=half_width,
                                     resolution=resolution, axes=axes, gamma_max=gamma_max, method=method,
                                     steps=steps).path


def decision_landscape_result(models_dir, task: str, seed: int, path, kind: str = "flow", half_width: float = 0.15,
                              resolution: int = 61, axes: Tuple[str, str] = ("left.x", "left.y"),
                              gamma_max: Optional[float] = GAMMA_MAX, method: str = "full",
                              steps: Optional[int] = None) -> LandscapeResult:
    """Landscape of ``method``'s first decision (``full``, ``ecompose_temporal``,
    ``ecompose_spatial`` or a kind swap ``full[L+R]``; ``kind``: both arms' kind of the methods
    without kinds in their name; ``steps``: None for the method's evaluation default)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .. import denoise, energy, viz
    from ..envs import make_env
    from ..policies.features import observation_batch
    from ..policies.sampling import run_sampler
    from .methods import _BIMANUAL_CODEC, FieldActor, MethodOptions, build_actor
    from ..modelset import ModelSet, workspace_violation

    if int(resolution) < 2:
        raise ValueError(f"resolution: expected >= 2, got {resolution}")
    if not float(half_width) > 0:
        raise ValueError(f"half_width: expected > 0 m, got {half_width}")
    bad_axes = [a for a in axes if a not in energy.ACTION_AXES]
    if len(axes) != 2 or bad_axes:
        raise ValueError(f"axes: expected two of {energy.ACTION_AXES}, got {axes!r}")
    models = ModelSet.for_method(models_dir, method, kind)
    actor = build_actor(method, models, MethodOptions(steps=steps, gamma_max=gamma_max))
    if not isinstance(actor, FieldActor) or actor.cond_fn != models.guided_cond:
        raise ValueError(f"method: expected a guided fixed-step method (full, ecompose_temporal, ecompose_spatial, "
                         f"full[L+R]) whose energies the landscape shows, got {method!r}")
    env = make_env(task)
    obs, _ = env.reset(seed=int(seed))
    o = observation_batch(obs)
    hist = np.asarray(obs["history"], np.float64).reshape(1, 3, 16)
    cond = models.guided_cond(o, hist)
    res = run_sampler(actor.field, actor.sampler, actor.steps, schedule=actor.schedule, cond=cond,
                      x0=denoise.standard_normal(1, 20, int(seed)), seed=int(seed) ^ 0x9E37, return_trajectory=True)
    action = _BIMANUAL_CODEC.decode(res.samples[0])
    outside = workspace_violation(action)
    if outside is not None:
        warnings.warn(f"decision_landscape: {method} ({models.kinds[0]}+{models.kinds[1]}, {actor.sampler} "
                      f"{actor.steps} steps) sampled an action with {outside}; the landscape is drawn around it",
                      RuntimeWarning, stacklevel=2)
    i0, i1 = (energy.ACTION_AXES.index(a) for a in axes)
    v0 = action[i0] + np.linspace(-half_width, half_width, int(resolution))
    v1 = action[i1] + np.linspace(-half_width, half_width, int(resolution))
    land = energy.landscape(models.total_energy(), action, cond[0], i0, v0, i1, v1)
    fig = Figure(figsize=(16, 4.6))
    FigureCanvasAgg(fig)
    for k, q in enumerate(("total", "comp", "coord")):
        ax = fig.add_subplot(1, 3, k + 1)
        viz.plot_energy_landscape(land, q, trajectory=res, ax=ax, log=True, marker=(action[i0], action[i1]),
                                  title={"total": "E_total", "comp": "E_comp", "coord": "E_coord"}[q])
    title = (f"{task}, first decision of an evaluation episode, {method} (arms {models.kinds[0]}+{models.kinds[1]}): "
             f"energies around the sampled action (red: {actor.steps}-step {actor.sampler} trajectory)")
    if outside is not None:
        title += "\nWARNING: sampled action outside the reachable workspace"
    fig.suptitle(title)
    fig.subplots_adjust(wspace=0.45, top=0.8 if outside else 0.85)
    out = Path(viz.save_figure(fig, str(path)))
    return LandscapeResult(out, np.asarray(action), method, models.kinds, actor.sampler, int(actor.steps), outside)
