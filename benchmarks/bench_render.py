"""Camera render rate: six standard cameras (RGB + depth + segmentation) of a ~60-primitive scene.

Prints sets/s (one set = all six cameras) at 128x128 and 256x256 for energyaction.render and, as
the baseline measured in the same run, pybullet's getCameraImage (DIRECT mode, TinyRenderer) on the
same primitives and cameras; ratio = energyaction / pybullet. Goal: >= 30 sets/s at 128x128.

    python3 benchmarks/bench_render.py   (installed package; EA_BENCH_DEV=1: the development tree and
    its build/dev core; BENCH_QUICK=1: a seconds-long smoke run, see benchmarks/_bench.py)
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

import _bench  # noqa: F401  (selects the installed package or the development tree)
from energyaction import render


def synthetic_scene(count: int, seed: int = 0):
    """Table slab + `count` random primitives on it, as (kind, size, pose 4x4, rgba) tuples."""
    rng = np.random.default_rng(seed)
    scene = [("box", np.array([1.4, 1.4, 0.04]), _pose([0.45, 0.0, -0.02], 0.0), [0.55, 0.45, 0.35, 1.0])]
    kinds = ["box", "sphere", "cylinder", "capsule"]
    for i in range(count):
        kind = kinds[i % 4]
        r = rng.uniform(0.015, 0.04)
        size = {"box": rng.uniform(0.02, 0.08, 3), "sphere": np.array([r, 0, 0]),
                "cylinder": np.array([r, rng.uniform(0.03, 0.12), 0]),
                "capsule": np.array([r, rng.uniform(0.02, 0.08), 0])}[kind]
        centre = [rng.uniform(0.25, 0.75), rng.uniform(-0.5, 0.5), rng.uniform(0.02, 0.3)]
        scene.append((kind, size, _pose(centre, rng.uniform(-np.pi, np.pi)), [*rng.uniform(0.1, 1.0, 3), 1.0]))
    return scene


def _pose(t, yaw):
    m = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    m[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    m[:3, 3] = t
    return m


def hand_frames():
    down = np.diag([1.0, -1.0, -1.0])  # hand z pointing down at the table
    frames = {}
    for name, y in (("panda_left/panda_hand", 0.25), ("panda_right/panda_hand", -0.25)):
        m = np.eye(4)
        m[:3, :3] = down
        m[:3, 3] = [0.5, y, 0.45]
        frames[name] = m
    return frames


def energyaction_rate(scene, size: int, seconds: float):
    kinds = {"box": render.ShapeType.Box, "sphere": render.ShapeType.Sphere,
             "cylinder": render.ShapeType.Cylinder, "capsule": render.ShapeType.Capsule}
    instances = [render.VisualInstance(kinds[k], s, p, rgba, i) for i, (k, s, p, rgba) in enumerate(scene)]
    renderer = render.Renderer()
    rig = render.standard_camera_rig(size, size)
    cameras = rig.cameras(list(render.STANDARD_CAMERAS), hand_frames())
    renderer.render(instances, cameras)  # warm-up: shader variants, framebuffer, meshes
    n, start, cpu = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds:
        images = renderer.render(instances, cameras)
        n += 1
    rate = n / (time.perf_counter() - start)
    cpu_ms = 1e3 * (time.process_time() - cpu) / n  # all threads of the process (llvmpipe's included)
    clouds = [render.point_cloud_from_images(im) for im in images]
    start = time.perf_counter()
    render.fuse_point_clouds(clouds, [-0.2, -0.7, -0.01], [1.2, 0.7, 0.8], voxel_size=0.005, num_points=4096)
    fuse_ms = 1e3 * (time.perf_counter() - start)
    return rate, cpu_ms, renderer.info, fuse_ms


def pybullet_rate(scene, size: int, seconds: float):
    import pybullet as p

    client = p.connect(p.DIRECT)
    try:
        for kind, s, pose, rgba in scene:
            if kind == "box":
                vs = p.createVisualShape(p.GEOM_BOX, halfExtents=(0.5 * s).tolist(), rgbaColor=rgba, physicsClientId=client)
            elif kind == "sphere":
                vs = p.createVisualShape(p.GEOM_SPHERE, radius=s[0], rgbaColor=rgba, physicsClientId=client)
            elif kind == "cylinder":
                vs = p.createVisualShape(p.GEOM_CYLINDER, radius=s[0], length=s[1], rgbaColor=rgba, physicsClientId=client)
            else:
                vs = p.createVisualShape(p.GEOM_CAPSULE, radius=s[0], length=s[1], rgbaColor=rgba, physicsClientId=client)
            q = _quaternion(pose[:3, :3])
            p.createMultiBody(0, -1, vs, basePosition=pose[:3, 3].tolist(), baseOrientation=q, physicsClientId=client)
        rig = render.standard_camera_rig(size, size)
        views = []
        for cam in rig.cameras(list(render.STANDARD_CAMERAS), hand_frames()):
            k = cam.intrinsics
            # OpenGL view (camera looks down -z, y up) = flip y and z of the OpenCV camera frame.
            view = np.linalg.inv(cam.world_from_camera @ np.diag([1.0, -1.0, -1.0, 1.0]))
            proj = p.computeProjectionMatrixFOV(k.fov_y_deg, k.width / k.height, k.near, k.far)
            views.append((view.T.reshape(-1).tolist(), proj))
        def one_set():
            for view, proj in views:
                p.getCameraImage(size, size, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=client)
        one_set()
        n, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            one_set()
            n += 1
        return n / (time.perf_counter() - start)
    finally:
        p.disconnect(client)


def _quaternion(r):
    """xyzw quaternion of a rotation matrix (trace method; the scene only has yaw rotations)."""
    w = np.sqrt(max(1e-12, 1.0 + np.trace(r))) / 2.0
    return [(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w), w]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--primitives", type=int, default=60)
    parser.add_argument("--seconds", type=float, default=2.0, help="measuring time per configuration")
    args = parser.parse_args()
    print(_bench.describe())
    if _bench.QUICK:
        args.primitives, args.seconds = min(args.primitives, 10), 0.05
    reason = render.egl_unavailable_reason()
    if reason is not None:
        print(f"SKIP: no EGL context ({reason})")
        return
    scene = synthetic_scene(args.primitives)
    for size in (128, 256):
        ours, cpu_ms, info, fuse_ms = energyaction_rate(scene, size, args.seconds)
        base = pybullet_rate(scene, size, min(args.seconds, 1.0))
        print(f"six cameras {size}x{size} rgb+depth+seg, {len(scene)} primitives: energyaction {ours:6.1f} sets/s "
              f"(CPU {cpu_ms:.1f} ms/set) | pybullet TinyRenderer {base:6.2f} sets/s | ratio {ours / base:5.1f}x "
              f"| fuse 6 clouds -> 4096 pts {fuse_ms:.1f} ms")
    print(f"renderer: {info['gl_renderer']} ({info['platform']}, {info['gl_version']}); "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs (wall rates fall with load)")


if __name__ == "__main__":
    main()
