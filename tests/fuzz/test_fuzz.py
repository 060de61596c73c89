"""Fuzz tier driver: each hypothesis target of ``fuzz_targets.py`` in its own interpreter, so a
crash (segfault, abort) fails that target's test instead of the whole run. ``make test-fuzz``."""
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
TARGETS = ["test_samplers", "test_kinematics", "test_energy", "test_scene", "test_urdf_reader",
           "test_demo_reader", "test_checkpoint_reader"]


@pytest.mark.parametrize("target", TARGETS)
def test_fuzz_target_in_subprocess(target):
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                        f"fuzz_targets.py::{target}"], cwd=HERE, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stdout[-4000:]}\n{r.stderr[-3000:]}"
