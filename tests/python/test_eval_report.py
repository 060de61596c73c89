"""Result aggregation: mean ± std over seeds, pooled steps, well-formed table/CSV/JSON/PNG."""
import json

import numpy as np
import pytest

from energyaction.eval.report import average_over_tasks, summarize, write_report


def _records():
    recs = []
    for seed, (a, b) in enumerate([(20, 10), (10, 5)]):
        recs.append({"method": "full", "task": "t1", "demos": 20, "seed": seed, "episodes": 25, "successes": a,
                     "collisions": 1, "steps": [5, 5, 5], "ms_per_action": [1.0, 2.0, 3.0]})
        recs.append({"method": "full", "task": "t2", "demos": 20, "seed": seed, "episodes": 25, "successes": b,
                     "collisions": 0, "steps": [1, 2], "ms_per_action": [0.5, 0.5]})
        recs.append({"method": "joint", "task": "t1", "demos": 20, "seed": seed, "episodes": 25, "successes": 0,
                     "collisions": 5, "steps": [5], "ms_per_action": [1.0]})
    return recs


def test_summary_statistics():
    rows = summarize(_records())
    full_t1 = next(r for r in rows if r["method"] == "full" and r["task"] == "t1")
    assert full_t1["success_mean"] == pytest.approx(60.0)  # (80 + 40) / 2
    assert full_t1["success_std"] == pytest.approx(20.0)
    assert full_t1["collision_mean"] == pytest.approx(4.0)
    assert full_t1["steps_histogram"] == {5: 6}
    assert full_t1["ms_per_action"] == pytest.approx(2.0)
    avg = average_over_tasks(rows, _records())
    full = next(a for a in avg if a["method"] == "full")
    # per seed: mean(80, 40) = 60 and mean(40, 20) = 30 -> 45 ± 15
    assert full["success_mean"] == pytest.approx(45.0) and full["success_std"] == pytest.approx(15.0)
    assert [r["method"] for r in rows][0] == "joint"  # table order: baselines first


def test_write_report(tmp_path):
    s = write_report(_records(), tmp_path, meta={"note": "x"})
    for name in ("results.json", "table.md", "table.csv", "success_vs_demos.png", "denoising_steps.png"):
        assert (tmp_path / name).stat().st_size > 0
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["meta"] == {"note": "x"} and len(data["records"]) == 6
    md = (tmp_path / "table.md").read_text()
    assert "| EnergyAction (fixed steps) | 60.0 ± 20.0 | 30.0 ± 10.0 | 45.0 ± 15.0 |" in md
    assert (tmp_path / "success_vs_demos.png").read_bytes()[:4] == b"\x89PNG"
    assert s["markdown"] == md
