// energyaction._core.sim: Bullet scene, Panda dual-arm scene and keypose executor.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings/pose_arrays.hpp"
#include "bindings/py_args.hpp"
#include "common/types.hpp"
#include "kinematics/chain.hpp"
#include "sim/dual_panda.hpp"
#include "sim/scene.hpp"
#include "urdf/model.hpp"

namespace py = pybind11;
using namespace ea::sim;

void bind_sim_scene(py::module_& m);

namespace {

Eigen::Matrix4d mat(const Eigen::Isometry3d& t) { return t.matrix(); }

}  // namespace

void bind_sim(py::module_& m) {
  m.doc() = "Bullet (btMultiBodyDynamicsWorld) scene, dual-Panda scene, keypose executor";

  // The URDF model's enum, bound once in bind_kinematics (module.cpp binds kinematics first).
  m.attr("JointType") = py::detail::get_type_handle(typeid(JointType), /*throw_if_missing=*/true);
  py::enum_<ControlMode>(m, "ControlMode")
      .value("None_", ControlMode::None)
      .value("Position", ControlMode::Position)
      .value("Velocity", ControlMode::Velocity)
      .value("Torque", ControlMode::Torque);

  py::class_<SceneOptions>(m, "SceneOptions")
      .def(py::init<>())
      .def_readwrite("time_step", &SceneOptions::time_step)
      .def_readwrite("gravity", &SceneOptions::gravity)
      .def_readwrite("solver_iterations", &SceneOptions::solver_iterations)
      .def_readwrite("contact_erp", &SceneOptions::contact_erp)
      .def_readwrite("joint_erp", &SceneOptions::joint_erp)
      .def_readwrite("friction_erp", &SceneOptions::friction_erp)
      .def_readwrite("residual_threshold", &SceneOptions::residual_threshold)
      .def_readwrite("warmstarting_factor", &SceneOptions::warmstarting_factor)
      .def_readwrite("linear_slop", &SceneOptions::linear_slop)
      .def_readwrite("collision_margin", &SceneOptions::collision_margin)
      .def_readwrite("cone_friction", &SceneOptions::cone_friction)
      .def_readwrite("linear_damping", &SceneOptions::linear_damping)
      .def_readwrite("angular_damping", &SceneOptions::angular_damping)
      .def("validate", &SceneOptions::validate);

  py::class_<ContactParams>(m, "ContactParams")
      .def(py::init<>())
      .def_readwrite("lateral_friction", &ContactParams::lateral_friction)
      .def_readwrite("spinning_friction", &ContactParams::spinning_friction)
      .def_readwrite("rolling_friction", &ContactParams::rolling_friction)
      .def_readwrite("restitution", &ContactParams::restitution)
      .def_readwrite("contact_stiffness", &ContactParams::contact_stiffness)
      .def_readwrite("contact_damping", &ContactParams::contact_damping)
      .def_readwrite("friction_anchor", &ContactParams::friction_anchor);

  py::class_<JointControl>(m, "JointControl")
      .def_readonly("mode", &JointControl::mode)
      .def_readonly("target_position", &JointControl::target_position)
      .def_readonly("target_velocity", &JointControl::target_velocity)
      .def_readonly("position_gain", &JointControl::position_gain)
      .def_readonly("velocity_gain", &JointControl::velocity_gain)
      .def_readonly("max_force", &JointControl::max_force)
      .def_readonly("torque", &JointControl::torque);

  py::class_<Snapshot>(m, "Snapshot").def_property_readonly("time", &Snapshot::time);

  m.attr("ANY_LINK") = kAnyLink;
  m.attr("ANY_BODY") = kAnyBody;
  m.def("segmentation_id", &segmentation_id, py::arg("body_id"), py::arg("link"));
  m.def("decode_segmentation_id", &decode_segmentation_id, py::arg("segmentation_id"));

  bind_sim_scene(m);  // bind_sim_scene.cpp

  // ------------------------------------------------------------------ dual Panda
  py::class_<DualPandaOptions>(m, "DualPandaOptions")
      .def(py::init<>())
      .def_readwrite("urdf_path", &DualPandaOptions::urdf_path)
      .def_readwrite("scene", &DualPandaOptions::scene)
      .def_readwrite("with_table", &DualPandaOptions::with_table)
      .def_readwrite("table_size", &DualPandaOptions::table_size)
      .def_readwrite("table_center_xy", &DualPandaOptions::table_center_xy)
      .def_readwrite("table_contact", &DualPandaOptions::table_contact)
      .def_readwrite("home", &DualPandaOptions::home)
      .def_readwrite("arm_position_gain", &DualPandaOptions::arm_position_gain)
      .def_readwrite("arm_velocity_gain", &DualPandaOptions::arm_velocity_gain)
      .def_readwrite("gripper_force", &DualPandaOptions::gripper_force)
      .def_readwrite("gripper_position_gain", &DualPandaOptions::gripper_position_gain)
      .def_readwrite("finger_contact", &DualPandaOptions::finger_contact)
      .def_readwrite("grasp_assist", &DualPandaOptions::grasp_assist);

  py::class_<ExecutorOptions>(m, "ExecutorOptions")
      .def(py::init<>())
      .def_readwrite("cartesian", &ExecutorOptions::cartesian)
      .def_readwrite("cartesian_step", &ExecutorOptions::cartesian_step)
      .def_readwrite("velocity_scale", &ExecutorOptions::velocity_scale)
      .def_readwrite("uniform_path_timing", &ExecutorOptions::uniform_path_timing)
      .def_readwrite("min_segment_time", &ExecutorOptions::min_segment_time)
      .def_readwrite("settle_timeout", &ExecutorOptions::settle_timeout)
      .def_readwrite("settle_velocity", &ExecutorOptions::settle_velocity)
      .def_readwrite("stall_time", &ExecutorOptions::stall_time)
      .def_readwrite("rest_speed", &ExecutorOptions::rest_speed)
      .def_readwrite("joint_tolerance", &ExecutorOptions::joint_tolerance)
      .def_readwrite("position_tolerance", &ExecutorOptions::position_tolerance)
      .def_readwrite("orientation_tolerance", &ExecutorOptions::orientation_tolerance)
      .def_readwrite("gripper_timeout", &ExecutorOptions::gripper_timeout)
      .def_readwrite("gripper_settle_velocity", &ExecutorOptions::gripper_settle_velocity)
      .def_readwrite("blocked_force", &ExecutorOptions::blocked_force)
      .def_readwrite("stop_on_failure", &ExecutorOptions::stop_on_failure)
      .def_readwrite("record_every", &ExecutorOptions::record_every)
      .def_readwrite("on_record", &ExecutorOptions::on_record)  // GIL re-acquired by pybind11/functional.h
      .def_property(
          "ik_max_iterations", [](const ExecutorOptions& o) { return o.ik.max_iterations; },
          [](ExecutorOptions& o, int v) { o.ik.max_iterations = v; })
      .def_property(
          "ik_num_restarts", [](const ExecutorOptions& o) { return o.ik.num_restarts; },
          [](ExecutorOptions& o, int v) { o.ik.num_restarts = v; })
      .def_property(
          "ik_seed", [](const ExecutorOptions& o) { return o.ik.seed; }, [](ExecutorOptions& o, std::uint64_t v) { o.ik.seed = v; })
      .def_property(
          "ik_position_tolerance", [](const ExecutorOptions& o) { return o.ik.position_tolerance; },
          [](ExecutorOptions& o, double v) { o.ik.position_tolerance = v; })
      .def_property(
          "ik_orientation_tolerance", [](const ExecutorOptions& o) { return o.ik.orientation_tolerance; },
          [](ExecutorOptions& o, double v) { o.ik.orientation_tolerance = v; });

  // Executor reports: the one report type from the executor to the task (docstrings here only).
  py::class_<ArmSegmentResult>(m, "ArmSegmentResult",
                               "One arm on one keypose. status: 'reached', 'ik_failed' (unreachable), 'timeout' "
                               "(did not settle within tolerance), 'blocked' (stopped by a contact), 'not_run'.")
      .def_readonly("reached", &ArmSegmentResult::reached, "The arm reached the keypose within tolerance.")
      .def_readonly("status", &ArmSegmentResult::status, "See the class docstring.")
      .def_readonly("position_error", &ArmSegmentResult::position_error, "Final TCP position error (m).")
      .def_readonly("orientation_error", &ArmSegmentResult::orientation_error, "Final TCP orientation error (rad).")
      .def_property_readonly(
          "q_goal", [](const ArmSegmentResult& r) { return Eigen::VectorXd(r.q_goal); },
          "(7,) the IK goal of the arm's joints (rad).")
      .def("__repr__", [](const ArmSegmentResult& r) {
        return "ArmSegmentResult(status='" + r.status + "', position_error=" + std::to_string(r.position_error) + ")";
      });
  py::class_<SegmentReport>(m, "SegmentReport",
                            "One keypose: per-arm results, simulated duration (s), physics steps and their split "
                            "into the motion, the settle phase and the gripper actions; stalled: the settle phase "
                            "ended at a standstill short of the goal (ExecutorOptions.stall_time).")
      .def_property_readonly(
          "left", [](const SegmentReport& s) { return s.arms[0]; }, "ArmSegmentResult of the left arm.")
      .def_property_readonly(
          "right", [](const SegmentReport& s) { return s.arms[1]; }, "ArmSegmentResult of the right arm.")
      .def_readonly("arms", &SegmentReport::arms, "[left, right] ArmSegmentResult.")
      .def_readonly("duration", &SegmentReport::duration, "Simulated s.")
      .def_readonly("steps", &SegmentReport::steps, "Physics steps.")
      .def_readonly("move_steps", &SegmentReport::move_steps, "Steps of the motion.")
      .def_readonly("settle_steps", &SegmentReport::settle_steps, "Steps of the settle phase.")
      .def_readonly("gripper_steps", &SegmentReport::gripper_steps, "Steps of the gripper actions.")
      .def_readonly("stalled", &SegmentReport::stalled, "The settle phase ended at a standstill short of the goal.")
      .def("__repr__", [](const SegmentReport& s) {
        return "SegmentReport(left='" + s.arms[0].status + "', right='" + s.arms[1].status +
               "', steps=" + std::to_string(s.steps) + ")";
      });
  py::class_<ExecutionReport>(
      m, "ExecutionReport",
      "Result of DualPandaScene.execute_keyposes. reached / status: per arm (left, right), whether every "
      "keypose was reached, else the first failure. Arm-arm contacts: number of steps with contact, number of "
      "separate episodes, time of the first one (s since the start, -1 if none), peak normal force (N).")
      .def_property_readonly(
          "reached", [](const ExecutionReport& r) { return py::make_tuple(r.reached[0], r.reached[1]); },
          "(left, right): every keypose reached.")
      .def_property_readonly(
          "status", [](const ExecutionReport& r) { return py::make_tuple(r.status[0], r.status[1]); },
          "(left, right): 'reached' or the first failure (see ArmSegmentResult).")
      .def_readonly("keyposes_completed", &ExecutionReport::keyposes_completed, "Keyposes reached by both arms.")
      .def_readonly("duration", &ExecutionReport::duration, "Simulated s.")
      .def_readonly("steps", &ExecutionReport::steps, "Physics steps.")
      .def_readonly("arm_arm_contact_steps", &ExecutionReport::arm_arm_contact_steps, "Steps with any arm-arm contact.")
      .def_readonly("arm_arm_contact_events", &ExecutionReport::arm_arm_contact_events,
                    "Separate arm-arm contact episodes.")
      .def_readonly("first_arm_arm_contact_time", &ExecutionReport::first_arm_arm_contact_time,
                    "s since the start of the first arm-arm contact, -1 if none.")
      .def_readonly("peak_arm_arm_force", &ExecutionReport::peak_arm_arm_force, "Largest arm-arm normal force (N).")
      .def_readonly("peak_contact_force", &ExecutionReport::peak_contact_force,
                    "Largest normal force (N) on any arm link except from objects it holds.")
      .def_readonly("segments", &ExecutionReport::segments, "One SegmentReport per executed keypose.")
      .def_property_readonly(
          "trajectory",
          [](const ExecutionReport& r) {
            return r.trajectory.size() == 0 ? ea::RowMatrixXd(0, 17) : ea::RowMatrixXd(r.trajectory);
          },
          "(T, 17) with ExecutorOptions.record_every > 0: rows [t (s), left keypose (8), right keypose (8)]; else (0, 17).")
      .def_property_readonly("success", &ExecutionReport::success, "Both arms reached every keypose.")
      .def_property_readonly(
          "collided", [](const ExecutionReport& r) { return r.arm_arm_contact_steps > 0; }, "The arms touched each other.")
      .def("__repr__", [](const ExecutionReport& r) {
        return "ExecutionReport(status=('" + r.status[0] + "', '" + r.status[1] + "'), keyposes_completed=" +
               std::to_string(r.keyposes_completed) + ", steps=" + std::to_string(r.steps) +
               ", arm_arm_contact_steps=" + std::to_string(r.arm_arm_contact_steps) + ")";
      });

  py::class_<DualPandaSnapshot>(m, "DualPandaSnapshot").def_property_readonly("time", [](const DualPandaSnapshot& s) {
    return s.scene.time();
  });

  using ea::bindings::args::number;
  using ea::bindings::args::vec;
  using ea::bindings::args::id_or_none;
  py::class_<Arm>(m, "Arm", py::dynamic_attr(),
                  "Handle of one Panda of a DualPandaScene (7 arm joints, 2 fingers); from DualPandaScene.left / "
                  ".right / .arm(name). Keyposes are [p (3) m, q (4) xyzw, g] of the TCP panda_grasptarget, world "
                  "frame, g = 1 open.")
      .def_property_readonly("name", &Arm::name, "'left' or 'right'.")
      .def_property_readonly("body_id", &Arm::body_id)
      .def_property_readonly(
          "arm_joints", [](const Arm& a) { return py::tuple(py::cast(a.arm_joints())); },
          "Scene joint indices of panda_joint1..7.")
      .def_property_readonly("finger_joints", [](const Arm& a) { return py::tuple(py::cast(a.finger_joints())); })
      .def_property_readonly("hand_link", &Arm::hand_link)
      .def_property_readonly("finger_links", [](const Arm& a) { return py::tuple(py::cast(a.finger_links())); })
      .def_property_readonly("tcp_link", &Arm::tcp_link, "Link index of panda_grasptarget.")
      .def("joint_positions", &Arm::joint_positions, "(7,) rad.")
      .def("joint_velocities", &Arm::joint_velocities, "(7,) rad/s.")
      .def(
          "set_joint_positions", [](Arm& a, const py::object& q) { a.set_joint_positions(vec("q", q, 7)); }, py::arg("q"),
          "Teleport the arm joints (7,) rad; the targets follow, the gripper command is kept.")
      .def(
          "set_joint_targets",
          [](Arm& a, const py::object& q, const py::object& qd) {
            a.set_joint_targets(vec("q", q, 7), qd.is_none() ? Eigen::VectorXd::Zero(7).eval() : vec("qd", qd, 7));
          },
          py::arg("q"), py::arg("qd") = py::none(), "Position targets (7,) rad with optional feed-forward velocities (7,) rad/s.")
      .def("joint_targets", &Arm::joint_targets)
      .def("tcp_pose", [](const Arm& a) { return mat(a.tcp_pose()); }, "World pose (4, 4) of the TCP frame panda_grasptarget.")
      .def("keypose", &Arm::keypose, "Current keypose (8,) [p, q xyzw, g], g = opening / 0.0798 m clamped to [0, 1].")
      .def("gripper_opening", &Arm::gripper_opening,
           "Distance between the fingers (m; 0.0798 fully open: 0.1 mm inside the joint limits).")
      .def_property_readonly("gripper_command", &Arm::gripper_command, "Commanded opening fraction in [0, 1].")
      .def(
          "set_gripper", [](Arm& a, const py::object& g) { a.set_gripper(number("g", g)); }, py::arg("g"),
          "Command the opening fraction g in [0, 1] (1 = 0.0798 m open) with the gripper force bound.")
      .def("open_gripper", &Arm::open_gripper)
      .def("close_gripper", &Arm::close_gripper)
      .def("reset_gripper", &Arm::reset_gripper, py::arg("g"))
      .def(
          "held_object",
          [](const Arm& a, const py::object& min_force) {
            return id_or_none(a.held_object(number("min_force", min_force)));
          },
          py::arg("min_force") = 0.05,
          "Body touching both fingers with normal force > min_force (N) (not a Panda or the table), or None.")
      .def("finger_contacts", &Arm::finger_contacts, "Ids of the bodies touching either finger.")
      .def("set_grasp_assist", &Arm::set_grasp_assist, py::arg("enabled"))
      .def_property(
          "grasp_assist", &Arm::grasp_assist, [](Arm& a, bool enabled) { a.set_grasp_assist(enabled); },
          "Whether the grasp assist may weld held objects to the hand (default False).")
      .def_property_readonly("grasp_assist_active", &Arm::grasp_assist_active,
                             "True while an assist constraint holds an object.")
      .def_property_readonly(
          "assisted_object", [](const Arm& a) { return id_or_none(a.assisted_object()); },
          "Body welded by the grasp assist, or None.")
      .def_property_readonly(
          "core_chain", [](const Arm& a) { return ea::kinematics::Chain(a.chain()); },
          "A copy of the C++ chain panda_link0 -> panda_grasptarget with this arm's base pose.")
      .def("__repr__", [](const Arm& a) { return "Arm('" + a.name() + "', body_id=" + std::to_string(a.body_id()) + ")"; });

  py::class_<DualPandaScene>(m, "DualPandaScene")
      .def(py::init<const DualPandaOptions&>(), py::arg("options") = DualPandaOptions())
      .def_property_readonly("scene", py::overload_cast<>(&DualPandaScene::scene), py::return_value_policy::reference_internal)
      .def_property_readonly(
          "options", [](const DualPandaScene& d) { return DualPandaOptions(d.options()); },
          "A copy of the world's options (they are fixed at construction).")
      .def("arm", py::overload_cast<const std::string&>(&DualPandaScene::arm), py::arg("name"),
           py::return_value_policy::reference_internal)
      .def_property_readonly("table_id", &DualPandaScene::table_id)
      .def("is_arm_body", &DualPandaScene::is_arm_body, py::arg("body_id"))
      .def("reset_home", &DualPandaScene::reset_home)
      .def("step", &DualPandaScene::step, py::arg("num_steps") = 1, py::call_guard<py::gil_scoped_release>())
      .def("arm_arm_contacts", &DualPandaScene::arm_arm_contacts, py::arg("max_distance") = 0.0,
           "Contacts (sim.Contact) between the two arms within max_distance (m).")
      .def("execute_keyposes",
           [](DualPandaScene& d, const Eigen::Ref<const ea::RowMatrixXd>& keyposes, const ExecutorOptions& options) {
             py::gil_scoped_release release;
             return d.execute_keyposes(keyposes, options);
           },
           py::arg("keyposes"), py::arg("options") = ExecutorOptions())
      .def("snapshot", &DualPandaScene::snapshot)
      .def("restore", &DualPandaScene::restore, py::arg("snapshot"));
}
