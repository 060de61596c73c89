"""Kinematics timings: us per FK, Jacobian and warm-started IK of the Panda TCP chain.

Baseline measured in the same run: pybullet (Bullet's own FK via getLinkState and its damped
least-squares calculateInverseKinematics) on the same URDF. Prints the ratio baseline / ours.
The C++-level figures (no Python call overhead) are printed by `test_kinematics` (BenchmarkPrint).
Run: python3 benchmarks/bench_kinematics.py (installed package; EA_BENCH_DEV=1 for the development tree and its
build/dev core; BENCH_QUICK=1 for a seconds-long smoke run, see benchmarks/_bench.py)
"""
import time

import numpy as np

import _bench  # noqa: F401  (selects the installed package or the development tree)
from energyaction import assets, kinematics as K


def per_call_us(fn, items, repeat=3):
    repeat = 1 if _bench.QUICK else repeat
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for it in items:
            fn(it)
        best = min(best, (time.perf_counter() - t0) / len(items))
    return best * 1e6


def main(n=2000):
    print(_bench.describe())
    n = 20 if _bench.QUICK else n
    rng = np.random.default_rng(0)
    chain = K.panda("left")
    core = chain._c  # the raw binding, without the Python wrapper's validation
    qs = [chain.clamp(K.HOME_Q + 0.4 * rng.standard_normal(7)) for _ in range(n)]
    targets = []
    for q in qs:  # warm start: targets ~1 cm and 0.6 deg from the start configuration
        t = chain.forward(q)
        t[:3, 3] += rng.normal(0, 0.006, 3)
        c, s = np.cos(0.01), np.sin(0.01)
        t[:3, :3] = t[:3, :3] @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        targets.append(t)
    pairs = list(zip(targets, qs))

    fk = per_call_us(chain.forward, qs)
    fk_core = per_call_us(core.forward, qs)
    jac = per_call_us(chain.jacobian, qs)
    opts = K._k.IkOptions()
    ik = per_call_us(lambda p: chain.ik(p[0], p[1]), pairs)
    ik_core = per_call_us(lambda p: core.ik(p[0], p[1], opts), pairs)
    results = [chain.ik(t, q) for t, q in pairs]
    conv = np.mean([r.converged for r in results])
    iters = np.mean([r.iterations for r in results])

    import pybullet as pb

    cid = pb.connect(pb.DIRECT)
    body = pb.loadURDF(assets.path("robots/panda.urdf"), [0, 0.37, 0], useFixedBase=True, physicsClientId=cid)
    tcp = 11  # panda_grasptarget

    def pb_fk(q):
        for j in range(7):
            pb.resetJointState(body, j, q[j], physicsClientId=cid)
        return pb.getLinkState(body, tcp, computeForwardKinematics=True, physicsClientId=cid)[4]

    def pb_ik(p):
        t, q = p
        for j in range(7):
            pb.resetJointState(body, j, q[j], physicsClientId=cid)
        quat = pb.getQuaternionFromEuler([0, 0, 0])
        from scipy.spatial.transform import Rotation

        quat = Rotation.from_matrix(t[:3, :3]).as_quat()
        return pb.calculateInverseKinematics(body, tcp, t[:3, 3], quat, maxNumIterations=200,
                                             residualThreshold=1e-5, physicsClientId=cid)

    pb_fk_us = per_call_us(pb_fk, qs[:500])
    pb_ik_us = per_call_us(pb_ik, pairs[:500])
    # pybullet's IK accuracy on the same targets (it reports no status)
    err = []
    for t, q in pairs[:200]:
        sol = pb_ik((t, q))[:7]
        err.append(np.linalg.norm(chain.forward(np.clip(sol, chain.lower_limits, chain.upper_limits))[:3, 3] - t[:3, 3]))
    pb.disconnect(cid)

    print(f"Panda TCP chain, {n} configurations near home (Python calls)")
    print(f"  FK            {fk:7.2f} us  (raw binding {fk_core:.2f} us)   pybullet {pb_fk_us:7.2f} us  ratio {pb_fk_us / fk:5.1f}x")
    print(f"  Jacobian      {jac:7.2f} us")
    print(f"  IK warm start {ik:7.2f} us  (raw binding {ik_core:.2f} us)   pybullet {pb_ik_us:7.2f} us  ratio {pb_ik_us / ik:5.1f}x")
    print(f"  ours: {100 * conv:.1f}% converged to 1e-5 m / 1e-4 rad, {iters:.1f} iterations on average; "
          f"pybullet: median position error {np.median(err):.1e} m, {100 * np.mean(np.array(err) < 1e-4):.0f}% within 1e-4 m")


if __name__ == "__main__":
    main()
