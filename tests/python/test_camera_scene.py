"""Cameras on the simulated dual-Panda scene: energyaction.sim Scene.render / camera / add_camera."""
import numpy as np
import pytest

from energyaction import render, sim


@pytest.fixture(scope="session")
def egl():
    """Skips (with the reason) when no EGL context can be created here."""
    reason = render.egl_unavailable_reason()
    if reason is not None:
        pytest.skip(f"no EGL OpenGL context: {reason}")
    return render.shared_renderer()


@pytest.fixture
def world():
    d = sim.DualPandaScene()
    cube = d.scene.add_box((0.05, 0.05, 0.05), (0.6, 0.05, 0.025), rgba=(0.9, 0.1, 0.1, 1.0))
    return d, cube


def bodies_in(segmentation):
    ids = np.unique(segmentation)
    return {sim.decode_segmentation_id(int(i))[0] for i in ids if i >= 0}


def test_six_standard_cameras_render_the_dual_panda_scene(egl, world):
    d, cube = world
    images = d.render()
    assert tuple(images) == render.STANDARD_CAMERAS
    left, right = d.left.body_id, d.right.body_id
    for name, im in images.items():
        assert im.rgb.shape == (128, 128, 3) and im.rgb.dtype == np.uint8
        assert im.depth.shape == (128, 128) and im.depth.dtype == np.float32
        assert im.segmentation.shape == (128, 128) and im.segmentation.dtype == np.int32
        assert im.rgb.reshape(-1, 3).astype(float).var(0).sum() > 50, f"{name} is blank"
        seen = bodies_in(im.segmentation)
        assert seen <= set(d.scene.body_ids()), name
        assert d.table_id in seen, name
        if not name.startswith("wrist"):
            assert {left, right, cube} <= seen, f"{name} sees {seen}"
    # Red cube pixels are red.
    front = images["front"]
    cube_px = front.rgb[front.segmentation == sim.segmentation_id(cube, -1)].astype(float)
    assert cube_px[:, 0].mean() > 2 * cube_px[:, 1].mean()
    # 256x256 and a subset of cameras.
    big = d.render(["overhead", "wrist_right"], width=256, height=256, rgb=False)
    assert list(big) == ["overhead", "wrist_right"]
    assert big["overhead"].rgb is None and big["overhead"].depth.shape == (256, 256)


def test_segmentation_ids_match_the_bodies_and_links(egl, world):
    d, cube = world
    im = d.render(["front"])["front"]
    # The cube's pixels are exactly where its visual projects: its top-face centre pixel.
    cam = d.camera("front")
    u, v = np.rint(cam.project(points=np.array([[0.6, 0.05, 0.05]]))[0]).astype(int)
    assert im.segmentation[v, u] == sim.segmentation_id(cube, -1)
    # Arm links decode to links of the arm bodies.
    for i in np.unique(im.segmentation):
        if i < 0:
            continue
        body, link = sim.decode_segmentation_id(int(i))
        assert -1 <= link < max(1, d.scene.num_links(body))


def test_wrist_cameras_follow_the_hands(egl, world):
    d, _ = world
    scene = d.scene
    for arm, name in ((d.left, "wrist_left"), (d.right, "wrist_right")):
        hand = scene.link_pose(arm.body_id, "panda_hand")
        mount = scene.camera_rig.mount(name)
        np.testing.assert_allclose(d.camera(name).world_from_camera, hand @ mount.parent_from_camera, atol=1e-12)
    before = d.render(["wrist_left"])["wrist_left"]
    q = scene.joint_positions(d.left.body_id)
    q[0] += 0.5
    scene.set_joint_positions(d.left.body_id, q)
    after = d.render(["wrist_left"])["wrist_left"]
    moved = d.camera("wrist_left").world_from_camera
    np.testing.assert_allclose(moved, scene.link_pose(d.left.body_id, "panda_hand") @
                               scene.camera_rig.mount("wrist_left").parent_from_camera, atol=1e-12)
    # Own fingers stay in view at the same place; the rest of the view changes.
    fingers = {sim.segmentation_id(d.left.body_id, scene.link_index(d.left.body_id, f))
               for f in ("panda_leftfinger", "panda_rightfinger")}
    mask_before = np.isin(before.segmentation, list(fingers))
    mask_after = np.isin(after.segmentation, list(fingers))
    assert mask_before.sum() > 20
    assert (mask_before == mask_after).mean() > 0.98
    assert np.abs(before.depth - after.depth).max() > 0.05


def test_point_cloud_of_the_cube_lies_on_it(egl, world):
    d, cube = world
    images = d.render(["front", "overhead", "over_shoulder_left", "over_shoulder_right"])
    cloud = render.fused_point_cloud(list(images.values()))
    on_cube = cloud.points[cloud.segmentation == sim.segmentation_id(cube, -1)]
    assert len(on_cube) > 50
    box = d.scene.base_pose(cube)
    local = (on_cube - box[:3, 3]) @ box[:3, :3]
    q = np.abs(local) - 0.025
    distance = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)
    assert np.abs(distance).max() < 1.5e-3
    # Fixed-size workspace cloud for observations.
    obs = render.fused_point_cloud(list(images.values()), crop_min=(0.2, -0.6, 0.005), crop_max=(0.8, 0.6, 0.6),
                                   voxel_size=0.005, num_points=2048, seed=0)
    assert obs.points.shape == (2048, 3) and np.all(obs.points[:, 2] >= 0.005)


def test_user_cameras_and_errors(egl, world):
    d, cube = world
    k = render.Intrinsics.from_fov(width=96, height=64, fov_y_deg=45, near=0.05, far=4.0)
    d.add_camera("side", k, parent_from_camera=render.look_at(eye=[0.6, 0.9, 0.3], target=[0.6, 0.0, 0.05], up=[0, 0, 1]))
    # A camera on the right hand, looking along the fingers from 20 cm behind the hand.
    d.add_camera("hand_right", k, parent_frame="panda_right/panda_hand",
                 parent_from_camera=render.look_at(eye=[0, 0, -0.2], target=[0, 0, 0.3], up=[1, 0, 0]))
    images = d.render(["side", "hand_right"])
    assert images["side"].rgb.shape == (64, 96, 3)
    assert sim.segmentation_id(cube, -1) in images["side"].segmentation
    hand_ids = {sim.segmentation_id(d.right.body_id, link) for link in range(-1, d.scene.num_links(d.right.body_id))}
    assert np.isin(images["hand_right"].segmentation, list(hand_ids)).any()
    with pytest.raises(ValueError, match=r"^name"):
        d.render(["nope"])
    with pytest.raises(ValueError, match=r"^width"):
        d.render(["front"], width=128)
    with pytest.raises(ValueError, match=r"^width"):
        d.render(["front"], width=0, height=0)
    with pytest.raises(ValueError, match=r"^frames"):
        d.add_camera("bad", k, parent_frame="panda_middle/panda_hand")
        d.render(["bad"])
    with pytest.raises(ValueError, match=r"^intrinsics"):
        d.add_camera("bad2", "not intrinsics")


def test_camera_on_a_plain_scene():
    """Cameras without a renderer: poses from frames work without EGL."""
    s = sim.Scene()
    s.add_box((0.1, 0.1, 0.1), (0.5, 0.0, 0.05), mass=0.0, name="crate")
    k = render.Intrinsics.from_fov(width=32, height=32, fov_y_deg=60)
    s.add_camera("on_crate", k, parent_frame="crate")
    np.testing.assert_allclose(s.camera("on_crate").world_from_camera, s.base_pose(s.find_body("crate")))
    with pytest.raises(ValueError, match=r"^frames"):
        s.camera("wrist_left")  # the standard wrist cameras need panda_left
