"""energyaction.cli / demo_analytic: the analytic composition demo and the command line."""
import os
import subprocess
import sys

import numpy as np
import pytest

from energyaction import cli, demo_analytic


def test_demo_matches_closed_form_and_writes_png(tmp_path, capsys):
    stats = demo_analytic.run(num_samples=20000, flow_steps=100, ddim_steps=100, seed=3, out_dir=str(tmp_path))
    out = capsys.readouterr().out
    assert "closed-form product mean" in out and "wrote" in out
    assert len(stats) == 4
    for name, st in stats.items():
        # 5 standard errors of the mean (0.027) + discretisation; covariance bias at 100 steps <= 0.025.
        assert st["mean_error"] < 0.035, name
        assert st["cov_error"] < 0.05, name
        assert abs(st["corr_L2_R2"] - 0.35 / np.sqrt(0.5 * 0.6)) < 0.03, name
    png = tmp_path / "composition.png"
    assert png.stat().st_size > 10_000
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".composition-")]  # no temp files left


def test_cli_demo_and_help(tmp_path, capsys):
    assert cli.main(["demo-analytic", "--samples", "500", "--flow-steps", "10", "--ddim-steps", "10", "--no-plot",
                     "--out", str(tmp_path)]) == 0
    assert "flow Euler (flow + diffusion)" in capsys.readouterr().out
    assert not (tmp_path / "composition.png").exists()
    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    assert info.value.code == 0
    assert "demo" in capsys.readouterr().out
    with pytest.raises(SystemExit) as info:
        cli.main(["demo-analytic", "--samples", "0"])
    assert info.value.code == 2
    assert cli.main(["demo-analytic", "--ddim-steps", "5000", "--no-plot", "--samples", "10"]) == 2
    assert "num_steps" in capsys.readouterr().err


def test_module_entry_point():
    r = subprocess.run([sys.executable, "-m", "energyaction.cli", "--help"], capture_output=True, text=True,
                       env=os.environ.copy(), timeout=120)
    assert r.returncode == 0 and "demo" in r.stdout
