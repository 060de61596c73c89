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

SCRIPT = Path(__file__).parent / "scripts" / "repro_episode.py"


#: Per process. One episode takes 2-3 s on an idle 2-core machine; the limit only catches a hang
#: (CI machines can be shared: builds beside the tests made one run exceed 300 s).
TIMEOUT_S = 1200


def _run(pad: int, hash_seed: int) -> str:
    env = {**os.environ, "PYTHONHASHSEED": str(hash_seed)}
    out = subprocess.run([sys.executable, str(SCRIPT), str(pad)], env=env, capture_output=True, text=True,
                         timeout=TIMEOUT_S)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.strip().splitlines()[-1]


@pytest.mark.slow
def test_episode_is_bit_identical_across_fresh_processes():
    results = [_run(pad, seed) for pad, seed in ((0, 0), (24, 1), (40, 2), (56, 3), (72, 4), (88, 5))]
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        results.append(_run(104, 6))   # the machine loaded by another process
    finally:
        burner.kill()
        burner.wait()
    assert len(set(results)) == 1, results
