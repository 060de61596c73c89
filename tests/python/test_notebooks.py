"""Every notebook in notebooks/ runs top to bottom (nbclient, a fresh python3 kernel each).

Each one must stay under 3 minutes on the 2-core reference machine (cell timeout below); they write
only to temporary folders."""
import os
import time
from pathlib import Path

import pytest

from energyaction import render

NOTEBOOKS = sorted((Path(__file__).resolve().parents[2] / "notebooks").glob("*.ipynb"))
#: Seconds per notebook on the reference machine (the issue's budget: 3 minutes each).
BUDGET_S = 180


def test_the_four_notebooks_exist():
    assert [p.stem for p in NOTEBOOKS] == ["01_scene_and_cameras", "02_swap_arm_policies", "03_energy_landscapes",
                                           "04_results"]


@pytest.mark.slow
@pytest.mark.skipif(render.egl_unavailable_reason() is not None, reason="no EGL context")
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(str(path), as_version=4)
    env_before = dict(os.environ)
    os.environ.setdefault("MPLBACKEND", "Agg")
    os.environ["TMPDIR"] = str(tmp_path)            # the notebooks' tempfile folders land here
    try:
        t0 = time.perf_counter()
        nbclient.NotebookClient(nb, timeout=BUDGET_S, kernel_name="python3",
                                resources={"metadata": {"path": str(path.parent)}}).execute()
        elapsed = time.perf_counter() - t0
    finally:
        os.environ.clear()
        os.environ.update(env_before)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    assert elapsed < BUDGET_S, f"{path.name}: {elapsed:.0f} s"
    print(f"{path.name}: {elapsed:.1f} s")
