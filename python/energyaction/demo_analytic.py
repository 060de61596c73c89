"""Analytic composition demo: two 2-D Gaussian "arm" policies plus a coupling prior, composed with
:class:`energyaction.compose.ComposedField`, sampled by flow Euler, DDIM, and a mixed
flow + diffusion pair, and compared with the closed-form product.

Setup (exact, see ``tests/python/test_compose.py`` for the derivation): joint vector
``x = [x_L; x_R]`` (4-D). Prior ``N(m_bi, S_bi)`` couples the arms' second coordinates
(correlation 0.35 / sqrt(0.5 * 0.6)); arm i's conditional ``N(m_ic, S_i)`` and unconditional
``N(m_iu, S_i)`` share ``S_i = diag(lam, a_i)`` and differ along the first coordinate. The product
``p_bi * prod_i (p_ic / p_iu)^w_i`` is ``N(m_bi + [w_L d_L; w_R d_R], S_bi)`` and the composed
field is exactly its flow-matching field at every time.
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from typing import Dict, List, Optional

import numpy as np

from . import denoise as D
from .compose import ComposedField


@dataclass
class ProductProblem:
    """The demo's fields and closed-form target."""

    flow_pair: ComposedField
    mixed_pair: ComposedField
    schedule: D.DiffusionSchedule
    target_mean: np.ndarray
    target_cov: np.ndarray
    conditional_means: np.ndarray  # [m_Lc; m_Rc], what each arm alone would aim for
    prior_mean: np.ndarray
    prior_cov: np.ndarray


def product_problem(w_left: float = 1.5, w_right: float = 0.5) -> ProductProblem:
    lam = 0.3
    prior_cov = np.array([[lam, 0, 0, 0], [0, 0.5, 0, 0.35], [0, 0, lam, 0], [0, 0.35, 0, 0.6]])
    prior_mean = np.array([0.2, 0.1, -0.1, 0.3])
    s_l, s_r = np.diag([lam, 0.4]), np.diag([lam, 0.7])
    m_lu, m_lc = np.array([0.1, -0.2]), np.array([0.9, -0.2])
    m_ru, m_rc = np.array([-0.3, 0.5]), np.array([-1.0, 0.5])
    schedule = D.DiffusionSchedule(1000, beta_schedule="squaredcos_cap_v2")
    left = D.ConditionSwitchField(D.GaussianField(m_lc, s_l), D.GaussianField(m_lu, s_l))
    right_flow = D.ConditionSwitchField(D.GaussianField(m_rc, s_r), D.GaussianField(m_ru, s_r))
    right_diffusion = D.ConditionSwitchField(D.GaussianEpsilonField(m_rc, s_r, schedule),
                                             D.GaussianEpsilonField(m_ru, s_r, schedule))
    prior = D.GaussianField(prior_mean, prior_cov)
    target_mean = prior_mean + np.concatenate([w_left * (m_lc - m_lu), w_right * (m_rc - m_ru)])
    return ProductProblem(
        flow_pair=ComposedField(left, right_flow, prior, w_left=w_left, w_right=w_right),
        mixed_pair=ComposedField(left, right_diffusion, prior, w_left=w_left, w_right=w_right),
        schedule=schedule, target_mean=target_mean, target_cov=prior_cov,
        conditional_means=np.concatenate([m_lc, m_rc]), prior_mean=prior_mean, prior_cov=prior_cov)


def run_samplers(problem: ProductProblem, num_samples: int, flow_steps: int, ddim_steps: int,
                 seed: int) -> Dict[str, D.SampleResult]:
    """Sample the composed field with each sampler (same initial noise)."""
    x0 = D.standard_normal(num_samples, 4, seed)
    return {
        "flow Euler (flow + flow)": D.sample_flow(problem.flow_pair, flow_steps, x0=x0),
        "DDIM eta=0 (flow + flow)": D.sample_ddim(problem.flow_pair, problem.schedule, ddim_steps, x0=x0),
        "flow Euler (flow + diffusion)": D.sample_flow(problem.mixed_pair, flow_steps, x0=x0),
        "DDIM eta=0 (flow + diffusion)": D.sample_ddim(problem.mixed_pair, problem.schedule, ddim_steps, x0=x0),
    }


def _ellipse(mean2: np.ndarray, cov2: np.ndarray, k: float, n: int = 200) -> np.ndarray:
    w, v = np.linalg.eigh(cov2)
    t = np.linspace(0, 2 * np.pi, n)
    return mean2 + k * (np.stack([np.cos(t), np.sin(t)], 1) * np.sqrt(w)) @ v.T


def plot(problem: ProductProblem, results: Dict[str, D.SampleResult], path: str, max_points: int = 3000) -> None:
    """Scatter of each sampler's samples in the left-arm, right-arm and coupling planes, with the
    closed-form product's 1/2/3-sigma contours; written atomically to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    planes = [((0, 1), "left arm  (x_L1, x_L2)"), ((2, 3), "right arm  (x_R1, x_R2)"),
              ((1, 3), "coupling  (x_L2, x_R2)")]
    names = list(results)
    fig, axes = plt.subplots(len(names), len(planes), figsize=(4.2 * len(planes), 3.6 * len(names)), squeeze=False)
    for r, name in enumerate(names):
        xs = results[name].samples[:max_points]
        for c, ((i, j), title) in enumerate(planes):
            ax = axes[r, c]
            ax.scatter(xs[:, i], xs[:, j], s=2, alpha=0.25, color="tab:blue", rasterized=True)
            idx = [i, j]
            for k in (1, 2, 3):
                e = _ellipse(problem.target_mean[idx], problem.target_cov[np.ix_(idx, idx)], k)
                ax.plot(e[:, 0], e[:, 1], color="tab:red", lw=1.2, label="closed-form product" if k == 1 else None)
            ax.plot(*problem.prior_mean[idx], "k+", ms=10, label="prior mean")
            ax.plot(*problem.conditional_means[idx], "gx", ms=9, label="arm conditional mean")
            ax.set_title(f"{name}\n{title}", fontsize=9)
            ax.set_aspect("equal", adjustable="datalim")
            if r == 0 and c == 0:
                ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".composition-", suffix=".png", dir=directory)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.remove(tmp)


def run(num_samples: int = 20000, flow_steps: int = 200, ddim_steps: int = 300, seed: int = 0,
        out_dir: str = "runs/demo", make_plot: bool = True, print_fn=print) -> Dict[str, Dict[str, float]]:
    """Run the demo; print statistics; write ``<out_dir>/composition.png``. Returns per-sampler
    max-abs mean and covariance errors against the closed-form product and the wall time."""
    problem = product_problem()
    results = run_samplers(problem, num_samples, flow_steps, ddim_steps, seed)
    print_fn(f"Composed bimanual field: prior N(m_bi, S_bi) + w_L (left cond - uncond) + w_R (right cond - uncond), "
             f"N = {num_samples} samples")
    print_fn(f"closed-form product mean {np.array2string(problem.target_mean, precision=3)}")
    print_fn(f"closed-form product cov\n{np.array2string(problem.target_cov, precision=3)}")
    se_mean = 5 * np.sqrt(np.diag(problem.target_cov) / num_samples).max()
    print_fn(f"{'sampler':32s} {'steps':>5s} {'max|mean err|':>14s} {'max|cov err|':>13s} {'corr(L2,R2)':>12s} "
             f"{'time ms':>8s}")
    stats: Dict[str, Dict[str, float]] = {}
    target_corr = problem.target_cov[1, 3] / np.sqrt(problem.target_cov[1, 1] * problem.target_cov[3, 3])
    for name, r in results.items():
        mean_err = float(np.abs(r.samples.mean(0) - problem.target_mean).max())
        cov_err = float(np.abs(np.cov(r.samples, rowvar=False) - problem.target_cov).max())
        corr = float(np.corrcoef(r.samples[:, 1], r.samples[:, 3])[0, 1])
        stats[name] = {"mean_error": mean_err, "cov_error": cov_err, "corr_L2_R2": corr,
                       "wall_time_us": r.wall_time_us, "steps": r.steps}
        print_fn(f"{name:32s} {r.steps:5d} {mean_err:14.4f} {cov_err:13.4f} {corr:12.3f} {r.wall_time_us / 1e3:8.1f}")
    print_fn(f"closed-form corr(L2,R2) = {target_corr:.3f}; 5 standard errors of the mean ~ {se_mean:.4f}")
    if make_plot:
        path = os.path.join(out_dir, "composition.png")
        plot(problem, results, path)
        print_fn(f"wrote {path}")
    return stats
