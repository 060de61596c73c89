"""energyaction.sim.Scene: loading, kinematics vs the kinematics module, control, contacts,
determinism, snapshots, argument errors."""
import numpy as np
import pytest

from energyaction import assets, kinematics, sim

PANDA = assets.path("robots/panda.urdf")
TEST_DIR = assets.path("test/arm3.urdf").rsplit("/", 1)[0]


def table(scene):
    return scene.add_box((1.0, 1.0, 0.1), (0.0, 0.0, -0.05), mass=0.0, name="table")


def test_panda_joints_limits_and_links():
    s = sim.Scene()
    b = s.load_urdf(PANDA, fixed_base=True)
    names = s.joint_names(b)
    assert names == [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"]
    lo = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
    hi = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
    for j in range(7):
        info = s.joint_info(b, j)
        assert info.type == "revolute"
        assert info.lower_limit == pytest.approx(lo[j])
        assert info.upper_limit == pytest.approx(hi[j])
    assert s.joint_info(b, "panda_finger_joint1").type == "prismatic"
    assert s.joint_info(b, "panda_finger_joint2").upper_limit == pytest.approx(0.04)
    links = s.link_names(b)
    for name in ["panda_link0", "panda_link7", "panda_link8", "panda_hand", "panda_leftfinger",
                 "panda_rightfinger", "panda_grasptarget"]:
        assert name in links
    assert links[0] == "panda_link0"
    assert s.link_index(b, "panda_hand") == links.index("panda_hand") - 1


def test_link_poses_equal_kinematics_fk(rng):
    s = sim.Scene()
    base = kinematics.dual_arm_base_pose("right")
    b = s.load_urdf(PANDA, position=base[:3, 3], fixed_base=True)
    chain = kinematics.panda("right")
    for _ in range(20):
        q = chain.random_configuration(int(rng.integers(1 << 30)))
        s.set_joint_positions(b, np.concatenate([q, [0.02, 0.02]]))
        fk = chain.link_poses(q)
        for name, pose in zip(chain.link_names, fk):
            np.testing.assert_allclose(s.link_pose(b, name), pose, atol=1e-6)
        np.testing.assert_allclose(s.link_pose(b, "panda_grasptarget"), chain.forward(q), atol=1e-6)


def test_missing_and_malformed_urdf_errors(tmp_path):
    s = sim.Scene()
    with pytest.raises(FileNotFoundError, match="nope.urdf"):
        s.load_urdf(str(tmp_path / "nope.urdf"))
    with pytest.raises(ValueError, match=r"malformed\.urdf.*malformed XML"):
        s.load_urdf(f"{TEST_DIR}/malformed.urdf")
    with pytest.raises(ValueError, match=r"bad_joint\.urdf.*invalid URDF"):
        s.load_urdf(f"{TEST_DIR}/bad_joint.urdf")
    bad = tmp_path / "floating.urdf"
    bad.write_text('<robot name="r"><link name="a"/><link name="b"/>'
                   '<joint name="j" type="floating"><parent link="a"/><child link="b"/></joint></robot>')
    with pytest.raises(ValueError, match=r"floating\.urdf.*unsupported type"):
        s.load_urdf(str(bad))
    assert s.num_bodies == 0


def test_argument_errors_name_the_argument():
    s = sim.Scene()
    with pytest.raises(ValueError, match="^size"):
        s.add_box((0.1, 0.1), (0, 0, 0))
    with pytest.raises(ValueError, match="^size"):
        s.add_box((0.1, -0.1, 0.1), (0, 0, 0))
    with pytest.raises(ValueError, match="^position"):
        s.add_sphere(0.1, (0, np.nan, 0))
    with pytest.raises(ValueError, match="^orientation"):
        s.add_sphere(0.1, (0, 0, 0), (0, 0, 0, 0))
    with pytest.raises(ValueError, match="^mass"):
        s.add_sphere(0.1, (0, 0, 0), mass=-1)
    with pytest.raises(ValueError, match="^lateral_friction"):
        s.add_sphere(0.1, (0, 0, 0), lateral_friction=-0.5)
    with pytest.raises(ValueError, match="^time_step"):
        sim.Scene(time_step=0.0)
    b = s.load_urdf(PANDA, fixed_base=True)
    with pytest.raises(ValueError, match="^positions"):
        s.set_joint_positions(b, np.zeros(3))
    with pytest.raises(ValueError, match="^targets"):
        s.set_joint_position_targets(b, [0.0, np.inf], joints=[0, 1])
    with pytest.raises(ValueError, match="^joint_name"):
        s.joint_index(b, "no_such_joint")
    with pytest.raises(ValueError, match="^body_id"):
        s.joint_positions(99)
    with pytest.raises(ValueError, match="^position_gains"):
        s.set_joint_position_targets(b, 0.0, joints=[0], position_gains=2.0)


def test_joint_control_modes():
    s = sim.Scene()
    b = s.load_urdf(PANDA, fixed_base=True)
    q_target = np.array([0.4, -0.3, 0.2, -2.0, 0.3, 1.9, 0.5])
    s.set_joint_position_targets(b, q_target, joints=range(7), max_forces=[87] * 4 + [12] * 3, position_gains=0.3)
    s.step(720)
    np.testing.assert_allclose(s.joint_positions(b)[:7], q_target, atol=2e-3)
    assert s.joint_control(b, 0)["mode"] == "position"
    s.set_joint_velocity_targets(b, 0.5, joints=["panda_joint7"], max_forces=12.0)
    s.step(120)
    assert s.joint_velocities(b)[6] == pytest.approx(0.5, abs=1e-3)
    assert abs(s.joint_motor_forces(b)[1]) > 1.0  # joint 2 holds the arm against gravity
    s.disable_joint_control(b, joints=[6])
    assert s.joint_control(b, "panda_joint7")["mode"] == "none"


def test_resting_objects_drift_less_than_1mm_in_10s():
    s = sim.Scene()
    table(s)
    ids = [s.add_box((0.05, 0.05, 0.05), (0.1, 0.0, 0.025)),
           s.add_cylinder(0.03, 0.1, (-0.1, 0.1, 0.05), mass=0.2),
           s.add_sphere(0.03, (0.2, -0.2, 0.03)),
           s.add_capsule(0.02, 0.08, (-0.2, -0.2, 0.02), (0.7071068, 0, 0, 0.7071068))]
    s.step(24)
    start = [s.base_pose(i)[:3, 3] for i in ids]
    s.step(2400)
    for i, p0 in zip(ids, start):
        assert np.linalg.norm(s.base_pose(i)[:3, 3] - p0) < 1e-3, s.body_name(i)


def test_contacts_report_bodies_links_normals_and_forces():
    s = sim.Scene()
    t = table(s)
    box = s.add_box((0.1, 0.1, 0.1), (0.0, 0.0, 0.05), mass=0.5)
    s.step(60)
    cps = s.contacts(box, t)
    assert len(cps) >= 3
    assert all(c.body_a == box and c.body_b == t and c.link_a == -1 for c in cps)
    np.testing.assert_allclose([c.normal_on_b for c in cps], [[0, 0, 1]] * len(cps), atol=1e-6)
    assert sum(c.normal_force for c in cps) == pytest.approx(0.5 * 9.81, rel=0.01)
    assert s.in_contact(box, t)
    assert s.contacts(t, box)[0].normal_on_b[2] == pytest.approx(-1.0)
    assert len(s.contacts(box, t, link_a=-1, link_b="base")) == len(cps)  # links by index or name
    with pytest.raises(ValueError, match="^link_a"):
        s.contacts(link_a="base")


def _script(s, arm):
    for i in range(400):
        if i % 40 == 0:
            s.set_joint_position_targets(arm, np.array([0.3 * np.sin(i / 50), -0.5, 0.1, -2.0, 0.0, 1.8, 0.4]),
                                         joints=range(7))
        s.step()


def _world():
    s = sim.Scene()
    table(s)
    arm = s.load_urdf(PANDA, position=(0, 0, 0), fixed_base=True)
    s.add_box((0.05, 0.05, 0.05), (0.45, 0.0, 0.025))
    s.add_cylinder(0.03, 0.1, (0.4, 0.2, 0.05))
    s.add_sphere(0.03, (0.3, -0.2, 0.2))
    return s, arm


def test_determinism_and_snapshot_restore():
    a, arm_a = _world()
    b, arm_b = _world()
    _script(a, arm_a)
    _script(b, arm_b)
    assert np.array_equal(a.state_vector(), b.state_vector())
    snap = a.snapshot()
    assert snap.time == pytest.approx(400 / 240)
    _script(a, arm_a)
    first = a.state_vector()
    a.set_joint_torques(arm_a, np.full(9, 5.0))
    a.step(100)
    a.restore(snap)
    _script(a, arm_a)
    assert np.array_equal(a.state_vector(), first)
    with pytest.raises(ValueError, match="snapshot"):
        a.restore("not a snapshot")


def test_segmentation_ids_and_visual_instances():
    s = sim.Scene()
    b = s.load_urdf(PANDA, fixed_base=True)
    box = s.add_box((0.1, 0.1, 0.1), (0.5, 0, 0.05), rgba=(0, 1, 0, 1))
    assert sim.segmentation_id(box, -1) == box * 1024
    assert sim.decode_segmentation_id(sim.segmentation_id(b, 3)) == (b, 3)
    assert sim.decode_segmentation_id(sim.BACKGROUND_ID) == (-1, -1)
    vis = s.visual_instances()
    ids = {v["segmentation_id"] for v in vis}
    assert sim.segmentation_id(b, s.link_index(b, "panda_hand")) in ids
    last = vis[-1]
    assert last["type"] == "box" and last["segmentation_id"] == box * 1024
    np.testing.assert_allclose(last["rgba"], [0, 1, 0, 1])
    np.testing.assert_allclose(last["world_from_shape"][:3, 3], [0.5, 0, 0.05])


def test_drawer_and_door_articulate():
    s = sim.Scene()
    drawer = s.load_object("drawer", position=(0.6, 0.0, 0.0))
    door = s.load_object("door", position=(0.6, 0.8, 0.0))
    assert s.joint_info(drawer, 0).type == "prismatic"
    assert s.joint_info(door, "door_hinge").type == "revolute"
    s.set_joint_velocity_targets(drawer, 0.3, max_forces=20.0)
    s.set_joint_velocity_targets(door, 0.8, max_forces=20.0)
    s.step(480)
    assert s.joint_positions(drawer)[0] == pytest.approx(0.22, abs=2e-3)  # stops at the limit
    assert s.joint_positions(door)[0] == pytest.approx(1.6, abs=5e-3)


def test_contact_params_and_constraints():
    s = sim.Scene()
    b = s.load_urdf(PANDA, fixed_base=True)
    s.set_contact_params(b, "panda_leftfinger", lateral_friction=1.2, contact_stiffness=3e4, contact_damping=1e3)
    p = s.contact_params(b, "panda_leftfinger")
    assert p["lateral_friction"] == 1.2 and p["contact_stiffness"] == 3e4
    assert s.contact_params(b, "panda_rightfinger")["lateral_friction"] == 0.5
    s.set_joint_position_targets(b, kinematics.HOME_Q, joints=range(7))
    s.set_joint_positions(b, np.concatenate([kinematics.HOME_Q, [0.04, 0.04]]))
    box = s.add_box((0.04, 0.04, 0.04), s.link_pose(b, "panda_hand")[:3, 3] + [0, 0, 0.2])
    c = s.add_fixed_constraint(b, "panda_hand", box, -1)
    assert s.constraint_ids() == [c]
    s.step(240)
    assert s.base_pose(box)[2, 3] > 0.6  # held up against gravity (the hand is at z = 0.59)
    s.remove_body(box)
    assert s.constraint_ids() == []


def test_scene_is_the_bound_cpp_scene_with_names_broadcasting_and_python_extras(tmp_path):
    """sim.Scene is _core.sim.Scene itself (docstrings once, in C++); links and joints by index or
    name, scalars broadcast per joint, keyword options / contact parameters checked; the Python-only
    methods (load_object, cameras) are on the bound class, so the dual-Panda world's scene has them."""
    from energyaction import _core
    assert sim.Scene is _core.sim.Scene and sim.Contact is _core.sim.Contact
    assert "FileNotFoundError" in sim.Scene.load_urdf.__doc__ and "by index or name" in sim.Scene.__doc__
    s = sim.Scene(time_step=1 / 480, gravity=(0, 0, -9.81))
    assert s.time_step == pytest.approx(1 / 480) and s.core is s and "Scene(bodies=0" in repr(s)
    b = s.load_urdf(PANDA, fixed_base=True)
    info = s.joint_info(b, "panda_joint4")
    assert info.index == 3 and s.joint_index(b, "panda_joint4") == 3 and isinstance(info, sim.JointInfo)
    assert s.link_index(b, "panda_hand") == s.link_index(b, s.link_index(b, "panda_hand"))
    np.testing.assert_array_equal(s.link_pose(b, "panda_hand"), s.link_pose(b, s.link_index(b, "panda_hand")))
    s.set_joint_position_targets(b, 0.1, joints=["panda_joint1", 2], max_forces=50.0)
    assert s.joint_control(b, "panda_joint1")["target_position"] == pytest.approx(0.1)
    assert s.joint_control(b, 2)["max_force"] == pytest.approx(50.0)
    s.set_contact_params(b, "panda_hand", lateral_friction=0.9)
    assert s.contact_params(b, "panda_hand")["lateral_friction"] == pytest.approx(0.9)
    assert s.find_body("nothing") is None
    with pytest.raises(TypeError, match="unexpected scene option 'time_stepp'"):
        sim.Scene(time_stepp=0.01)
    with pytest.raises(TypeError, match="unexpected contact parameter 'friction'"):
        s.add_box((0.1, 0.1, 0.1), (0.5, 0, 0.05), friction=0.3)
    with pytest.raises(ValueError, match="^link: expected a link index or name"):
        s.link_pose(b, 1.5)
    with pytest.raises(ValueError, match="^link"):
        s.link_pose(b, 99)
    with pytest.raises(ValueError, match="^radius: expected a number"):
        s.add_sphere("big", (0, 0, 0))
    with pytest.raises(FileNotFoundError, match="^mesh_path"):
        s.add_mesh(tmp_path / "none.obj", (0, 0, 0))
    with pytest.raises(ValueError, match="^num_steps"):
        s.step(-1)
    with pytest.raises(ValueError, match="^snapshot"):
        s.restore("not a snapshot")
    assert hasattr(sim.DualPandaScene().scene, "render") and callable(sim.Scene.load_object)


def test_arm_is_the_bound_cpp_arm():
    """sim.Arm is the C++ arm handle (docstrings in C++), with the Python-only chain property; its
    chain equals kinematics.panda's; argument errors name the argument; -1 ids come back as None."""
    from energyaction import _core
    d = sim.DualPandaScene()
    assert sim.Arm is _core.sim.Arm and isinstance(d.left, sim.Arm) and d.arm("right") is d.right
    assert "TCP" in sim.Arm.tcp_pose.__doc__ and repr(d.left).startswith("Arm('left'")
    assert isinstance(d.left.arm_joints, tuple) and len(d.left.arm_joints) == 7
    q = kinematics.HOME_Q + 0.1
    np.testing.assert_allclose(d.left.chain.forward(q), kinematics.panda("left").forward(q), atol=1e-12)
    assert d.left.chain is d.left.chain
    assert d.left.held_object() is None and d.left.assisted_object is None
    d.left.grasp_assist = True
    assert d.left.grasp_assist
    with pytest.raises(ValueError, match="^q: expected shape"):
        d.left.set_joint_positions(np.zeros(6))
    with pytest.raises(ValueError, match="^g: expected a number"):
        d.left.set_gripper("open")
