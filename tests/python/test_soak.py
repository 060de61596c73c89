"""Soak test (issue 11, slow tier): ``SOAK_KEYPOSES`` random bimanual keyposes (default 2,000: about
105 s on the 2-core reference VM at load 4, within the 2-minute slow-tier budget; the issue's 10,000
take ~5x longer: ``SOAK_KEYPOSES=10000``) --
reachable, unreachable (far outside the workspace) and colliding (both arms at one point, or into
the table) -- through the keypose executor of one dual-arm scene, in batches of 50
(stop_on_failure off, short motions). No crash (subprocess), no NaN in any joint state or report,
every status one of the documented values."""
import os
import subprocess
import sys
import textwrap

import pytest

STATUSES = {"reached", "ik_failed", "timeout", "blocked", "not_run"}


@pytest.mark.slow
def test_random_keyposes_soak():
    n = int(os.environ.get("SOAK_KEYPOSES", "2000"))
    code = textwrap.dedent(f"""
        import time
        import numpy as np
        from energyaction import sim
        rng = np.random.default_rng(11)
        scene = sim.DualPandaScene()
        home = np.concatenate([scene.left.keypose(), scene.right.keypose()])
        start = scene.snapshot()
        options = dict(stop_on_failure=False, velocity_scale=1.0, min_segment_time=0.02, settle_timeout=0.05,
                       gripper_timeout=0.05, ik_max_iterations=40, ik_num_restarts=0)
        statuses, total, t0 = set(), 0, time.perf_counter()

        def quaternions(k):
            q = rng.standard_normal((k, 4))
            return q / np.linalg.norm(q, axis=1, keepdims=True)

        while total < {n}:
            k = min(50, {n} - total)
            kind = rng.integers(0, 3, k)        # 0 reachable, 1 unreachable, 2 colliding
            rows = np.tile(home, (k, 1))
            for arm in (0, 1):
                p = rows[:, 8 * arm:8 * arm + 3] + rng.uniform(-0.15, 0.15, (k, 3))
                p[kind == 1] = rng.uniform(-3, 3, (int((kind == 1).sum()), 3))
                p[kind == 2] = [0.45, 0.0, rng.uniform(-0.05, 0.1)]   # both arms into one spot / the table
                rows[:, 8 * arm:8 * arm + 3] = p
                rows[:, 8 * arm + 3:8 * arm + 7] = quaternions(k)
                rows[:, 8 * arm + 7] = rng.integers(0, 2, k)
            report = scene.execute_keyposes(rows, **options)
            assert len(report.segments) == k
            for seg in report.segments:
                for a in (seg.left, seg.right):
                    statuses.add(a.status)
                    assert np.isfinite(a.position_error) and np.isfinite(a.orientation_error)
                assert np.isfinite(seg.duration)
            statuses.update(report.status)
            for arm in (scene.left, scene.right):
                assert np.all(np.isfinite(arm.joint_positions())) and np.all(np.isfinite(arm.keypose()))
            assert np.isfinite(report.duration)
            total += k
            if total % 250 == 0:
                scene.restore(start)            # untangle the arms now and then
        print("STATUSES", sorted(statuses))
        print("KEYPOSES", total, "SECONDS", round(time.perf_counter() - t0, 1))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    seen = set(eval(r.stdout.split("STATUSES", 1)[1].splitlines()[0]))
    assert seen <= STATUSES, seen - STATUSES
    assert "reached" in seen and "ik_failed" in seen
