"""Evaluation is bit-reproducible across fresh interpreters (hardening issue, item 8).

The same episode (guided composed policy, real Bullet task) runs in several fresh processes with
different PYTHONHASHSEEDs, different C-heap layouts and one with the other core busy; the
internal actions, the outcome and the final state must be bit-identical. Before the workspaces
were aligned, Eigen's vectorised reductions summed in an order that depended on malloc's
alignment, and about a quarter of the processes produced actions that differed at 1e-8."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).parent / "scripts"
SCRIPT = SCRIPTS / "repro_episode.py"
sys.path.insert(0, str(SCRIPTS))
from hang_watchdog import dump_stacks, summary  # noqa: E402

#: Per process. One episode takes 2-3 s on an idle 2-core machine and about 25 s with builds beside
#: it; the limit catches a hang, whose native stacks the failure then shows.
TIMEOUT_S = 240


def _normal_scheduling():
    """In the child: the default time-sharing policy on every CPU, whatever the test process has
    (a real-time busy loop would starve the episode beside it for good)."""
    if hasattr(os, "sched_setscheduler"):
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        os.sched_setaffinity(0, range(os.cpu_count() or 1))


def _run(pad: int, hash_seed: int) -> str:
    env = {**os.environ, "PYTHONHASHSEED": str(hash_seed)}
    proc = subprocess.Popen([sys.executable, str(SCRIPT), str(pad)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_normal_scheduling)
    try:
        stdout, stderr = proc.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        stacks = dump_stacks(proc.pid)
        proc.kill()
        proc.communicate()
        pytest.fail(f"episode process (pad {pad}) still running after {TIMEOUT_S} s; its threads:\n"
                    + "\n".join(summary(stacks, frames=12)) + "\n" + stacks[-6000:])
    assert proc.returncode == 0, stderr[-2000:]
    return stdout.strip().splitlines()[-1]


@pytest.mark.slow
def test_episode_is_bit_identical_across_fresh_processes():
    results = [_run(pad, seed) for pad, seed in ((0, 0), (24, 1), (40, 2), (56, 3), (72, 4), (88, 5))]
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"], preexec_fn=_normal_scheduling)
    try:
        results.append(_run(104, 6))   # the machine loaded by another process
    finally:
        burner.kill()
        burner.wait()
    assert len(set(results)) == 1, results
