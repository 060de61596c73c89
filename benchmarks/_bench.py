"""Shared set-up of the benchmarks: which energyaction they import, and the quick mode.

Import this module before ``energyaction`` (``import _bench`` works because Python puts the script's
directory, benchmarks/, first on sys.path).

- Default: the installed package (``make install`` / ``pip install .``); the source tree is *not* put
  on sys.path, so a fresh checkout after ``make install`` just works.
- ``EA_BENCH_DEV=1``: the development tree: ``<repo>/python`` goes first on sys.path and the compiled
  core comes from ``ENERGYACTION_CORE_DIR`` (default ``<repo>/build/dev/core``, the path of the
  development build in README.md); a missing core raises OSError naming the path.
- ``BENCH_QUICK=1``: every benchmark runs each measurement once with tiny sizes (seconds, not
  minutes), so ``make test`` can run them all and they cannot rot; figures are then meaningless.
"""
from __future__ import annotations

import glob
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _flag(name: str) -> bool:
    value = os.environ.get(name, "").strip().lower()
    if value in ("", "0", "false", "no", "off"):
        return False
    if value in ("1", "true", "yes", "on"):
        return True
    raise ValueError(f"{name}: expected 0/1 (or true/false), got {os.environ[name]!r}")


DEV = _flag("EA_BENCH_DEV")
QUICK = _flag("BENCH_QUICK")


def _use_dev_tree() -> None:
    core_dir = os.environ.get("ENERGYACTION_CORE_DIR") or os.path.join(REPO, "build", "dev", "core")
    if not glob.glob(os.path.join(core_dir, "_core*.so")):
        raise OSError(f"EA_BENCH_DEV=1: no compiled core (_core*.so) in {core_dir}; build it with "
                      f"'cmake -S . -B build/dev -G Ninja -DEA_BUILD_PYTHON=ON && cmake --build build/dev' "
                      f"or set ENERGYACTION_CORE_DIR")
    os.environ["ENERGYACTION_CORE_DIR"] = os.path.abspath(core_dir)
    sys.path.insert(0, os.path.join(REPO, "python"))
    # Worker processes that do not inherit sys.path (Ray's) find the tree through PYTHONPATH.
    os.environ["PYTHONPATH"] = os.pathsep.join([os.path.join(REPO, "python")]
                                               + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])


if DEV:
    _use_dev_tree()


def describe() -> str:
    """One line naming the package that was imported (print it at the start of a benchmark)."""
    import energyaction

    where = os.path.dirname(os.path.abspath(energyaction.__file__))
    mode = "development tree" if DEV else "installed package"
    return (f"energyaction {getattr(energyaction, '__version__', '?')} ({mode}: {where})"
            + ("; BENCH_QUICK=1: figures are not meaningful" if QUICK else ""))
