"""energyaction.sim.DualPandaScene: arm handles, physical grasps, the bimanual keypose executor
(reports, unreachable keyposes, arm-arm contacts, Cartesian mode), grasp assist, snapshots."""
import numpy as np
import pytest

from energyaction import kinematics, sim

DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # TCP z pointing down, fingers closing along world y


def kp(p, g):
    return np.concatenate([p, DOWN, [g]])


def pair(d, arm, k):
    """Bimanual keypose: `arm` gets k, the other arm keeps its current keypose."""
    other = (d.right if arm == "left" else d.left).keypose()
    return np.concatenate([k, other]) if arm == "left" else np.concatenate([other, k])


@pytest.fixture
def scene():
    return sim.DualPandaScene()


def test_layout_and_arm_handles(scene):
    d = scene
    s = d.scene
    np.testing.assert_allclose(s.base_pose(d.left.body_id)[:3, 3], [0, 0.37, 0])
    np.testing.assert_allclose(s.base_pose(d.right.body_id)[:3, 3], [0, -0.37, 0])
    np.testing.assert_allclose(s.base_pose(d.right.body_id)[:3, :3], np.eye(3), atol=1e-12)
    assert d.table_id is not None
    np.testing.assert_allclose(d.left.joint_positions(), kinematics.HOME_Q, atol=1e-12)
    np.testing.assert_allclose(d.left.tcp_pose(), d.left.chain.forward(kinematics.HOME_Q), atol=1e-9)
    assert d.left.keypose().shape == (8,) and d.left.keypose()[7] == pytest.approx(1.0)
    assert d.keyposes().shape == (16,)
    assert d.left.held_object() is None
    assert not d.left.grasp_assist
    with pytest.raises(ValueError, match="^arm"):
        d.arm("middle")
    with pytest.raises(ValueError, match="^q"):
        d.left.set_joint_targets(np.zeros(6))
    with pytest.raises(ValueError, match="^g"):
        d.left.set_gripper(1.5)


def test_joint_targets_and_gripper(scene):
    d = scene
    q = np.array([0.3, -0.4, 0.2, -2.0, 0.1, 1.8, 0.5])
    d.left.set_joint_targets(q)
    d.right.close_gripper()
    d.step(720)
    np.testing.assert_allclose(d.left.joint_positions(), q, atol=2e-3)
    assert d.right.gripper_opening() < 1e-3
    d.right.set_gripper(0.5)
    d.step(240)
    assert d.right.gripper_opening() == pytest.approx(0.0399, abs=1e-3)


@pytest.mark.parametrize("arm,x,y", [("left", 0.5, 0.3), ("right", 0.45, -0.25)])
def test_each_arm_grasps_lifts_and_holds_a_cube(scene, arm, x, y):
    d = scene
    s = d.scene
    cube = s.add_box((0.05, 0.05, 0.05), (x, y, 0.025))
    d.step(24)
    seq = [pair(d, arm, kp([x, y, z], g)) for z, g in ((0.15, 1), (0.025, 1), (0.025, 0), (0.225, 0))]
    report = d.execute_keyposes(np.stack(seq))
    assert report.success, report.status
    a = d.arm(arm)
    assert a.held_object() == cube
    assert s.base_pose(cube)[2, 3] > 0.025 + 0.19
    rel0 = np.linalg.inv(a.tcp_pose()) @ s.base_pose(cube)
    d.step(480)  # hold 2 s
    rel1 = np.linalg.inv(a.tcp_pose()) @ s.base_pose(cube)
    assert np.linalg.norm(rel1[:3, 3] - rel0[:3, 3]) < 5e-3
    assert s.constraint_ids() == []  # frictional grasp, no assist
    assert not a.grasp_assist_active


def test_grasp_assist_is_explicit():
    d = sim.DualPandaScene(grasp_assist=True)
    assert d.left.grasp_assist
    cube = d.scene.add_box((0.05, 0.05, 0.05), (0.5, 0.3, 0.025))
    d.step(24)
    seq = [pair(d, "left", kp([0.5, 0.3, z], g)) for z, g in ((0.1, 1), (0.025, 1), (0.025, 0), (0.2, 0))]
    d.execute_keyposes(np.stack(seq))
    assert d.left.grasp_assist_active and d.left.assisted_object == cube
    d.left.open_gripper()
    assert not d.left.grasp_assist_active and d.scene.constraint_ids() == []


def test_unreachable_keypose_is_reported(scene):
    d = scene
    report = d.execute_keyposes(pair(d, "left", kp([2.0, 0.37, 0.3], 1)))
    assert not report.success
    assert report.status == ("ik_failed", "reached")
    seg = report.segments[0]
    assert seg.left.status == "ik_failed" and not seg.left.reached
    assert seg.left.position_error > 1.0
    assert seg.right.reached
    assert seg.arms[0].status == "ik_failed" and seg.left.q_goal.shape == (7,)
    # the bound C++ report is the API: tuples per arm, no trajectory unless recorded, no contact here
    assert isinstance(report, sim.ExecutionReport) and isinstance(seg, sim.SegmentReport)
    assert report.trajectory.shape == (0, 17) and not report.collided and report.arm_arm_contact_steps == 0
    assert "ik_failed" in repr(report) and "ik_failed" in repr(seg)
    np.testing.assert_allclose(d.left.joint_positions(), kinematics.HOME_Q, atol=5e-3)  # held still
    with pytest.raises(ValueError, match="^keyposes"):
        d.execute_keyposes(np.zeros((2, 15)))
    with pytest.raises(ValueError, match="^keyposes"):
        d.execute_keyposes(np.concatenate([kp([0.5, 0.3, 0.2], 2.0), kp([0.5, -0.3, 0.2], 1)]))
    with pytest.raises(TypeError, match="unexpected executor option"):
        d.execute_keyposes(d.keyposes(), speed=2)


def test_arm_arm_contact_is_detected(scene):
    d = scene
    both = np.concatenate([kp([0.45, 0.0, 0.3], 1), kp([0.45, 0.0, 0.3], 1)])
    report = d.execute_keyposes(both)
    assert report.collided
    assert report.arm_arm_contact_steps > 0 and report.arm_arm_contact_events >= 1
    assert report.first_arm_arm_contact_time > 0
    assert report.peak_arm_arm_force > 0 and report.peak_contact_force >= report.peak_arm_arm_force
    assert "blocked" in report.status
    assert len(d.arm_arm_contacts(0.001)) > 0
    apart = sim.DualPandaScene().execute_keyposes(np.concatenate([kp([0.45, 0.25, 0.3], 1), kp([0.45, -0.25, 0.3], 1)]))
    assert apart.success and not apart.collided and apart.first_arm_arm_contact_time == -1


def test_stalled_arm_ends_the_settle_phase_with_the_same_outcome():
    """An arm pressing into the table stops short of its keypose: with stall_time (default 0.1 s) the
    settle phase ends once everything is at rest instead of running to settle_timeout, and the
    outcome (status, TCP error) is the one of the full wait (stall_time=0)."""
    into_table = kp([0.5, 0.3, -0.03], 1)
    reports = {}
    for stall in (0.1, 0.0):
        d = sim.DualPandaScene()
        reports[stall] = d.execute_keyposes(pair(d, "left", into_table), cartesian=True, stall_time=stall)
    fast, full = reports[0.1].segments[0], reports[0.0].segments[0]
    settle_max = int(np.ceil(2.0 * 240))
    assert full.settle_steps == settle_max and not full.stalled
    assert fast.stalled and fast.settle_steps < settle_max // 4
    assert fast.steps == fast.move_steps + fast.settle_steps + fast.gripper_steps
    assert fast.left.status == full.left.status and fast.left.status in ("blocked", "timeout")
    assert abs(fast.left.position_error - full.left.position_error) < 2e-3
    assert fast.right.reached and full.right.reached
    with pytest.raises(ValueError, match="^stall_time"):
        sim.DualPandaScene().execute_keyposes(np.concatenate([into_table, into_table]), stall_time=-1)


@pytest.mark.parametrize("goal", [[0.45, 0.3, 0.35], [0.35, 0.45, 0.2]])
def test_cartesian_paths_time_each_interval_by_its_own_joints(goal):
    """Per-interval timing (default) is shorter than uniform waypoint timing (the reference) on
    paths whose joint motion is uneven, and the TCP still reaches the goal on the straight line."""
    steps = {}
    for uniform in (True, False):
        d = sim.DualPandaScene()
        a = d.left.tcp_pose()[:3, 3]
        r = d.execute_keyposes(pair(d, "left", kp(goal, 1)), cartesian=True, uniform_path_timing=uniform,
                               record_every=2)
        assert r.success
        p, b = r.trajectory[:, 1:4], np.asarray(goal)
        s = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        assert np.max(np.linalg.norm(p - (a + s[:, None] * (b - a)), axis=1)) < 0.01
        steps[uniform] = r.segments[0].move_steps
    assert steps[False] < 0.95 * steps[True], steps


def test_synchronised_arrival_and_cartesian_line(scene):
    d = scene
    goal_l, goal_r = np.array([0.6, 0.1, 0.15]), np.array([0.35, -0.37, 0.42])
    start_l, start_r = d.left.tcp_pose()[:3, 3], d.right.tcp_pose()[:3, 3]
    report = d.execute_keyposes(np.concatenate([kp(goal_l, 1), kp(goal_r, 1)]), record_every=1)
    assert report.success
    traj = report.trajectory
    assert traj.shape[1] == 17 and traj.shape[0] == report.steps + 1

    def arrival(cols, start, goal):
        far = np.linalg.norm(traj[:, cols] - goal, axis=1) > 0.1 * np.linalg.norm(start - goal)
        return traj[np.argmin(far), 0]

    t_l, t_r = arrival(slice(1, 4), start_l, goal_l), arrival(slice(9, 12), start_r, goal_r)
    assert abs(t_l - t_r) < 0.15 * report.segments[0].duration
    # Cartesian: the TCP stays on the straight segment.
    a, b = d.left.tcp_pose()[:3, 3], np.array([0.45, 0.3, 0.35])
    line = d.execute_keyposes(pair(d, "left", kp(b, 1)), cartesian=True, record_every=2)
    assert line.success
    p = line.trajectory[:, 1:4]
    s = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    assert np.max(np.linalg.norm(p - (a + s[:, None] * (b - a)), axis=1)) < 0.01


def test_episode_snapshot_reproduces_bit_for_bit():
    def build():
        d = sim.DualPandaScene()
        d.scene.add_box((0.05, 0.05, 0.05), (0.5, 0.3, 0.025))
        d.scene.add_cylinder(0.03, 0.1, (0.5, -0.3, 0.05))
        d.step(10)
        return d

    seq = np.stack([np.concatenate([kp([0.5, 0.3, 0.1], 1), kp([0.5, -0.3, 0.2], 1)]),
                    np.concatenate([kp([0.5, 0.3, 0.025], 1), kp([0.5, -0.3, 0.2], 0)]),
                    np.concatenate([kp([0.5, 0.3, 0.025], 0), kp([0.4, -0.2, 0.3], 0)]),
                    np.concatenate([kp([0.5, 0.3, 0.2], 0), kp([0.4, -0.2, 0.3], 1)])])
    a, b = build(), build()
    a.execute_keyposes(seq[:2])
    b.execute_keyposes(seq[:2])
    assert np.array_equal(a.scene.state_vector(), b.scene.state_vector())
    snap = a.snapshot()
    r1 = a.execute_keyposes(seq[2:])
    end = a.scene.state_vector()
    a.restore(snap)
    r2 = a.execute_keyposes(seq[2:])
    assert np.array_equal(a.scene.state_vector(), end)
    assert r1.steps == r2.steps and r1.peak_contact_force == r2.peak_contact_force
