"""energyaction.render: cameras, rendering (EGL), point clouds, PNG I/O."""
import os
import subprocess
import sys

import numpy as np
import pytest

from energyaction import render


@pytest.fixture(scope="session")
def renderer():
    """One renderer for the session; EGL tests skip with the reason when no context can be made."""
    reason = render.egl_unavailable_reason()
    if reason is not None:
        pytest.skip(f"no EGL OpenGL context: {reason}")
    return render.shared_renderer()


def pose(t=(0.0, 0.0, 0.0), yaw=0.0):
    m = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    m[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    m[:3, 3] = t
    return m


def box(size, centre, seg, rgba=(0.8, 0.2, 0.1, 1.0), yaw=0.0):
    return render.VisualInstance(type=render.ShapeType.Box, size=size, world_from_shape=pose(centre, yaw),
                                 rgba=rgba, segmentation_id=seg)


def down_camera(width=128, height=128, z=1.0, fov=60.0):
    k = render.Intrinsics.from_fov(width=width, height=height, fov_y_deg=fov, near=0.05, far=5.0)
    return render.Camera(intrinsics=k, world_from_camera=render.look_at(eye=[0, 0, z], target=[0, 0, 0], up=[1, 0, 0]))


# ---------------------------------------------------------------------------------------- cameras
def test_intrinsics_and_projection_matrix_agree(rng):
    k = render.Intrinsics(fx=120.0, fy=100.0, cx=60.3, cy=44.7, width=130, height=90, near=0.1, far=3.0)
    np.testing.assert_allclose(k.matrix, [[120, 0, 60.3], [0, 100, 44.7], [0, 0, 1]])
    p = k.projection()
    x = np.c_[rng.uniform(-0.3, 0.3, (20, 2)), rng.uniform(0.2, 2.5, 20), np.ones(20)]
    clip = x @ p.T
    ndc = clip[:, :3] / clip[:, 3:]
    u = 0.5 * (ndc[:, 0] + 1) * k.width - 0.5
    v = 0.5 * (ndc[:, 1] + 1) * k.height - 0.5
    np.testing.assert_allclose(u, k.fx * x[:, 0] / x[:, 2] + k.cx, atol=1e-9)
    np.testing.assert_allclose(v, k.fy * x[:, 1] / x[:, 2] + k.cy, atol=1e-9)
    cam = render.Camera(intrinsics=k, world_from_camera=np.eye(4))
    np.testing.assert_allclose(cam.project(points=x[:, :3]), np.c_[u, v], atol=1e-9)


def test_camera_validation_errors_name_the_argument():
    with pytest.raises(ValueError, match=r"^intrinsics\.far"):
        render.Intrinsics(fx=100, fy=100, cx=10, cy=10, width=20, height=20, near=1.0, far=1.0)
    with pytest.raises(ValueError, match=r"^width"):
        render.Intrinsics.from_fov(width=0, height=64, fov_y_deg=60)
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match=r"^world_from_camera"):
        render.Camera(intrinsics=render.Intrinsics.from_fov(width=8, height=8, fov_y_deg=60), world_from_camera=bad)
    with pytest.raises(ValueError, match=r"^world_from_shape"):
        render.VisualInstance(type=render.ShapeType.Box, size=[1, 1, 1], world_from_shape=2 * np.eye(4))
    with pytest.raises(ValueError, match=r"^instance\.size"):
        render.VisualInstance(type=render.ShapeType.Sphere, size=[0, 0, 0])
    with pytest.raises(ValueError, match=r"^instance\.mesh"):
        render.VisualInstance(type=render.ShapeType.Mesh, size=[1, 1, 1])
    with pytest.raises(ValueError, match=r"^triangles"):
        render.TriangleMesh(vertices=np.zeros((3, 3), np.float32), triangles=np.array([[0, 1, 3]], np.int32))
    with pytest.raises(ValueError, match=r"^platform"):
        render.Renderer(platform="gpu")


def test_standard_rig_names_frames_and_resize():
    rig = render.standard_camera_rig(width=64, height=48, left_hand_frame="L", right_hand_frame="R")
    assert tuple(rig.names()) == render.STANDARD_CAMERAS == (
        "front", "overhead", "wrist_left", "wrist_right", "over_shoulder_left", "over_shoulder_right")
    assert rig.frames() == ["L", "R"]
    hand = pose((0.5, 0.3, 0.4))
    wrist = rig.camera(name="wrist_left", frames={"L": hand})
    np.testing.assert_allclose(wrist.world_from_camera, hand @ rig.mount("wrist_left").parent_from_camera)
    with pytest.raises(ValueError, match=r"^frames"):
        rig.camera(name="wrist_right", frames={"L": hand})
    with pytest.raises(ValueError, match=r"^name"):
        rig.camera(name="side")
    big = rig.camera(name="front", width=256, height=256)
    assert (big.intrinsics.width, big.intrinsics.height) == (256, 256)
    rig.add(name="side", intrinsics=render.Intrinsics.from_fov(width=32, height=32, fov_y_deg=40),
            parent_frame="", parent_from_camera=render.look_at(eye=[0.5, 1.0, 0.3], target=[0.5, 0, 0], up=[0, 0, 1]))
    assert "side" in rig and len(rig) == 7
    with pytest.raises(ValueError, match=r"^name"):
        rig.add(name="side", intrinsics=render.Intrinsics.from_fov(width=32, height=32, fov_y_deg=40))


# ---------------------------------------------------------------------------------------- rendering
def test_plane_depth_within_1mm_over_the_image(renderer):
    k = render.Intrinsics.from_fov(width=160, height=96, fov_y_deg=50, near=0.05, far=5.0)
    world_from_camera = render.look_at(eye=[-0.5, 0.3, 0.8], target=[0.4, 0.0, 0.0], up=[0, 0, 1])
    cam = render.Camera(intrinsics=k, world_from_camera=world_from_camera)
    (im,) = renderer.render([box([30, 30, 0.1], [0, 0, -0.05], 4)], [cam])
    assert im.depth.dtype == np.float32 and im.depth.shape == (96, 160)
    # Exact z-depth of the plane z = 0 along each pixel ray.
    u, v = np.meshgrid(np.arange(160), np.arange(96))
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u, dtype=float)], -1)
    r, t = world_from_camera[:3, :3], world_from_camera[:3, 3]
    expected = -t[2] / (rays @ r[2])
    assert np.abs(im.depth - expected).max() < 1e-3
    assert np.all(im.segmentation == 4)


def test_fronto_parallel_plane_depth_and_background(renderer):
    cam = down_camera(z=0.75)
    (im,) = renderer.render([box([0.3, 0.3, 0.02], [0, 0, -0.01], 9)], [cam])
    inside = im.segmentation == 9
    assert inside.sum() > 1000 and (~inside).sum() > 1000
    np.testing.assert_allclose(im.depth[inside], 0.75, atol=1e-3)
    assert np.all(im.depth[~inside] == 0.0)
    assert np.all(im.segmentation[~inside] == -1)


def test_segmentation_ids_match_instances_and_colour_is_present(renderer):
    cam = down_camera(width=128, height=96)
    table = box([2, 2, 0.02], [0, 0, -0.01], 1, rgba=(0.5, 0.5, 0.5, 1))
    red = box([0.1, 0.1, 0.1], [0.12, 0.1, 0.05], 7, rgba=(0.9, 0.05, 0.05, 1))
    blue = render.VisualInstance(type=render.ShapeType.Sphere, size=[0.05, 0, 0], world_from_shape=pose((-0.1, -0.1, 0.05)),
                                 rgba=(0.1, 0.2, 0.95, 1), segmentation_id=12)
    (im,) = renderer.render([table, red, blue], [cam])
    assert set(np.unique(im.segmentation)) == {1, 7, 12}
    # Pixel of the red box's top centre and of the sphere's top, predicted by the camera model.
    uv = np.rint(cam.project(points=np.array([[0.12, 0.1, 0.1], [-0.1, -0.1, 0.1]]))).astype(int)
    assert im.segmentation[uv[0, 1], uv[0, 0]] == 7
    assert im.segmentation[uv[1, 1], uv[1, 0]] == 12
    red_px = im.rgb[im.segmentation == 7].astype(float).mean(0)
    blue_px = im.rgb[im.segmentation == 12].astype(float).mean(0)
    assert red_px[0] > 2 * red_px[1] and red_px[0] > 100
    assert blue_px[2] > 2 * blue_px[0] and blue_px[2] > 100
    assert im.rgb.reshape(-1, 3).astype(float).var(0).sum() > 100  # not blank


def test_known_points_land_at_projected_pixels(renderer, rng):
    k = render.Intrinsics(fx=170.0, fy=150.0, cx=75.0, cy=60.0, width=144, height=112, near=0.05, far=5.0)
    cam = render.Camera(intrinsics=k, world_from_camera=render.look_at(eye=[1.0, 0.6, 0.8], target=[0.5, 0, 0.1], up=[0, 0, 1]))
    centres = np.c_[rng.uniform(0.35, 0.65, 5), rng.uniform(-0.15, 0.15, 5), rng.uniform(0.0, 0.25, 5)]
    spheres = [render.VisualInstance(type=render.ShapeType.Sphere, size=[0.008, 0, 0], world_from_shape=pose(c),
                                     segmentation_id=20 + i) for i, c in enumerate(centres)]
    (im,) = renderer.render(spheres, [cam], rgb=False, depth=False)
    assert im.rgb is None and im.depth is None
    uv = cam.project(points=centres)
    vv, uu = np.mgrid[0:112, 0:144]
    for i in range(5):
        mask = im.segmentation == 20 + i
        if mask.sum() < 4:  # occluded by a nearer sphere
            continue
        np.testing.assert_allclose([uu[mask].mean(), vv[mask].mean()], uv[i], atol=0.4)


def test_non_square_resolutions_and_row_zero_is_top(renderer):
    # Camera looking along +x with z up: a box above the optical axis appears in the top rows.
    for width, height in ((128, 128), (256, 256), (200, 80), (64, 150)):
        k = render.Intrinsics.from_fov(width=width, height=height, fov_y_deg=60, near=0.05, far=5.0)
        cam = render.Camera(intrinsics=k, world_from_camera=render.look_at(eye=[0, 0, 0], target=[1, 0, 0], up=[0, 0, 1]))
        (im,) = renderer.render([box([0.1, 0.1, 0.1], [1.0, 0.0, 0.2], 3)], [cam])
        assert im.rgb.shape == (height, width, 3)
        rows = np.nonzero((im.segmentation == 3).any(1))[0]
        assert rows.size > 0 and rows.max() < height / 2, (width, height)


def test_box_point_cloud_lies_on_the_box(renderer):
    half = np.array([0.05, 0.035, 0.045])
    world_from_box = pose((0.5, -0.05, 0.045), yaw=0.7)
    inst = render.VisualInstance(type=render.ShapeType.Box, size=2 * half, world_from_shape=world_from_box,
                                 rgba=(0.2, 0.7, 0.3, 1), segmentation_id=5)
    rig = render.standard_camera_rig(width=128, height=128)
    cams = rig.cameras(names=["front", "overhead", "over_shoulder_left", "over_shoulder_right"])
    images = renderer.render([inst], cams)
    clouds = [render.point_cloud_from_images(im) for im in images]
    fused = render.fuse_point_clouds(clouds)
    assert len(fused) > 200
    assert fused.points.dtype == np.float64 and fused.colors.shape == (len(fused), 3)
    assert np.all(fused.segmentation == 5)
    local = (fused.points - world_from_box[:3, 3]) @ world_from_box[:3, :3]
    q = np.abs(local) - half
    distance = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)
    assert np.abs(distance).max() < 1.5e-3
    assert np.all(fused.colors[:, 1] > fused.colors[:, 0])


def test_all_six_standard_cameras_render_a_workspace(renderer):
    rig = render.standard_camera_rig(width=128, height=128)
    hand = np.eye(4)
    hand[:3, :3] = np.diag([1.0, -1.0, -1.0])  # hand z down
    frames = {}
    for name, y in (("panda_left/panda_hand", 0.2), ("panda_right/panda_hand", -0.2)):
        frames[name] = hand.copy()
        frames[name][:3, 3] = [0.5, y, 0.4]
    scene = [box([1.5, 1.5, 0.04], [0.45, 0, -0.02], 0, rgba=(0.6, 0.5, 0.4, 1))]
    scene += [box([0.05, 0.05, 0.05], [0.3 + 0.1 * i, 0.2 * ((i % 3) - 1), 0.025], 10 + i, rgba=(0.2 * i, 0.3, 0.9, 1))
              for i in range(5)]
    images = renderer.render(scene, rig.cameras(names=list(render.STANDARD_CAMERAS), frames=frames))
    for name, im in zip(render.STANDARD_CAMERAS, images):
        assert im.rgb.reshape(-1, 3).astype(float).var(0).sum() > 50, name
        assert (im.segmentation >= 10).any(), f"{name} sees no object"
        assert im.depth.max() > 0
    # Fixed-size workspace cloud above the table (the Gymnasium "pointcloud" observation).
    cloud = render.fused_point_cloud(images, crop_min=[0.2, -0.5, 0.005], crop_max=[0.8, 0.5, 0.5], voxel_size=0.004,
                                     num_points=1024, seed=0)
    assert cloud.points.shape == (1024, 3) and cloud.colors.shape == (1024, 3)
    assert set(np.unique(cloud.segmentation)) == {10, 11, 12, 13, 14}
    assert np.all(cloud.points[:, 2] >= 0.005) and np.all(cloud.points[:, 2] <= 0.0505)
    again = render.fused_point_cloud(images, crop_min=[0.2, -0.5, 0.005], crop_max=[0.8, 0.5, 0.5], voxel_size=0.004,
                                     num_points=1024, seed=0)
    np.testing.assert_array_equal(cloud.points, again.points)


def test_render_argument_errors(renderer):
    cam = down_camera()
    with pytest.raises(ValueError, match=r"^cameras"):
        renderer.render([], cam)
    with pytest.raises(ValueError, match=r"^instances\[0\]"):
        renderer.render([cam], [cam])
    inst = box([0.1, 0.1, 0.1], [0, 0, 0], 1)
    inst.size = np.array([0.1, -0.1, 0.1])
    with pytest.raises(ValueError, match=r"^instances\[0\]\.size"):
        renderer.render([inst], [cam])
    assert renderer.info["gl_renderer"]


def test_user_mesh_and_primitives_render(renderer):
    verts = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], np.float32)
    tris = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.int32)
    mesh = render.TriangleMesh(vertices=verts, triangles=tris)
    instances = [render.VisualInstance(type=render.ShapeType.Mesh, size=[1, 1, 1], mesh=mesh, world_from_shape=pose((0.0, 0, 0)),
                                       segmentation_id=1),
                 render.VisualInstance(type=render.ShapeType.Cylinder, size=[0.03, 0.1, 0], world_from_shape=pose((0.15, 0.1, 0.05)),
                                       segmentation_id=2),
                 render.VisualInstance(type=render.ShapeType.Capsule, size=[0.02, 0.08, 0], world_from_shape=pose((-0.15, 0.1, 0.05)),
                                       segmentation_id=3)]
    (im,) = renderer.render(instances, [down_camera()])
    for i in (1, 2, 3):
        assert (im.segmentation == i).sum() > 20, i
    # Top of the cylinder is at z = 0.1: depth 0.9 at its centre pixel.
    u, v = np.rint(down_camera().project(points=np.array([[0.15, 0.1, 0.1]]))[0]).astype(int)
    assert abs(im.depth[v, u] - 0.9) < 1e-3


# ---------------------------------------------------------------------------------------- point clouds
def test_point_cloud_from_depth_validates_and_backprojects():
    cam = down_camera(width=20, height=10, z=0.5)
    depth = np.full((10, 20), 0.5, np.float32)
    depth[0, 0] = 0.0
    cloud = render.point_cloud_from_depth(cam, depth)
    assert len(cloud) == 199 and cloud.colors is None and cloud.segmentation is None
    np.testing.assert_allclose(cloud.points[:, 2], 0.0, atol=1e-6)
    with pytest.raises(ValueError, match=r"^depth"):
        render.point_cloud_from_depth(cam, np.zeros((10, 21), np.float32))
    with pytest.raises(ValueError, match=r"^rgb"):
        render.point_cloud_from_depth(cam, depth, rgb=np.zeros((10, 20), np.uint8))
    with pytest.raises(ValueError, match=r"^segmentation"):
        render.point_cloud_from_depth(cam, depth, segmentation=np.zeros((10, 20), np.float32))


def test_fuse_crop_voxel_and_fixed_size_resample(rng):
    pts = rng.uniform(-1, 1, (2000, 3))
    a = render.PointCloud(pts[:1000], rng.integers(0, 255, (1000, 3), dtype=np.uint8), np.arange(1000, dtype=np.int32))
    b = render.PointCloud(pts[1000:], rng.integers(0, 255, (1000, 3), dtype=np.uint8), np.arange(1000, 2000, dtype=np.int32))
    cropped = render.fuse_point_clouds([a, b], crop_min=[-0.5, -0.5, -0.5], crop_max=[0.5, 0.5, 0.5])
    inside = np.all(np.abs(pts) <= 0.5, axis=1)
    assert len(cropped) == inside.sum()
    np.testing.assert_array_equal(cropped.segmentation, np.nonzero(inside)[0])
    voxels = render.fuse_point_clouds([a, b], voxel_size=0.5)
    cells = np.unique(np.floor(pts / 0.5), axis=0)
    assert len(voxels) == len(cells)
    assert len(np.unique(np.floor(voxels.points / 0.5), axis=0)) == len(cells)
    s1 = render.fuse_point_clouds([a, b], num_points=300, seed=3)
    s2 = render.fuse_point_clouds([a, b], num_points=300, seed=3)
    s3 = render.fuse_point_clouds([a, b], num_points=300, seed=4)
    assert len(s1) == 300 and len(np.unique(s1.segmentation)) == 300
    np.testing.assert_array_equal(s1.points, s2.points)
    assert not np.array_equal(s1.segmentation, s3.segmentation)
    up = render.fuse_point_clouds([a], crop_min=[0, 0, 0], num_points=5000, seed=1)
    assert len(up) == 5000 and np.all(up.points >= 0)
    no_color = render.fuse_point_clouds([a, render.PointCloud(pts[:5])])
    assert no_color.colors is None and no_color.segmentation is None
    with pytest.raises(ValueError, match=r"^voxel_size"):
        render.fuse_point_clouds([a], voxel_size=-1.0)
    with pytest.raises(ValueError, match=r"^clouds\[0\]\.colors"):
        render.fuse_point_clouds([render.PointCloud(pts[:5], np.zeros((4, 3), np.uint8))])


# ---------------------------------------------------------------------------------------- PNG
def test_png_round_trips(tmp_path, rng):
    rgb = rng.integers(0, 256, (33, 47, 3), dtype=np.uint8)
    data = render.encode_png(rgb)
    assert isinstance(data, bytes) and data[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_array_equal(render.decode_png(data), rgb)
    path = tmp_path / "rgb.png"
    render.write_png(path, rgb)
    np.testing.assert_array_equal(render.read_png(path), rgb)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rgb.png"]  # no temporary left behind
    gray16 = rng.integers(0, 65536, (8, 9), dtype=np.uint16)
    np.testing.assert_array_equal(render.decode_png(render.encode_png(gray16)), gray16)
    depth = rng.uniform(0.1, 3.0, (12, 10)).astype(np.float32)
    depth[0, 0] = 0.0
    depth[1, 1] = np.inf
    render.write_depth_png(tmp_path / "d.png", depth)
    back = render.read_depth_png(tmp_path / "d.png")
    finite = np.isfinite(depth)
    np.testing.assert_allclose(back[finite], depth[finite], atol=5e-4 + 1e-6)
    assert back[1, 1] == 0.0 and back[0, 0] == 0.0
    with pytest.raises(ValueError, match=r"^image"):
        render.encode_png(rgb.astype(np.float32))
    with pytest.raises(ValueError, match=r"^data"):
        render.decode_png(b"not a png")
    with pytest.raises(RuntimeError):
        render.write_png(tmp_path / "missing_dir" / "x.png", rgb)


def test_rendered_images_encode(renderer, tmp_path):
    (im,) = renderer.render([box([0.2, 0.2, 0.2], [0, 0, 0.1], 1)], [down_camera()])
    np.testing.assert_array_equal(render.decode_png(render.encode_png(im.rgb)), im.rgb)
    np.testing.assert_allclose(render.millimetres_to_depth(render.depth_to_millimetres(im.depth)), im.depth, atol=5e-4)


# ---------------------------------------------------------------------------------------- no EGL
def test_disabled_egl_raises_clear_error():
    with pytest.raises(RuntimeError, match="cameras are unavailable"):
        render.Renderer(platform="none")
    # The environment variable disables cameras for a whole process.
    env = dict(os.environ, EA_EGL_PLATFORM="none")
    code = ("from energyaction import render\n"
            "print(render.egl_unavailable_reason())\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "cameras are unavailable" in out.stdout
    if not render.built_with_egl():
        assert render.egl_unavailable_reason() == render.NO_EGL_MESSAGE


# ---------------------------------------------------------------------------------------- platforms, threads
def test_device_and_surfaceless_platforms_agree(renderer):
    scene = [box([2, 2, 0.02], [0, 0, -0.01], 1, rgba=(0.5, 0.5, 0.5, 1)), box([0.1, 0.1, 0.1], [0.05, 0, 0.05], 2)]
    cams = [down_camera(width=96, height=64)]
    reference = renderer.render(scene, cams)[0]
    for platform in ("device", "surfaceless"):
        try:
            other = render.Renderer(platform=platform)
        except RuntimeError as error:
            assert "no EGL OpenGL 4.3 context" in str(error)
            continue
        assert other.info["platform"] == platform
        im = other.render(scene, cams)[0]
        if other.info["gl_renderer"] == renderer.info["gl_renderer"]:
            np.testing.assert_array_equal(im.rgb, reference.rgb)
        np.testing.assert_allclose(im.depth, reference.depth, atol=1e-4)
        np.testing.assert_array_equal(im.segmentation, reference.segmentation)


def test_rendering_from_other_threads_is_identical(renderer):
    from concurrent.futures import ThreadPoolExecutor

    scene = [box([0.2, 0.2, 0.2], [0, 0, 0.1], 1), box([2, 2, 0.02], [0, 0, -0.01], 2, rgba=(0.4, 0.4, 0.4, 1))]
    cams = [down_camera(), down_camera(width=64, height=48, z=0.8)]
    reference = renderer.render(scene, cams)
    with ThreadPoolExecutor(max_workers=3) as pool:
        results = list(pool.map(lambda _: renderer.render(scene, cams), range(6)))
    for images in results:
        for a, b in zip(images, reference):
            np.testing.assert_array_equal(a.rgb, b.rgb)
            np.testing.assert_array_equal(a.depth, b.depth)
            np.testing.assert_array_equal(a.segmentation, b.segmentation)
