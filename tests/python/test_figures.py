"""Paper figures (eval.report, viz): real demo axes, shared step-histogram axes with fixed-step
reference lines, start points on landscapes, legends outside the data, no seeds in titles, 0644."""
import os
import stat

import numpy as np
import pytest

from energyaction.eval import report


def _records(demos=(5, 20), seeds=(0, 1, 2)):
    rng = np.random.default_rng(7)
    recs = []
    for m in ("joint", "full", "full_alg1"):
        for n in demos:
            for s in seeds:
                steps = [50] * 10 if m == "full" else ([20] * 10 if m == "joint" else list(rng.integers(1, 6, 10)))
                recs.append({"method": m, "task": "t", "demos": n, "seed": s, "episodes": 10,
                             "successes": int(rng.integers(0, 11)), "collisions": 0, "steps": steps,
                             "ms_per_action": [1.0] * 10})
    return recs


def _texts(fig):
    out = [fig._suptitle.get_text()] if fig._suptitle is not None else []
    for ax in fig.axes:
        out += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()]
    return out


def test_success_vs_demos_uses_demo_counts_as_ticks_and_error_bars():
    recs = _records(demos=(1, 5, 20, 100))
    rows = report.summarize(recs)
    fig = report.success_vs_demos_figure(report.average_over_tasks(rows, recs))
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "5", "20", "100"]
    lo, hi = ax.get_xlim()
    assert lo < 0 < 3 < hi and hi - lo == pytest.approx(4.0)
    # one errorbar container per method, each with vertical error segments
    assert len(ax.containers) == 3 and all(len(c.lines[2]) == 1 for c in ax.containers)
    leg = ax.get_legend()
    assert leg is not None
    fig.canvas.draw()
    # the legend is outside the axes box: it cannot hide data
    lb, ab = leg.get_window_extent(), ax.get_window_extent()
    assert lb.x0 >= ab.x1 - 1
    assert not any("seed " in t.lower() and any(ch.isdigit() for ch in t) for t in _texts(fig))


def test_success_vs_demos_single_count_is_one_labelled_tick():
    recs = _records(demos=(20,))
    rows = report.summarize(recs)
    fig = report.success_vs_demos_figure(report.average_over_tasks(rows, recs))
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["20"]
    lo, hi = ax.get_xlim()
    assert (lo, hi) == (-0.5, 0.5)


def test_step_histograms_share_axes_and_draw_fixed_methods_as_lines():
    rows = report.summarize(_records())
    fig = report.step_histograms_figure(rows)
    axes = [a for a in fig.axes]
    assert len(axes) == 1                           # only full_alg1 varies
    ax = axes[0]
    xs = sorted(l.get_xdata()[0] for l in ax.get_lines())
    assert xs == [20, 50]                           # joint and full as reference lines
    assert all(l.get_linestyle() == "--" for l in ax.get_lines())
    assert ax.get_xlim()[1] > 50                    # the reference lines are inside the axes
    assert len(fig.legends) == 1


def test_step_histograms_panels_share_axes():
    recs = _records()
    for r in recs:
        if r["method"] == "joint":
            r["method"] = "full_alg2"
            r["steps"] = [3, 4, 5, 5, 2, 1, 1, 2, 3, 4]
    fig = report.step_histograms_figure(report.summarize(recs))
    a, b = fig.axes
    assert a.get_shared_x_axes().joined(a, b) and a.get_shared_y_axes().joined(a, b)


def test_report_images_have_normal_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        recs = _records()
        report.write_report(recs, tmp_path)
    finally:
        os.umask(old)
    for name in ("success_vs_demos.png", "denoising_steps.png"):
        mode = stat.S_IMODE(os.stat(tmp_path / name).st_mode)
        assert mode == 0o644, (name, oct(mode))


def _landscape():
    from energyaction.energy import TERM_NAMES, Landscape
    v = np.linspace(0.0, 1.0, 11)
    Z = np.add.outer(v, v) ** 2
    return Landscape(0, 1, v, v, np.zeros(16), Z, Z, Z, {n: Z for n in TERM_NAMES})


def test_landscape_marks_the_start_inside_and_keeps_legend_off_the_data(tmp_path):
    from energyaction import viz
    L = _landscape()
    traj = np.zeros((4, 16))
    traj[:, 0] = [0.2, 0.4, 0.6, 0.7]
    traj[:, 1] = [0.1, 0.3, 0.5, 0.6]
    path = tmp_path / "l.png"
    old = os.umask(0o022)
    try:
        fig = viz.plot_energy_landscape(L, "total", trajectory=traj, path=str(path))
    finally:
        os.umask(old)
    ax = fig.axes[0]
    labels = ax.get_legend_handles_labels()[1]
    assert "start (x_0)" in labels and "sample" in labels
    fig.canvas.draw()
    assert ax.get_legend().get_window_extent().y1 <= ax.get_window_extent().y0 + 1   # below the axes
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o644


def test_landscape_start_outside_the_window_is_drawn_on_its_edge():
    from energyaction import viz
    L = _landscape()
    traj = np.zeros((3, 16))
    traj[:, 0] = [3.0, 0.5, 0.6]
    traj[:, 1] = [0.5, 0.5, 0.6]
    fig = viz.plot_energy_landscape(L, "total", trajectory=traj)
    ax = fig.axes[0]
    start = [l for l in ax.get_lines() if (l.get_label() or "").startswith("start")]
    assert len(start) == 1
    x, y = start[0].get_xdata()[0], start[0].get_ydata()[0]
    assert x == pytest.approx(1.0) and y == pytest.approx(0.5)


def test_replot_rewrites_a_report_folder(tmp_path):
    report.write_report(_records(), tmp_path)
    (tmp_path / "success_vs_demos.png").unlink()
    paths = report.replot(tmp_path)
    assert [p.name for p in paths] == ["success_vs_demos.png", "denoising_steps.png"]
    assert all(p.stat().st_size > 1000 for p in paths)
    with pytest.raises(OSError, match="folder"):
        report.replot(tmp_path / "missing")
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "results.json").write_text("[]")
    with pytest.raises(ValueError, match="folder"):
        report.replot(tmp_path / "x")


def test_replot_command(tmp_path, capsys):
    from energyaction.eval import replot
    report.write_report(_records(), tmp_path)
    assert replot.main([str(tmp_path)]) == 0
    assert "success_vs_demos.png" in capsys.readouterr().out
    assert replot.main([str(tmp_path / "missing")]) == 2
