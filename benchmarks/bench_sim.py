"""Physics throughput of the dual-Panda scene: energyaction.sim vs pybullet (DIRECT), same run.

Scene: table (top at z = 0), two Pandas (scenes/robots/panda.urdf) at y = +-0.37 under joint position
control, five free objects resting on the table (2 cubes, a cylinder, a sphere, a flat box). Both
engines get the same URDF and the same settings: dt = 1/240 s, 50 solver iterations, contact ERP 0.08,
joint ERP 0.2, friction ERP 0.2, residual threshold 1e-7, URDF inertias, implicit cylinders, finger
contact parameters (friction 1, spinning 0.1, stiffness 3e4, damping 1e3, anchor), object friction
0.5 and rolling friction 1e-3, finger gear (ratio -1), position gains 0.3 (arm) / 0.2 (fingers), no
self-collision.

Two workloads, each timed over ``--steps`` steps after a warm-up, best of ``--repeats`` interleaved
runs, timed in CPU time of the benchmark thread (the machine is shared):
  hold   arms hold the home pose, objects at rest;
  move   both arms follow a joint-space sinusoid (targets updated every step).
Prints steps/s for both engines and the ratio (goal >= 1.0x). energyaction simulates links on fixed
joints as part of their parent body (identical dynamics); pybullet does so only with
URDF_MERGE_FIXED_LINKS (``--pybullet-merge-fixed-links``).

Cameras: the six standard cameras (RGB + depth + segmentation) of the same scene at 128x128 and
256x256, as sets/s (wall) and CPU ms per set (all threads, llvmpipe's included), against pybullet's
getCameraImage (TinyRenderer, same views) measured in the same run. Goal: >= 30 sets/s at 128x128.

    python benchmarks/bench_sim.py [--steps 2000] [--repeats 3]
"""
from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

import _bench  # noqa: E402  (selects the installed package or the development tree)
from energyaction import assets, render, sim  # noqa: E402

DT = 1.0 / 240.0
HOME = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
BASES = {"left": (0.0, 0.37, 0.0), "right": (0.0, -0.37, 0.0)}
OBJECTS = [  # kind, dims, position, mass
    ("box", (0.05, 0.05, 0.05), (0.45, 0.30, 0.025), 0.1),
    ("box", (0.05, 0.05, 0.05), (0.55, -0.30, 0.025), 0.1),
    ("cylinder", (0.03, 0.10), (0.60, 0.05, 0.05), 0.2),
    ("sphere", (0.03,), (0.40, -0.05, 0.03), 0.1),
    ("box", (0.20, 0.10, 0.02), (0.70, -0.10, 0.01), 0.3),
]
TABLE_SIZE = (1.4, 1.8, 0.05)
TABLE_CENTER = (0.4, 0.0, -0.025)
ARM_GAIN, FINGER_GAIN = 0.3, 0.2
ARM_FORCES = [87, 87, 87, 87, 12, 12, 12]
FINGER_FORCE = 40.0


def arm_targets(t: float, side: int) -> np.ndarray:
    """Joint targets of the 'move' workload at time t (s)."""
    q = HOME.copy()
    q[0] += 0.4 * math.sin(1.5 * t + side)
    q[1] += 0.3 * math.sin(1.1 * t)
    q[3] += 0.3 * math.sin(0.9 * t + 0.5 * side)
    q[5] += 0.3 * math.sin(1.3 * t)
    return q


# ------------------------------------------------------------------ energyaction
def build_ours():
    d = sim.DualPandaScene()
    s = d.scene
    for kind, dims, pos, mass in OBJECTS:
        if kind == "box":
            s.add_box(dims, pos, mass=mass)
        elif kind == "cylinder":
            s.add_cylinder(dims[0], dims[1], pos, mass=mass)
        else:
            s.add_sphere(dims[0], pos, mass=mass)
    d.step(240)
    return d


def clock() -> float:
    """CPU time of this thread (s): robust against other processes competing for the cores."""
    return time.thread_time()


def run_ours(d, steps: int, move: bool) -> float:
    arms = [d.arm("left"), d.arm("right")]
    t0 = clock()
    if move:
        t = d.scene.time
        for _ in range(steps):
            t += DT
            for side, a in enumerate(arms):
                a.set_joint_targets(arm_targets(t, side))
            d.step()
    else:
        d.step(steps)
    return steps / (clock() - t0)


# ------------------------------------------------------------------ pybullet
def build_pybullet(merge_fixed_links: bool = False):
    import pybullet as p

    cid = p.connect(p.DIRECT)
    p.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=50, erp=0.2, contactERP=0.08,
                                frictionERP=0.2, solverResidualThreshold=1e-7, physicsClientId=cid)
    p.setGravity(0, 0, -9.81, physicsClientId=cid)
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.5 * x for x in TABLE_SIZE], physicsClientId=cid)
    p.createMultiBody(0, col, basePosition=TABLE_CENTER, physicsClientId=cid)
    urdf = assets.path("robots/panda.urdf")
    flags = p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_IMPLICIT_CYLINDER
    if merge_fixed_links:
        flags |= p.URDF_MERGE_FIXED_LINKS
    robots = []
    for name in ("left", "right"):
        r = p.loadURDF(urdf, BASES[name], useFixedBase=True, flags=flags, physicsClientId=cid)
        names = {p.getJointInfo(r, j, physicsClientId=cid)[1].decode(): j for j in range(p.getNumJoints(r, physicsClientId=cid))}
        arm = [names[f"panda_joint{i}"] for i in range(1, 8)]
        fingers = [names["panda_finger_joint1"], names["panda_finger_joint2"]]
        for j, q in zip(arm, HOME):
            p.resetJointState(r, j, q, physicsClientId=cid)
        for j in fingers:
            p.resetJointState(r, j, 0.04, physicsClientId=cid)
            p.changeDynamics(r, j, lateralFriction=1.0, spinningFriction=0.1, contactStiffness=3e4,
                             contactDamping=1e3, frictionAnchor=True, physicsClientId=cid)
        c = p.createConstraint(r, fingers[0], r, fingers[1], p.JOINT_GEAR, [0, 1, 0], [0, 0, 0], [0, 0, 0],
                               physicsClientId=cid)
        p.changeConstraint(c, gearRatio=-1, erp=0.2, maxForce=10 * FINGER_FORCE, physicsClientId=cid)
        p.setJointMotorControlArray(r, fingers, p.POSITION_CONTROL, targetPositions=[0.04, 0.04],
                                    forces=[FINGER_FORCE] * 2, positionGains=[FINGER_GAIN] * 2,
                                    physicsClientId=cid)
        p.setJointMotorControlArray(r, arm, p.POSITION_CONTROL, targetPositions=list(HOME), forces=ARM_FORCES,
                                    positionGains=[ARM_GAIN] * 7, physicsClientId=cid)
        robots.append((r, arm))
    for kind, dims, pos, mass in OBJECTS:
        if kind == "box":
            shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.5 * x for x in dims], physicsClientId=cid)
        elif kind == "cylinder":
            shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=dims[0], height=dims[1], physicsClientId=cid)
        else:
            shape = p.createCollisionShape(p.GEOM_SPHERE, radius=dims[0], physicsClientId=cid)
        body = p.createMultiBody(mass, shape, basePosition=pos, physicsClientId=cid)
        p.changeDynamics(body, -1, lateralFriction=0.5, rollingFriction=1e-3, physicsClientId=cid)
    for _ in range(240):
        p.stepSimulation(physicsClientId=cid)
    return p, cid, robots


def run_pybullet(ctx, steps: int, move: bool) -> float:
    p, cid, robots = ctx
    t = 0.0
    t0 = clock()
    if move:
        for _ in range(steps):
            t += DT
            for side, (r, arm) in enumerate(robots):
                p.setJointMotorControlArray(r, arm, p.POSITION_CONTROL, targetPositions=list(arm_targets(t, side)),
                                            forces=ARM_FORCES, positionGains=[ARM_GAIN] * 7, physicsClientId=cid)
            p.stepSimulation(physicsClientId=cid)
    else:
        for _ in range(steps):
            p.stepSimulation(physicsClientId=cid)
    return steps / (clock() - t0)


# ------------------------------------------------------------------ cameras
def camera_rates(d, pyb, seconds: float) -> None:
    """Six-camera render rates of energyaction (EGL) and pybullet's TinyRenderer, same views."""
    reason = render.egl_unavailable_reason()
    if reason is not None:
        print(f"cameras: skipped ({reason})")
        return
    p, cid = pyb[0], pyb[1]
    names = list(render.STANDARD_CAMERAS)
    for size in (128, 256):
        d.render(names, size, size)  # warm-up (shader variants, framebuffer, meshes)
        n, t0, c0 = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - t0 < seconds:
            d.render(names, size, size)
            n += 1
        ours = n / (time.perf_counter() - t0)
        cpu_ms = 1e3 * (time.process_time() - c0) / n
        views = []
        for cam in d.scene.cameras(names, size, size):
            k = cam.intrinsics
            # pybullet's view matrix: OpenGL camera (y up, looking down -z) = OpenCV frame with y, z flipped.
            view = np.linalg.inv(cam.world_from_camera @ np.diag([1.0, -1.0, -1.0, 1.0]))
            proj = p.computeProjectionMatrixFOV(k.fov_y_deg, k.width / k.height, k.near, k.far)
            views.append((view.T.reshape(-1).tolist(), proj))
        m, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < min(seconds, 1.0) or m == 0:
            for view, proj in views:
                p.getCameraImage(size, size, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
            m += 1
        base = m / (time.perf_counter() - t0)
        print(f"  cameras 6x {size}x{size} rgb+depth+seg: energyaction {ours:6.1f} sets/s (CPU {cpu_ms:.1f} ms/set)   "
              f"pybullet TinyRenderer {base:6.2f} sets/s   ratio {ours / base:.1f}x")
    info = render.shared_renderer().info
    print(f"  renderer: {info['gl_renderer']} via EGL {info['platform']}; load average {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} CPUs (goal >= 30 sets/s at 128x128)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--pybullet-merge-fixed-links", action="store_true",
                    help="load the Pandas into pybullet with URDF_MERGE_FIXED_LINKS (energyaction merges "
                         "fixed-joint links by default; pybullet does not)")
    ap.add_argument("--camera-seconds", type=float, default=2.0, help="timing per camera resolution (0 = skip)")
    args = ap.parse_args()
    print(_bench.describe())
    if _bench.QUICK:
        args.steps, args.repeats, args.camera_seconds = 20, 1, min(args.camera_seconds, 0.05)
    ours, pyb = build_ours(), build_pybullet(args.pybullet_merge_fixed_links)
    print(f"dual-Panda scene, table + 5 objects, dt = 1/240 s, 50 iterations, {args.steps} steps, best of {args.repeats}")
    ratios = []
    for move in (False, True):
        rates_ours, rates_pyb = [], []
        for _ in range(args.repeats):  # interleaved, so both see the same machine load
            rates_ours.append(run_ours(ours, args.steps, move))
            rates_pyb.append(run_pybullet(pyb, args.steps, move))
        r_ours, r_pyb = max(rates_ours), max(rates_pyb)
        ratios.append(r_ours / r_pyb)
        name = "move" if move else "hold"
        print(f"  {name}: energyaction {r_ours:8.0f} steps/s   pybullet DIRECT {r_pyb:8.0f} steps/s   "
              f"ratio {r_ours / r_pyb:.2f}x")
    print(f"physics ratio (min over workloads): {min(ratios):.2f}x (goal >= 1.0x)")
    if args.camera_seconds > 0:
        camera_rates(ours, pyb, args.camera_seconds)
    pyb[0].disconnect(physicsClientId=pyb[1])


if __name__ == "__main__":
    main()
