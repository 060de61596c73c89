import contextlib
import faulthandler
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

#: A test running longer than this (seconds) is a hang: the watchdog prints every thread's Python and
#: native stacks and ends the run (scripts/hang_watchdog.py). The slowest test takes about 3 min on a
#: loaded 2-core machine. EA_TEST_HANG_S=0 turns the watchdog off (e.g. under a debugger).
HANG_S = float(os.environ.get("EA_TEST_HANG_S", "900"))

_watchdog = {}


def pytest_configure(config):
    if HANG_S <= 0 or sys.platform != "linux" or hasattr(config, "workerinput"):
        return
    capman = config.pluginmanager.getplugin("capturemanager")
    with capman.global_and_fixture_disabled() if capman else contextlib.nullcontext():
        # The real stderr (not pytest's capture file): the Python tracebacks and the report go there.
        _watchdog["stderr"] = os.fdopen(os.dup(2), "w")
    faulthandler.register(signal.SIGUSR1, file=_watchdog["stderr"], all_threads=True)
    fd, path = tempfile.mkstemp(prefix="ea-heartbeat-")
    os.close(fd)
    script = Path(__file__).parent / "scripts" / "hang_watchdog.py"
    _watchdog["heartbeat"] = Path(path)
    _watchdog["process"] = subprocess.Popen([sys.executable, str(script), str(os.getpid()), path, str(HANG_S)],
                                            stdin=subprocess.DEVNULL, stdout=_watchdog["stderr"],
                                            stderr=_watchdog["stderr"])


def _scheduling():
    """(policy, affinity) of this process, or None where the OS has no such calls."""
    if not hasattr(os, "sched_getscheduler"):
        return None
    return os.sched_getscheduler(0), frozenset(os.sched_getaffinity(0))


#: This process's scheduling at start-up: a test (or a library it loads) that changes it is reported
#: and the change undone. A library that made the test process SCHED_FIFO (priority 99, as root)
#: made every later child real-time too, and a real-time busy loop then starved the child beside it
#: for good: test_reproducibility's "hang" of earlier stops (the episode process runnable, 0 s CPU).
_START_SCHEDULING = _scheduling()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    yield
    now = _scheduling()
    if now is None or now == _START_SCHEDULING:
        return
    policy, cpus = _START_SCHEDULING
    os.sched_setscheduler(0, policy, os.sched_param(0))
    os.sched_setaffinity(0, cpus)
    item.warn(pytest.PytestWarning(f"{item.nodeid} changed this process's scheduling (policy {now[0]}, "
                                   f"CPUs {sorted(now[1])}); reset to policy {policy}, CPUs {sorted(cpus)}"))


def pytest_runtest_logstart(nodeid, location):
    heartbeat = _watchdog.get("heartbeat")
    if heartbeat is not None:
        tmp = heartbeat.with_suffix(".tmp")
        tmp.write_text(f"{time.time()} {nodeid}")
        os.replace(tmp, heartbeat)


def pytest_unconfigure(config):
    process = _watchdog.pop("process", None)
    if process is not None:
        process.kill()
        process.wait()
    heartbeat = _watchdog.pop("heartbeat", None)
    if heartbeat is not None:
        heartbeat.unlink(missing_ok=True)
    stderr = _watchdog.pop("stderr", None)
    if stderr is not None:
        faulthandler.unregister(signal.SIGUSR1)
        stderr.close()


@pytest.fixture
def rng():
    """Seeded NumPy generator: every test is deterministic."""
    return np.random.default_rng(12345)
