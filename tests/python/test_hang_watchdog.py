"""The hang watchdog (conftest.py + scripts/hang_watchdog.py) turns a hung test into a failure
that names the test and shows every thread's Python and native stacks, and stops the run."""
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

SCRIPTS = Path(__file__).parent / "scripts"
sys.path.insert(0, str(SCRIPTS))
from hang_watchdog import descendants, summary  # noqa: E402


def test_hung_test_is_reported_and_the_run_stopped(tmp_path):
    (tmp_path / "conftest.py").write_text(
        "import runpy\nglobals().update({k: v for k, v in runpy.run_path("
        f"{str(Path(__file__).parent / 'conftest.py')!r}).items() if not k.startswith('__')}})\n")
    (tmp_path / "test_hangs.py").write_text(textwrap.dedent("""
        import subprocess, sys, time
        def test_fine():
            pass
        def test_stuck_in_a_child():
            subprocess.run([sys.executable, "-c", "import time; time.sleep(600)"])
        def test_never_reached():
            pass
    """))
    env = {**os.environ, "EA_TEST_HANG_S": "4"}
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", str(tmp_path),
                        "-c", os.devnull, str(tmp_path)], env=env, capture_output=True, text=True, timeout=300,
                       cwd=tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode != 0, out
    assert "HANG WATCHDOG: test 'test_hangs.py::test_stuck_in_a_child' has run" in out, out
    assert re.search(r"test_hangs.py\", line \d+ in test_stuck_in_a_child", out), out  # Python traceback
    assert "killed the test run" in out and "passed" not in out.split("killed the test run")[-1], out
    assert "time.sleep(600)" in out, out                                           # the child is listed
    if not any(m in out for m in ("no gdb on PATH", "gdb could not attach", "gdb did not finish")):
        assert "Thread 1:" in out and "clock_nanosleep" in out, out                # its native stack


def test_summary_and_descendants():
    stacks = ("Thread 2 (Thread 0x7f (LWP 5) \"python\"):\n"
              "#0  __futex_wait (private=0) at x.c:1\n"
              "#1  0x00007f in ea::HelperThread::join() () from _core.so\n"
              "#2  0x00007f in ea::compose::ComposedField::evaluate (this=0x1) at y.cpp:2\n\n"
              "Thread 1 (Thread 0x7e (LWP 4) \"python\"):\n"
              "#0  0x00007e in poll () from libc.so\n")
    assert summary(stacks) == ["Thread 2: __futex_wait < ea::HelperThread::join() < ea::compose::ComposedField::evaluate",
                               "Thread 1: poll"]
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        assert child.pid in descendants(os.getpid())
    finally:
        child.kill()
        child.wait()
