import math

import numpy as np
import pytest

from energyaction import assets, kinematics as K

PI = math.pi


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _trans(x, y, z):
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def mdh_frames(q):
    """Independent Franka modified-DH FK: frames of links 1..7, flange, hand, TCP (base frame)."""
    a = [0, 0, 0, 0.0825, -0.0825, 0, 0.088]
    d = [0.333, 0, 0.316, 0, 0.384, 0, 0]
    alpha = [0, -PI / 2, PI / 2, PI / 2, -PI / 2, PI / 2, PI / 2]
    t = np.eye(4)
    out = []
    for i in range(7):
        t = t @ _rot_x(alpha[i]) @ _trans(a[i], 0, 0) @ _rot_z(q[i]) @ _trans(0, 0, d[i])
        out.append(t)
    flange = t @ _trans(0, 0, 0.107)
    hand = flange @ _rot_z(-PI / 4)
    return out + [flange, hand, hand @ _trans(0, 0, 0.105)]


def rot_angle(r1, r2):
    c = (np.trace(r1 @ r2.T) - 1) / 2
    return math.acos(max(-1.0, min(1.0, c)))


@pytest.fixture(scope="module")
def left():
    return K.panda("left")


def test_panda_description(left):
    assert left.num_joints == 7
    assert left.joint_names == list(K.PANDA_ARM_JOINTS)
    assert left.link_names == [f"panda_link{i}" for i in range(9)] + ["panda_hand", "panda_grasptarget"]
    np.testing.assert_array_equal(left.lower_limits, [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
    np.testing.assert_array_equal(left.upper_limits, [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    np.testing.assert_array_equal(left.velocity_limits, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_array_equal(left.effort_limits, [87] * 4 + [12] * 3)
    np.testing.assert_allclose(left.base_pose, _trans(0, 0.37, 0))
    np.testing.assert_allclose(K.panda("right").base_pose, _trans(0, -0.37, 0))
    np.testing.assert_allclose(K.HOME_Q, [0, -PI / 4, 0, -3 * PI / 4, 0, PI / 2, PI / 4])
    assert not K.HOME_Q.flags.writeable
    fingers = K.panda("right", tip="panda_leftfinger")
    assert fingers.num_joints == 8 and fingers.joint_names[-1] == "panda_finger_joint1"
    assert fingers.joint_types[-1] == "prismatic"
    assert fingers.upper_limits[-1] == pytest.approx(0.04)
    # Finger 0.0584 m from the hand along its z, opening along hand +y.
    hand = K.panda("right", tip="panda_hand")
    q8 = np.r_[K.HOME_Q, 0.03]
    rel = np.linalg.inv(hand.forward(K.HOME_Q)) @ fingers.forward(q8)
    np.testing.assert_allclose(rel[:3, 3], [0, 0.03, 0.0584], atol=1e-12)


def test_fk_matches_modified_dh(rng):
    chain = K.panda("left")
    base = _trans(0, 0.37, 0)
    worst = 0.0
    for _ in range(200):
        q = rng.uniform(chain.lower_limits, chain.upper_limits)
        ref = [base @ f for f in mdh_frames(q)]
        poses = chain.link_poses(q)
        assert poses.shape == (11, 4, 4)
        for i in range(10):
            worst = max(worst, np.linalg.norm(poses[i + 1][:3, 3] - ref[i][:3, 3]))
            assert rot_angle(poses[i + 1][:3, :3], ref[i][:3, :3]) < 1e-6
        np.testing.assert_allclose(chain.forward(q), ref[-1], atol=1e-9)
    assert worst <= 1e-6


def test_fk_matches_pybullet(rng):
    """Bullet loads panda.urdf and agrees on every link frame (its URDF importer is independent)."""
    pb = pytest.importorskip("pybullet")
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(assets.path("robots/panda.urdf"), useFixedBase=True, physicsClientId=cid)
        names = {pb.getJointInfo(body, j, physicsClientId=cid)[12].decode(): j
                 for j in range(pb.getNumJoints(body, physicsClientId=cid))}
        chain = K.panda("left")
        chain.base_pose = np.eye(4)
        for _ in range(20):
            q = rng.uniform(chain.lower_limits, chain.upper_limits)
            for j in range(7):
                pb.resetJointState(body, j, q[j], physicsClientId=cid)
            poses = chain.link_poses(q)
            for i, name in enumerate(chain.link_names[1:], start=1):
                st = pb.getLinkState(body, names[name], computeForwardKinematics=True, physicsClientId=cid)
                np.testing.assert_allclose(st[4], poses[i][:3, 3], atol=1e-6)
                r = np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)
                assert rot_angle(r, poses[i][:3, :3]) < 1e-6
    finally:
        pb.disconnect(cid)


def test_jacobian_matches_finite_differences(rng, left):
    h = 1e-6
    for _ in range(30):
        q = rng.uniform(left.lower_limits, left.upper_limits)
        j = left.jacobian(q)
        assert j.shape == (6, 7)
        for k in range(7):
            dq = np.zeros(7)
            dq[k] = h
            tp, tm = left.forward(q + dq), left.forward(q - dq)
            np.testing.assert_allclose(j[:3, k], (tp[:3, 3] - tm[:3, 3]) / (2 * h), atol=1e-7)
            w = tp[:3, :3] @ tm[:3, :3].T
            np.testing.assert_allclose(j[3:, k], np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]]) / (4 * h),
                                       atol=1e-6)
        np.testing.assert_allclose(left.jacobian_pseudo_inverse(q), np.linalg.pinv(j), atol=1e-9)
        # Point Jacobian of the TCP equals the linear block.
        np.testing.assert_allclose(left.point_jacobian(q, "panda_grasptarget", left.forward(q)[:3, 3]), j[:3], atol=1e-12)


def test_ik_round_trip_random_poses(rng):
    chain = K.panda("right")
    n, ok, ok_single = 200, 0, 0
    for i in range(n):
        q_true = rng.uniform(chain.lower_limits, chain.upper_limits)
        q0 = rng.uniform(chain.lower_limits, chain.upper_limits)
        target = chain.forward(q_true)
        r = chain.ik(target, q0, num_restarts=10, seed=i)
        assert np.all(np.isfinite(r.q)) and chain.within_limits(r.q)
        t = chain.forward(r.q)
        pe = np.linalg.norm(t[:3, 3] - target[:3, 3])
        oe = rot_angle(t[:3, :3], target[:3, :3])
        assert pe == pytest.approx(r.position_error, abs=1e-9)
        ok += r.converged and pe <= 1e-4 and oe <= 1e-3
        ok_single += r.converged and r.restarts == 0
    print(f"IK round trip: {ok}/{n} with <=10 restarts, {ok_single}/{n} on the first attempt")
    assert ok >= 0.97 * n


def test_ik_warm_start_and_rest_pose(left, rng):
    for _ in range(50):
        q = left.clamp(K.HOME_Q + 0.3 * rng.standard_normal(7))
        target = left.forward(q)
        target[:3, 3] += rng.normal(0, 0.01, 3)
        r = left.ik(target, q)
        assert r.converged and r.status == "converged" and r.iterations < 30
        assert r.position_error <= 1e-5 and r.orientation_error <= 1e-4
    target = left.forward(K.HOME_Q)
    target[:3, 3] += [0.1, -0.1, -0.1]
    start = K.HOME_Q + np.array([0.8, 0, -0.8, 0, 0, 0, 0])
    free = left.ik(target, start, use_orientation=False)
    pulled = left.ik(target, start, use_orientation=False, rest_pose=K.HOME_Q, null_space_gain=0.5)
    assert free.converged and pulled.converged and pulled.orientation_error == 0.0
    assert np.linalg.norm(pulled.q - K.HOME_Q) < 0.8 * np.linalg.norm(free.q - K.HOME_Q)


def test_ik_unreachable_reports_residual(left):
    target = left.forward(K.HOME_Q)
    target[:3, 3] += [2.0, 0.0, 0.0]
    r = left.ik(target, K.HOME_Q, num_restarts=2)
    assert not r.converged and r.status in ("stalled", "max_iterations")
    assert np.all(np.isfinite(r.q)) and left.within_limits(r.q)
    assert np.isfinite(r.position_error) and 0.8 < r.position_error < 2.0
    assert np.isfinite(r.orientation_error)


def test_ik_solutions_respect_joint_limits(left, rng):
    for i in range(30):
        q = rng.uniform(left.lower_limits, left.upper_limits)
        q = np.where(rng.random(7) < 0.2, left.upper_limits, q)
        q = np.where(rng.random(7) < 0.2, left.lower_limits, q)
        r = left.ik(left.forward(q), rng.uniform(left.lower_limits, left.upper_limits), num_restarts=5, seed=i)
        assert np.all(r.q >= left.lower_limits) and np.all(r.q <= left.upper_limits)


def test_validation_errors(left):
    with pytest.raises(ValueError, match=r"^q: expected shape \(7,\), got \(6,\)"):
        left.forward(np.zeros(6))
    with pytest.raises(ValueError, match=r"^q: expected finite"):
        left.jacobian([0, 0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match=r"^q_init:"):
        left.ik(np.eye(4), np.zeros(8))
    with pytest.raises(ValueError, match=r"^target_pose: expected shape \(4, 4\)"):
        left.ik(np.eye(3), K.HOME_Q)
    bad = left.forward(K.HOME_Q)
    bad[:3, :3] *= 1.1
    with pytest.raises(ValueError, match=r"^target_pose: rotation"):
        left.ik(bad, K.HOME_Q)
    with pytest.raises(ValueError, match=r"^rest_pose:"):
        left.ik(np.eye(4), K.HOME_Q, rest_pose=np.zeros(3))
    with pytest.raises(ValueError, match=r"^max_iterations:"):
        left.ik(np.eye(4), K.HOME_Q, max_iterations=-1)
    with pytest.raises(TypeError, match="unknown option"):
        left.ik(np.eye(4), K.HOME_Q, tolerance=1e-3)
    with pytest.raises(ValueError, match=r"^arm:"):
        K.panda("middle")
    with pytest.raises(ValueError, match=r"^point_world:"):
        left.point_jacobian(K.HOME_Q, 3, [0, 0])


def test_urdf_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.urdf"):
        K.Chain.from_urdf(str(tmp_path / "missing.urdf"), "a", "b")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(ValueError, match=r"bad\.urdf.*malformed"):
        K.Chain.from_urdf(str(bad), "a", "a")
    path = assets.path("robots/panda.urdf")
    with pytest.raises(ValueError, match=r"base_link.*panda\.urdf.*'panda_link9'"):
        K.Chain.from_urdf(path, "panda_link9", "panda_hand")
    with pytest.raises(ValueError, match=r"tip_link.*'nope'"):
        K.Chain.from_urdf(path, "panda_link0", "nope")
    with pytest.raises(ValueError, match="not reachable"):
        K.Chain.from_urdf(path, "panda_leftfinger", "panda_rightfinger")


def test_generic_urdf_joint_types():
    xml = """<robot name="t"><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
      <joint name="p" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-0.1" upper="0.3" effort="1" velocity="1"/></joint>
      <joint name="f" type="fixed"><parent link="b"/><child link="c"/><origin xyz="1 0 0"/></joint>
      <joint name="r" type="continuous"><parent link="c"/><child link="d"/><axis xyz="0 0 1"/></joint></robot>"""
    c = K.Chain.from_urdf_string(xml, "a", "d")
    assert c.joint_types == ["prismatic", "continuous"]
    assert c.link_names == ["a", "b", "c", "d"]
    assert np.isneginf(c.lower_limits[1]) and np.isposinf(c.upper_limits[1])
    t = c.forward([0.2, PI / 2])
    np.testing.assert_allclose(t[:3, 3], [1, 0, 0.2], atol=1e-12)
    np.testing.assert_allclose(t[:3, :3], _rot_z(PI / 2)[:3, :3], atol=1e-12)
    r = c.ik(_trans(1, 0, 0.5), [0, 0])  # prismatic limit 0.3: unreachable in z
    assert not r.converged and r.q[0] == pytest.approx(0.3) and r.position_error == pytest.approx(0.2, abs=1e-6)


def test_capsules_and_link_distance(rng):
    left, right = K.panda("left"), K.panda("right")
    caps = left.capsules()
    k = len(caps["radius"])
    assert caps["a"].shape == (k, 3) and caps["b"].shape == (k, 3) and k >= 9
    assert set(range(1, 8)) <= set(caps["link_index"].tolist())
    world = left.link_capsules(K.HOME_Q)
    poses = left.link_poses(K.HOME_Q)
    i = 3
    li = world["link_index"][i]
    np.testing.assert_allclose(world["a"][i], (poses[li] @ np.r_[caps["a"][i], 1])[:3], atol=1e-12)

    d = K.min_link_distance(left, K.HOME_Q, right, K.HOME_Q)
    assert d["distance"] > 0.3 and d["gradient_a"].shape == (7,) and d["gradient_b"].shape == (7,)
    # Gradient against finite differences at a configuration where the arms approach each other.
    qa, qb = K.HOME_Q.copy(), K.HOME_Q.copy()
    qa[0], qb[0] = -0.9, 0.9
    d = K.min_link_distance(left, qa, right, qb)
    h = 1e-6
    for k_ in range(7):
        e = np.zeros(7)
        e[k_] = h
        fd = (K.min_link_distance(left, qa + e, right, qb, False)["distance"]
              - K.min_link_distance(left, qa - e, right, qb, False)["distance"]) / (2 * h)
        assert d["gradient_a"][k_] == pytest.approx(fd, abs=1e-6)
    dist, s, t, pa, pb = K.segment_distance([0, 0, 0], [1, 0, 0], [0.5, 1, -1], [0.5, 1, 1])
    assert dist == pytest.approx(1.0) and s == pytest.approx(0.5) and t == pytest.approx(0.5)
    # Custom capsules replace the defaults.
    c2 = left.copy()
    c2.set_capsules([7], [[0, 0, 0]], [[0, 0, 0.1]], [0.05])
    assert len(c2.capsules()["radius"]) == 1 and len(left.capsules()["radius"]) == k
    with pytest.raises(ValueError):
        c2.set_capsules([42], [[0, 0, 0]], [[0, 0, 0.1]], [0.05])
