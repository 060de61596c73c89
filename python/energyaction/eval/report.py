"""Aggregate evaluation records into the paper-style table (markdown, CSV, JSON) and PNG plots.

A *record* is one (method, task, number of demos, training seed) cell::

    {"method": str, "task": str, "demos": int, "seed": int, "episodes": int, "successes": int,
     "collisions": int (episodes with arm-arm contact), "steps": [int per action],
     "ms_per_action": [float per action]}

Success is reported as mean ± std over training seeds of the per-seed success rate (in %), the
way the paper reports it; collision rate likewise; denoising steps and ms/action are pooled over
every action of every episode.
"""
from __future__ import annotations

import csv
import io
import json
import math
import sys
from collections import abc, defaultdict
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Mapping, Optional, Sequence

import numpy as np

from .. import methods as method_registry
from ..data import atomic_write

class _MethodLabels(abc.Mapping):
    """Read-only view ``name -> display name`` of the registered methods in table order
    (:mod:`energyaction.methods`; a method registered later appears here too)."""

    def __getitem__(self, name: str) -> str:
        if name not in method_registry.names():
            raise KeyError(name)
        return method_registry.get(name).label

    def __iter__(self):
        return iter(method_registry.names())

    def __len__(self) -> int:
        return len(method_registry.names())


#: Display names in table order (the method registry's labels).
METHOD_LABELS = _MethodLabels()


def write_rows(out, rows: Sequence[Mapping], markdown_text: str) -> None:
    """Write measurement ``rows`` as JSON to ``out`` and ``markdown_text`` beside it (``.md``),
    atomically, creating the folder."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, json.dumps(list(rows), indent=2))
    atomic_write(out.with_suffix(".md"), markdown_text + "\n")


def run_table_tool(compute: Callable[[], Sequence[Mapping]], render: Callable[[Sequence[Mapping]], str],
                   out=None) -> int:
    """Shared tail of the measurement CLIs (eval.accuracy / sweep / contacts): ``compute()`` the rows
    (a ValueError or OSError becomes one ``error:`` line on stderr and exit code 2), print
    ``render(rows)``, write both to ``out`` when given (:func:`write_rows`); returns the exit code."""
    try:
        rows = compute()
    except (ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    text = render(rows)
    print(text)
    if out:
        write_rows(out, rows, text)
    return 0


def method_label(name: str) -> str:
    """Display name of a method (:func:`energyaction.methods.label`)."""
    return method_registry.label(name)


def _mean_std(values: Sequence[float]):
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=0))


def _method_rank(method_order: Optional[Sequence[str]] = None) -> Dict[str, int]:
    """Row order of the methods: ``method_order`` when given (e.g. ``eval --methods``), else the
    table order of :data:`METHOD_LABELS`."""
    return {m: i for i, m in enumerate(method_order if method_order is not None else METHOD_LABELS)}


def summarize(records: Iterable[Mapping], method_order: Optional[Sequence[str]] = None) -> List[Dict]:
    """One row per (method, task, demos): success/collision mean ± std over seeds (in %),
    pooled step and latency statistics, and the step histogram (rows in ``method_order``, else
    the table order)."""
    groups: Dict[tuple, List[Mapping]] = defaultdict(list)
    for r in records:
        groups[(r["method"], r["task"], int(r["demos"]))].append(r)
    rows = []
    for (method, task, demos), rs in groups.items():
        rates = [100.0 * r["successes"] / max(1, r["episodes"]) for r in rs]
        coll = [100.0 * r["collisions"] / max(1, r["episodes"]) for r in rs]
        steps = np.concatenate([np.asarray(r["steps"], dtype=np.float64) for r in rs]) if rs else np.zeros(0)
        ms = np.concatenate([np.asarray(r["ms_per_action"], dtype=np.float64) for r in rs]) if rs else np.zeros(0)
        s_mean, s_std = _mean_std(rates)
        c_mean, c_std = _mean_std(coll)
        hist = {}
        for k in steps.astype(int):
            hist[int(k)] = hist.get(int(k), 0) + 1
        rows.append({
            "method": method, "task": task, "demos": demos, "seeds": sorted(int(r["seed"]) for r in rs),
            "episodes": int(sum(r["episodes"] for r in rs)),
            "success_mean": s_mean, "success_std": s_std, "collision_mean": c_mean, "collision_std": c_std,
            "mean_steps": float(steps.mean()) if steps.size else float("nan"),
            "steps_histogram": dict(sorted(hist.items())),
            "ms_per_action": float(ms.mean()) if ms.size else float("nan"),
            "ms_per_action_p90": float(np.percentile(ms, 90)) if ms.size else float("nan"),
        })
    order = _method_rank(method_order)
    rows.sort(key=lambda r: (order.get(r["method"], len(order)), r["method"], r["demos"], r["task"]))
    return rows


def average_over_tasks(rows: Sequence[Mapping], records: Iterable[Mapping],
                       method_order: Optional[Sequence[str]] = None) -> List[Dict]:
    """Per (method, demos): success averaged over tasks per seed, then mean ± std over seeds."""
    per_seed: Dict[tuple, Dict[int, List[float]]] = defaultdict(lambda: defaultdict(list))
    for r in records:
        per_seed[(r["method"], int(r["demos"]))][int(r["seed"])].append(100.0 * r["successes"] / max(1, r["episodes"]))
    out = []
    for (method, demos), seeds in per_seed.items():
        m, s = _mean_std([np.mean(v) for v in seeds.values()])
        sub = [r for r in rows if r["method"] == method and r["demos"] == demos]
        steps = [r["mean_steps"] for r in sub if not math.isnan(r["mean_steps"])]
        ms = [r["ms_per_action"] for r in sub if not math.isnan(r["ms_per_action"])]
        coll = [r["collision_mean"] for r in sub]
        out.append({"method": method, "task": "average", "demos": demos, "success_mean": m, "success_std": s,
                    "collision_mean": float(np.mean(coll)) if coll else float("nan"),
                    "mean_steps": float(np.mean(steps)) if steps else float("nan"),
                    "ms_per_action": float(np.mean(ms)) if ms else float("nan")})
    order = _method_rank(method_order)
    out.sort(key=lambda r: (order.get(r["method"], len(order)), r["method"], r["demos"]))
    return out


def _pm(mean: float, std: float) -> str:
    if math.isnan(mean):
        return "–"
    return f"{mean:.1f} ± {std:.1f}"


def markdown_table(rows: Sequence[Mapping], averages: Sequence[Mapping]) -> str:
    """Success (%) per task and demos, plus average, collisions, steps and latency per method."""
    tasks = sorted({r["task"] for r in rows})
    demos = sorted({r["demos"] for r in rows})
    methods = list(dict.fromkeys(r["method"] for r in rows))
    cols = [(t, n) for t in tasks for n in demos]
    head = ["Method"] + [f"{t} ({n})" for t, n in cols] + [f"Avg ({n})" for n in demos] + \
        ["Arm-arm collisions %", "Mean steps", "ms/action"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in methods:
        cells = [method_label(m)]
        for t, n in cols:
            r = next((r for r in rows if r["method"] == m and r["task"] == t and r["demos"] == n), None)
            cells.append(_pm(r["success_mean"], r["success_std"]) if r else "–")
        for n in demos:
            a = next((a for a in averages if a["method"] == m and a["demos"] == n), None)
            cells.append(_pm(a["success_mean"], a["success_std"]) if a else "–")
        sub = [r for r in rows if r["method"] == m]
        coll = np.nanmean([r["collision_mean"] for r in sub]) if sub else float("nan")
        steps = np.nanmean([r["mean_steps"] for r in sub]) if sub else float("nan")
        ms = np.nanmean([r["ms_per_action"] for r in sub]) if sub else float("nan")
        cells += [f"{coll:.1f}", f"{steps:.2f}", f"{ms:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def csv_table(rows: Sequence[Mapping]) -> str:
    keys = ["method", "task", "demos", "episodes", "success_mean", "success_std", "collision_mean", "collision_std",
            "mean_steps", "ms_per_action", "ms_per_action_p90"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def write_report(records: Sequence[Mapping], out_dir, meta: Optional[Mapping] = None, title: str = "Results",
                 method_order: Optional[Sequence[str]] = None) -> Dict:
    """Write results.json, table.md, table.csv and the plots into ``out_dir``; returns the summary
    (rows in ``method_order`` when given, else the table order)."""
    out_dir = Path(out_dir)
    rows = summarize(records, method_order)
    averages = average_over_tasks(rows, records, method_order)
    md = f"# {title}\n\nSuccess rate in % (mean ± std over training seeds).\n\n" + markdown_table(rows, averages)
    summary = {"meta": dict(meta or {}), "rows": rows, "averages": averages, "records": list(records)}
    atomic_write(out_dir / "results.json", json.dumps(summary, indent=2, default=_json_default))
    atomic_write(out_dir / "table.md", md)
    atomic_write(out_dir / "table.csv", csv_table(rows + averages))
    plot_success_vs_demos(averages, out_dir / "success_vs_demos.png")
    plot_step_histograms(rows, out_dir / "denoising_steps.png")
    summary["markdown"] = md
    return summary


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _savefig(fig, path) -> Path:
    """PNG (120 dpi, tight box) written atomically with the umask's permissions (0644 usually)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    return atomic_write(path, buf.getvalue())


def _figure(width: float, height: float, **subplots):
    """An Agg figure and its axes without pyplot (no global state; safe in notebooks and threads)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig, fig.subplots(**subplots)


def success_vs_demos_figure(averages: Sequence[Mapping], ax=None):
    """Task-averaged success (mean ± std over training seeds) against the number of
    demonstrations per task, one series per method.

    The x axis is categorical: one tick per demonstration count that was run, labelled with the
    count (equal spacing, which reads like a log axis for 1, 5, 10, 20, 100), so a study with a
    single count shows one labelled tick instead of a 19-21 numeric axis. Series are dodged
    sideways so their error bars do not overlap; the legend sits outside the axes. Returns the
    matplotlib Figure."""
    if ax is None:
        fig, ax = _figure(6.4, 3.8)
    else:
        fig = ax.figure
    demos = sorted({int(a["demos"]) for a in averages})
    methods = list(dict.fromkeys(a["method"] for a in averages))
    pos = {n: i for i, n in enumerate(demos)}
    width = 0.5 / max(1, len(methods))
    for j, m in enumerate(methods):
        pts = sorted((int(a["demos"]), a["success_mean"], a["success_std"]) for a in averages if a["method"] == m)
        if not pts:
            continue
        n, y, e = (np.array(v, dtype=np.float64) for v in zip(*pts))
        x = np.array([pos[int(k)] for k in n]) + (j - (len(methods) - 1) / 2) * width
        ax.errorbar(x, y, yerr=np.nan_to_num(e), marker="o", ms=5, capsize=3, lw=1.4, label=method_label(m))
    ax.set_xticks(range(len(demos)))
    ax.set_xticklabels([str(n) for n in demos])
    ax.set_xlim(-0.5, len(demos) - 0.5)
    ax.set_xlabel("bimanual demonstrations per task")
    ax.set_ylabel("success rate (%), mean ± std over seeds")
    ax.set_ylim(-2, 102)
    ax.grid(axis="y", alpha=0.3)
    if methods:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, frameon=False)
    return fig


def plot_success_vs_demos(averages: Sequence[Mapping], path) -> Path:
    """:func:`success_vs_demos_figure` written as PNG to ``path``."""
    return _savefig(success_vs_demos_figure(averages), path)


def _step_hist(rows: Sequence[Mapping], method: str) -> Dict[int, int]:
    hist: Dict[int, int] = defaultdict(int)
    for r in rows:
        if r["method"] == method:
            for k, c in r["steps_histogram"].items():
                hist[int(k)] += int(c)
    return dict(hist)


def step_histograms_figure(rows: Sequence[Mapping]):
    """Denoising steps per action (pooled over tasks and demos).

    Methods whose actions all take the same number of steps (fixed-step methods) are not given a
    histogram of one bar: they are drawn as dashed vertical reference lines in every panel. Each
    method with a varying step count (Algorithms 1/2) gets a panel; all panels share both axes.
    Returns the matplotlib Figure."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    hists = {m: _step_hist(rows, m) for m in methods}
    fixed = [m for m in methods if len(hists[m]) == 1]
    varying = [m for m in methods if len(hists[m]) > 1]
    panels = varying or [None]
    fig, axes = _figure(3.2 * len(panels) + 0.4, 3.0, nrows=1, ncols=len(panels), sharex=True, sharey=True,
                        squeeze=False)
    axes = axes[0]
    colors = ["#1f77b4", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf"]
    all_steps = [k for h in hists.values() for k in h]
    for ax, m in zip(axes, panels):
        if m is not None:
            h = hists[m]
            ks = sorted(h)
            total = sum(h.values())
            ax.bar(ks, [h[k] / total for k in ks], width=0.8, color="#7f7f7f", alpha=0.85,
                   label=f"{method_label(m)} (mean {sum(k * c for k, c in h.items()) / total:.1f})")
            ax.set_title(method_label(m), fontsize=9)
        by_steps: Dict[int, List[str]] = defaultdict(list)   # methods with equal step counts share a line
        for f in fixed:
            by_steps[next(iter(hists[f]))].append(method_label(f))
        for i, (k, names) in enumerate(sorted(by_steps.items())):
            ax.axvline(k, color=colors[i % len(colors)], ls="--", lw=1.5, label=f"{', '.join(names)}: {k} steps")
        ax.set_xlabel("denoising steps per action")
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("fraction of actions")
    if all_steps:
        axes[0].set_xlim(min(0, min(all_steps) - 1), max(all_steps) + 2)
    axes[0].set_ylim(0, 1.05)
    handles, labels = [], []
    for ax in axes:
        for h, l in zip(*ax.get_legend_handles_labels()):
            if l not in labels:
                handles.append(h)
                labels.append(l)
    if handles:
        fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(3, len(labels)),
                   fontsize=8, frameon=False)
    return fig


def plot_step_histograms(rows: Sequence[Mapping], path) -> Path:
    """:func:`step_histograms_figure` written as PNG to ``path``."""
    return _savefig(step_histograms_figure(rows), path)


def replot(folder) -> List[Path]:
    """Redraw ``success_vs_demos.png`` and ``denoising_steps.png`` of a written report folder from
    its ``results.json`` (e.g. after a change of the figure style); returns the paths."""
    folder = Path(folder)
    src = folder / "results.json"
    try:
        summary = json.loads(src.read_text())
    except OSError as e:
        raise OSError(f"folder: cannot read {str(src)!r}: {e}") from e
    except json.JSONDecodeError as e:
        raise ValueError(f"folder: {str(src)!r} is not valid JSON: {e}") from e
    if not isinstance(summary, dict) or "rows" not in summary or "averages" not in summary:
        raise ValueError(f"folder: {str(src)!r} is not an energyaction report (expected 'rows' and 'averages')")
    return [plot_success_vs_demos(summary["averages"], folder / "success_vs_demos.png"),
            plot_step_histograms(summary["rows"], folder / "denoising_steps.png")]

