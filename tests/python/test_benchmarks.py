"""benchmarks/_bench.py: which package the benchmarks import, and the quick mode's flag parsing.

(`make bench-quick`, part of `make test`, runs every benchmark once; these tests cover the set-up.)
"""
import os
import subprocess
import sys

import pytest

BENCH = os.path.join(os.path.dirname(__file__), "..", "..", "benchmarks")


def _run(code, **env):
    full = {k: v for k, v in os.environ.items() if k not in ("EA_BENCH_DEV", "BENCH_QUICK", "PYTHONPATH")}
    full.update(env)
    return subprocess.run([sys.executable, "-c", code], cwd=BENCH, env=full, capture_output=True, text=True,
                          timeout=60)


def test_dev_mode_without_core_names_the_path(tmp_path):
    r = _run("import _bench", EA_BENCH_DEV="1", ENERGYACTION_CORE_DIR=str(tmp_path))
    assert r.returncode != 0
    assert "OSError" in r.stderr and str(tmp_path) in r.stderr


def test_bad_flag_value_is_a_value_error():
    r = _run("import _bench", BENCH_QUICK="maybe")
    assert r.returncode != 0
    assert "ValueError" in r.stderr and "BENCH_QUICK" in r.stderr


@pytest.mark.parametrize("value,expected", [("1", True), ("0", False), ("", False), ("true", True)])
def test_quick_flag(value, expected):
    r = _run("import _bench; print(_bench.QUICK)", BENCH_QUICK=value)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(expected)


def test_default_mode_leaves_sys_path_alone():
    """Without EA_BENCH_DEV the source tree's python/ is not put on sys.path (the installed package
    is imported, which is what makes `make bench` work on a fresh checkout)."""
    r = _run("import sys, _bench, os; print(any(os.path.abspath(p) == os.path.abspath(os.path.join(_bench.REPO, "
             "'python')) for p in sys.path))")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False"
