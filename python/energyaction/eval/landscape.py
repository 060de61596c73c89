"""Energy landscape of a real decision: the first keypose of an evaluation episode.

Resets the task's environment at the episode seed, samples the full EnergyAction decision with
the guided field (trajectory recorded), and draws E_total, E_comp and E_coord over the left arm's
(x, y) around the sampled action, with the denoising trajectory overlaid.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional, Tuple

import numpy as np


def decision_landscape(models_dir, task: str, seed: int, path, kind: str = "flow", half_width: float = 0.15,
                       resolution: int = 61, axes: Tuple[str, str] = ("left.x", "left.y"),
                       gamma_max: Optional[float] = 0.03) -> Optional[Path]:
    """Write a 1×3 PNG (E_total, E_comp, E_coord) to ``path``; returns the path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .. import denoise, energy, viz
    from ..envs import make_env
    from ..policies.features import observation_batch
    from .methods import _BIMANUAL_CODEC, FLOW_STEPS
    from .models import ModelSet

    models = ModelSet.load(models_dir, kinds=(kind, kind))
    env = make_env(task)
    obs, _ = env.reset(seed=int(seed))
    o = observation_batch(obs)
    hist = np.asarray(obs["history"], np.float64).reshape(1, 3, 16)
    cond = models.guided_cond(o, hist)
    res = denoise.sample_flow(models.guided(gamma_max=gamma_max), FLOW_STEPS["composed"], cond=cond,
                              x0=denoise.standard_normal(1, 20, int(seed)), return_trajectory=True)
    action = _BIMANUAL_CODEC.decode(res.samples[0])
    i0, i1 = (energy.ACTION_AXES.index(a) for a in axes)
    v0 = action[i0] + np.linspace(-half_width, half_width, resolution)
    v1 = action[i1] + np.linspace(-half_width, half_width, resolution)
    land = energy.landscape(models.total_energy(), action, cond[0], i0, v0, i1, v1)
    fig = Figure(figsize=(16, 4.6))
    FigureCanvasAgg(fig)
    for k, q in enumerate(("total", "comp", "coord")):
        ax = fig.add_subplot(1, 3, k + 1)
        viz.plot_energy_landscape(land, q, trajectory=res, ax=ax, log=True, marker=(action[i0], action[i1]),
                                  title={"total": "E_total", "comp": "E_comp", "coord": "E_coord"}[q])
    fig.suptitle(f"{task}, first decision of an evaluation episode: energies around the sampled action "
                 f"(red: {FLOW_STEPS['composed']}-step denoising trajectory)")
    fig.subplots_adjust(wspace=0.45, top=0.85)
    return Path(viz.save_figure(fig, str(path)))
