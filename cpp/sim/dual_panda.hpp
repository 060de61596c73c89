#pragma once
/// Two Franka Pandas on a table (docs/design.md §2/§6) with arm handles and the bimanual keypose executor.
///
/// Layout: table top at z = 0; arm bases at (0, +0.37, 0) ("left") and (0, -0.37, 0) ("right"),
/// both facing +x. Keyposes per arm are [p(3) m, q(4) xyzw, g] of the TCP frame panda_grasptarget in
/// the world, g = 1 open, g = 0 closed; a bimanual keypose is [a_left; a_right] (16).
///
/// Gripper: both finger joints position-controlled to the same target g * 0.0399 m (fully open stays
/// 0.1 mm inside the joint limit so that the limit constraint is inactive) with force bound
/// gripper_force (N per finger) and a gear constraint (ratio -1) keeping them symmetric. Grasps are
/// physical (finger contacts with friction). The optional grasp assist (off by default) welds an
/// object touching both fingers to panda_hand while the gripper is commanded closed; it is released
/// when the gripper opens and is reported by Arm::grasp_assist_active().
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/types.hpp"
#include "kinematics/chain.hpp"
#include "sim/scene.hpp"

namespace ea::sim {

/// Settings of DualPandaScene.
struct DualPandaOptions {
  std::string urdf_path;               ///< panda.urdf; empty = <EA_SOURCE_DIR>/scenes/robots/panda.urdf
  SceneOptions scene;                  ///< physics settings
  bool with_table = true;
  Eigen::Vector3d table_size = Eigen::Vector3d(1.4, 1.8, 0.05);    ///< m, full extents; top at z = 0
  Eigen::Vector2d table_center_xy = Eigen::Vector2d(0.4, 0.0);     ///< m
  ContactParams table_contact;                                     ///< default lateral friction 0.5
  Eigen::Matrix<double, 7, 1> home = kinematics::panda_home_q();    ///< rad
  double arm_position_gain = 0.3;      ///< motor position gain of the arm joints (see Scene motor model)
  double arm_velocity_gain = 1.0;
  double gripper_force = 40.0;         ///< N, force bound per finger
  double gripper_position_gain = 0.2;
  ContactParams finger_contact = default_finger_contact();  ///< facts.md finger settings
  bool grasp_assist = false;           ///< weld held objects to the hand (see header); off by default
  /// Lateral friction 1.0, spinning 0.1, stiffness 3e4 N/m, damping 1e3 N·s/m, friction anchor.
  static ContactParams default_finger_contact();
};

class DualPandaScene;

/// Handle of one arm (7 arm joints + 2 finger joints of one Panda body).
class Arm {
 public:
  Arm() = default;
  const std::string& name() const { return name_; }  ///< "left" or "right"
  int body_id() const { return body_id_; }
  /// panda_link0 -> panda_grasptarget chain with this arm's base pose.
  const kinematics::Chain& chain() const { return *chain_; }
  /// Scene joint indices of the 7 arm joints and the 2 finger joints.
  const std::array<int, 7>& arm_joints() const { return arm_joints_; }
  const std::array<int, 2>& finger_joints() const { return finger_joints_; }
  /// Link indices of panda_hand, panda_leftfinger, panda_rightfinger, panda_grasptarget.
  int hand_link() const { return hand_link_; }
  const std::array<int, 2>& finger_links() const { return finger_links_; }
  int tcp_link() const { return tcp_link_; }

  Eigen::Matrix<double, 7, 1> joint_positions() const;   ///< rad
  Eigen::Matrix<double, 7, 1> joint_velocities() const;  ///< rad/s
  /// Teleports the arm joints (targets follow).
  void set_joint_positions(const Eigen::Matrix<double, 7, 1>& q);
  /// Position targets of the arm joints (rad), optional feed-forward velocities (rad/s).
  void set_joint_targets(const Eigen::Matrix<double, 7, 1>& q,
                         const Eigen::Matrix<double, 7, 1>& qd = Eigen::Matrix<double, 7, 1>::Zero());
  Eigen::Matrix<double, 7, 1> joint_targets() const;
  /// TCP (panda_grasptarget) world pose from the simulation.
  Eigen::Isometry3d tcp_pose() const;
  /// Current keypose [p, q xyzw, g] with g = gripper opening / 0.0798 m, clamped to [0, 1] (8).
  Eigen::Matrix<double, 8, 1> keypose() const;

  /// Finger distance (m, 0..0.0798 when commanded) = sum of both finger joint positions.
  double gripper_opening() const;
  /// Commanded opening fraction g in [0, 1] (1 = open, 0.0798 m).
  double gripper_command() const { return gripper_command_; }
  /// Commands the fingers to g * 0.0399 m each (g in [0, 1]) with the gripper force bound.
  void set_gripper(double g);
  void open_gripper() { set_gripper(1.0); }
  void close_gripper() { set_gripper(0.0); }
  /// Teleports both fingers to g * 0.0399 m and commands that opening.
  void reset_gripper(double g);

  /// Body held by this gripper: touches both fingers with normal force > min_force (N) and is not a
  /// Panda or the table; -1 if none. With several, the one with the largest total force.
  int held_object(double min_force = 0.05) const;
  /// Bodies touching either finger (ids, ascending).
  std::vector<int> finger_contacts() const;

  void set_grasp_assist(bool enabled);
  bool grasp_assist() const { return grasp_assist_; }
  /// True while an assist constraint holds an object (id in assisted_object()).
  bool grasp_assist_active() const { return assist_constraint_ >= 0; }
  int assisted_object() const { return assist_object_; }

 private:
  friend class DualPandaScene;

  void update_assist();
  DualPandaScene* owner_ = nullptr;
  std::string name_;
  int body_id_ = -1;
  std::shared_ptr<kinematics::Chain> chain_;
  std::array<int, 7> arm_joints_{};
  std::array<int, 2> finger_joints_{};
  std::array<int, 2> finger_links_{};
  int hand_link_ = -1, tcp_link_ = -1;
  double gripper_command_ = 1.0;
  bool grasp_assist_ = false;
  int assist_constraint_ = -1, assist_object_ = -1;
};

/// Options of DualPandaScene::execute_keyposes.
struct ExecutorOptions {
  bool cartesian = false;            ///< straight-line TCP segments (IK along the line) instead of joint-space
  double cartesian_step = 0.01;      ///< m between IK waypoints in Cartesian mode (and 0.05 rad of rotation)
  double velocity_scale = 0.5;       ///< fraction of the joint velocity limits used at the profile peak
  /// Timing along a multi-waypoint (Cartesian) path: false (default) gives each waypoint interval
  /// the time its fastest joint needs at the velocity limit, so joints never exceed the limit and
  /// easy stretches are not slowed down by the hardest one; true spaces the waypoints uniformly in
  /// time, with the duration set by the hardest interval (the reference behaviour).
  bool uniform_path_timing = false;
  double min_segment_time = 0.2;     ///< s, shortest motion
  double settle_timeout = 2.0;       ///< s allowed after the planned duration to settle at the goal
  double settle_velocity = 0.02;     ///< rad/s, joint speed below which an arm counts as settled
  /// s; > 0: the settle phase also ends once everything has been at rest this long without the arms
  /// settling at the goal (blocked by contact or pressing into an object: every arm joint slower
  /// than settle_velocity, every other movable body slower than rest_speed). Outcomes are judged as
  /// before (TCP tolerances); this only skips simulating a standstill until settle_timeout.
  /// 0 = wait until settle_timeout (the reference behaviour).
  double stall_time = 0.1;
  double rest_speed = 0.05;          ///< m/s (and rad/s) of the other bodies (base and joints) for stall_time
  double joint_tolerance = 0.01;     ///< rad, |q - q_goal|_inf to count as settled
  double position_tolerance = 0.01;  ///< m, TCP position error to count as reached
  double orientation_tolerance = 0.05;  ///< rad, TCP orientation error to count as reached
  double gripper_timeout = 1.5;      ///< s allowed for a gripper action to settle
  double gripper_settle_velocity = 0.002;  ///< m/s, finger speed below which the gripper is settled
  double blocked_force = 5.0;        ///< N, contact force on an arm (not a held object) that marks "blocked"
  bool stop_on_failure = true;       ///< stop after the first keypose an arm fails to reach
  int record_every = 0;              ///< > 0: sample ExecutionReport::trajectory every this many steps
  /// With record_every > 0: called after each trajectory sample with the simulated time (s) since the
  /// start of the call (viewers, video frames). It may read the scene (poses, rendering) but must
  /// not step or modify it; an exception it throws ends execute_keyposes.
  std::function<void(double)> on_record;
  kinematics::IkOptions ik = default_ik();  ///< IK settings (warm start = current joints)
  /// position 1e-4 m, orientation 1e-3 rad, 300 iterations, 8 seeded restarts.
  static kinematics::IkOptions default_ik();
};

/// Result of one arm on one keypose.
struct ArmSegmentResult {
  bool reached = false;
  /// "reached", "ik_failed" (unreachable keypose), "timeout" (did not settle), "blocked" (stopped by contact),
  /// "not_run" (an earlier failure stopped execution).
  std::string status = "not_run";
  double position_error = 0.0;     ///< m, TCP vs keypose at the end
  double orientation_error = 0.0;  ///< rad
  Eigen::Matrix<double, 7, 1> q_goal = Eigen::Matrix<double, 7, 1>::Zero();  ///< IK solution (rad)
};

/// One keypose of the sequence.
struct SegmentReport {
  std::array<ArmSegmentResult, 2> arms;  ///< left, right
  double duration = 0.0;                 ///< s of simulated time
  std::int64_t steps = 0;
  std::int64_t move_steps = 0;           ///< steps of the planned motion
  std::int64_t settle_steps = 0;         ///< steps of the settle phase
  std::int64_t gripper_steps = 0;        ///< steps of the gripper actions
  bool stalled = false;                  ///< the settle phase ended at a standstill (see stall_time)
};

/// Report of DualPandaScene::execute_keyposes.
struct ExecutionReport {
  std::array<bool, 2> reached{{false, false}};  ///< every keypose reached, per arm (left, right)
  std::array<std::string, 2> status{{"not_run", "not_run"}};  ///< first failure per arm, or "reached"
  int keyposes_completed = 0;     ///< keyposes reached by both arms
  double duration = 0.0;          ///< s of simulated time
  std::int64_t steps = 0;
  int arm_arm_contact_steps = 0;  ///< steps with any left-right arm contact
  int arm_arm_contact_events = 0; ///< number of separate contact episodes
  double first_arm_arm_contact_time = -1.0;  ///< s since the start, -1 if none
  double peak_arm_arm_force = 0.0;           ///< N, largest arm-arm normal force
  double peak_contact_force = 0.0;           ///< N, largest normal force on any arm link
  std::vector<SegmentReport> segments;
  /// With ExecutorOptions::record_every > 0: rows [t (s since start), left keypose (8), right keypose (8)].
  RowMatrixXd trajectory;
  bool success() const { return reached[0] && reached[1]; }
};

/// Full state of a DualPandaScene (scene + gripper commands + grasp-assist state).
struct DualPandaSnapshot {
  Snapshot scene;
  std::array<double, 2> gripper_command{{1.0, 1.0}};
  std::array<bool, 2> grasp_assist{{false, false}};
  std::array<int, 2> assist_constraint{{-1, -1}};
  std::array<int, 2> assist_object{{-1, -1}};
};

class DualPandaScene {
 public:
  explicit DualPandaScene(const DualPandaOptions& options = DualPandaOptions());
  DualPandaScene(const DualPandaScene&) = delete;
  DualPandaScene& operator=(const DualPandaScene&) = delete;

  Scene& scene() { return scene_; }
  const Scene& scene() const { return scene_; }
  const DualPandaOptions& options() const { return options_; }
  /// "left" or "right" (throws std::invalid_argument("arm: ...") otherwise).
  Arm& arm(const std::string& name);
  const Arm& arm(const std::string& name) const;
  Arm& left() { return arms_[0]; }
  Arm& right() { return arms_[1]; }
  const Arm& left() const { return arms_[0]; }
  const Arm& right() const { return arms_[1]; }
  /// Table body id (-1 without table).
  int table_id() const { return table_id_; }
  /// True for the two Panda bodies.
  bool is_arm_body(int body_id) const;

  /// Both arms to the home pose, grippers open, velocities zero (teleport).
  void reset_home();
  /// Steps the scene (and the grasp assist, when enabled).
  void step(int num_steps = 1);
  /// Contact points between the two arms (left = body_a).
  std::vector<ContactPoint> arm_arm_contacts(double max_distance = 0.0) const;

  /// Executes K bimanual keyposes (K×16, rows [left(8); right(8)]) with both arms at once:
  /// per keypose, IK (warm start at the current joints) for each arm, a synchronised joint-space
  /// (or Cartesian) motion whose duration is set by the slower arm, a settle phase, then the
  /// gripper actions (wait until the fingers settle). Unreachable keyposes are reported
  /// ("ik_failed"), the arm then holds its pose. Throws std::invalid_argument for bad shapes/values.
  ExecutionReport execute_keyposes(const Eigen::Ref<const RowMatrixXd>& keyposes,
                                   const ExecutorOptions& options = ExecutorOptions());

  DualPandaSnapshot snapshot();
  void restore(const DualPandaSnapshot& snapshot);

 private:
  friend class Arm;
  void setup_arm(Arm& arm, const std::string& name);
  DualPandaOptions options_;
  Scene scene_;
  std::array<Arm, 2> arms_;
  int table_id_ = -1;
};

}  // namespace ea::sim
