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
