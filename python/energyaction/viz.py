"""Plots of energies (matplotlib, Agg-safe: no pyplot state, works headless).

:func:`plot_energy_landscape` draws a :class:`energyaction.energy.Landscape` as filled contours and
can overlay a denoising trajectory returned by a sampler, decoded to the landscape's coordinates.
"""
from __future__ import annotations

import os
from typing import Any, Optional, Sequence

import numpy as np

from .action import BimanualCodec
from .energy import ACTION_AXES, Landscape

__all__ = ["plot_energy_landscape", "trajectory_coordinates", "save_figure"]


def trajectory_coordinates(trajectory: Any, axis0: int, axis1: int, codec: Optional[BimanualCodec] = None,
                           row: int = 0) -> np.ndarray:
    """(n, 2) values of action coordinates ``axis0``, ``axis1`` along a denoising trajectory.

    ``trajectory`` may be: an (n, 20) array of internal states (decoded with ``codec``, default
    layout if None); an (n, 16) array of external actions; a list of (B, 20) arrays (one per step,
    as ``energyaction.denoise.SampleResult.trajectory``), of which batch row ``row`` is taken; an
    ``EnergyAwareResult`` (its ``trajectory[row]``) or a ``SampleResult`` (its ``trajectory``).
    """
    traj = trajectory
    if hasattr(traj, "energy_trace") and hasattr(traj, "trajectory"):  # EnergyAwareResult: one list per row
        if not 0 <= row < len(traj.trajectory):
            raise ValueError(f"row: expected an index in [0, {len(traj.trajectory)}), got {row}")
        traj = traj.trajectory[row]
    elif hasattr(traj, "trajectory") and hasattr(traj, "samples"):  # SampleResult: one (B, D) array per step
        if traj.trajectory is None:
            raise ValueError("trajectory: the sampler result holds no trajectory (use return_trajectory=True)")
        traj = traj.trajectory
    if isinstance(traj, (list, tuple)):
        if len(traj) == 0:
            raise ValueError("trajectory: empty")
        arrs = [np.asarray(t, dtype=np.float64) for t in traj]
        if all(a.ndim == 2 for a in arrs):
            if not 0 <= row < arrs[0].shape[0]:
                raise ValueError(f"row: expected an index in [0, {arrs[0].shape[0]}), got {row}")
            traj = np.stack([a[row] for a in arrs])
        else:
            traj = np.stack(arrs)
    t = np.asarray(traj, dtype=np.float64)
    if t.ndim != 2 or t.shape[1] not in (16, 20):
        raise ValueError(f"trajectory: expected shape (n, 20) internal or (n, 16) external, got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("trajectory: expected finite values (found NaN or Inf)")
    if t.shape[1] == 20:
        t = (BimanualCodec() if codec is None else codec).decode(t)
    return t[:, [axis0, axis1]]


def save_figure(fig, path: str, dpi: int = 120) -> str:
    """Write ``fig`` as PNG to ``path`` atomically (temporary file in the same folder, then
    rename), with the umask's permissions (0644 usually, not mkstemp's 0600)."""
    import io

    from .data import atomic_write
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    atomic_write(os.fspath(path), buf.getvalue())
    return os.fspath(path)


def _clip_to_box(start: np.ndarray, inside: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Where the segment from ``inside`` (in the box) towards ``start`` leaves the box [lo, hi]."""
    d = start - inside
    t = 1.0
    for k in range(2):
        if d[k] > 0:
            t = min(t, (hi[k] - inside[k]) / d[k])
        elif d[k] < 0:
            t = min(t, (lo[k] - inside[k]) / d[k])
    return inside + max(0.0, t) * d


def plot_energy_landscape(landscape: Landscape, quantity: str = "total", *, trajectory: Any = None,
                          codec: Optional[BimanualCodec] = None, row: int = 0, ax=None, path: Optional[str] = None,
                          levels: int = 30, log: bool = False, title: Optional[str] = None,
                          cmap: str = "viridis", marker: Optional[Sequence[float]] = None):
    """Filled contours of one energy of a landscape, optionally with a denoising trajectory.

    Args:
        landscape: from :func:`energyaction.energy.landscape`.
        quantity: "total", "comp", "coord" or a term name ("velocity", ..., "joint").
        trajectory: optional sampler trajectory (see :func:`trajectory_coordinates`), drawn as a
            line from x_0 (circle) to the sample (star).
        codec: decodes internal trajectories (default layout).
        row: batch row of a batched trajectory.
        ax: matplotlib Axes to draw into; default a new Agg figure.
        path: if given, the figure is saved there as PNG (atomically).
        levels: number of contour levels. log: contour log10(E + 1e-12).
        marker: optional (2,) point to mark (e.g. the base candidate).

    Returns:
        The matplotlib Figure.
    """
    if not isinstance(landscape, Landscape):
        raise ValueError(f"landscape: expected an energyaction.energy.Landscape, got {type(landscape).__name__}")
    Z = landscape.quantity(quantity)
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 2:
        raise ValueError(f"levels: expected an integer >= 2, got {levels!r}")
    from matplotlib.figure import Figure

    if ax is None:
        fig = Figure(figsize=(5.5, 4.5))
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure
    data = np.log10(Z + 1e-12) if log else Z
    if np.ptp(data) == 0.0:
        data = data + np.linspace(0.0, 1e-12, data.size).reshape(data.shape)  # flat: keep contourf valid
    cs = ax.contourf(landscape.values0, landscape.values1, data, levels=int(levels), cmap=cmap)
    fig.colorbar(cs, ax=ax, label=f"log10 {quantity}" if log else quantity)
    ax.contour(landscape.values0, landscape.values1, data, levels=min(int(levels), 10), colors="k",
               linewidths=0.4, alpha=0.5)
    lo = np.array([landscape.values0[0], landscape.values1[0]], np.float64)
    hi = np.array([landscape.values0[-1], landscape.values1[-1]], np.float64)
    if marker is not None:
        m = np.asarray(marker, dtype=np.float64)
        if m.shape != (2,):
            raise ValueError(f"marker: expected shape (2,), got {m.shape}")
        ax.plot(m[0], m[1], marker="+", color="w", markersize=12, mew=2, ls="none", label="marked action")
    if trajectory is not None:
        xy = trajectory_coordinates(trajectory, landscape.axis0, landscape.axis1, codec, row)
        ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:red", lw=1.5)
        ax.plot(xy[:, 0], xy[:, 1], ".", color="tab:red", ms=6)
        start = xy[0]
        if np.all(start >= lo) and np.all(start <= hi):
            ax.plot(start[0], start[1], "o", color="tab:red", mfc="none", ms=9, ls="none", label="start (x_0)")
        else:
            # The noise sample often lies outside the window: mark where the path enters it.
            inside = next((p for p in xy if np.all(p >= lo) and np.all(p <= hi)), None)
            if inside is not None:
                edge = _clip_to_box(start, inside, lo, hi)
                ax.plot(edge[0], edge[1], "o", color="tab:red", mfc="none", ms=9, ls="none", clip_on=False,
                        label=f"start (x_0 at {start[0]:.2f}, {start[1]:.2f}: path enters here)")
        ax.plot(xy[-1, 0], xy[-1, 1], "*", color="tab:orange", ms=14, mec="k", ls="none", label="sample")
    if ax.get_legend_handles_labels()[0]:
        # Below the axes, so that it never covers the contours or the path.
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7, frameon=False)
    ax.set_xlabel(f"{ACTION_AXES[landscape.axis0]} (m)" if landscape.axis0 % 8 < 3 else ACTION_AXES[landscape.axis0])
    ax.set_ylabel(f"{ACTION_AXES[landscape.axis1]} (m)" if landscape.axis1 % 8 < 3 else ACTION_AXES[landscape.axis1])
    ax.set_xlim(landscape.values0[0], landscape.values0[-1])
    ax.set_ylim(landscape.values1[0], landscape.values1[-1])
    ax.set_title(title if title is not None else f"energy landscape: {quantity}")
    if path is not None:
        save_figure(fig, path)
    return fig
