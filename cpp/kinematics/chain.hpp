#pragma once
/// Serial kinematic chains from URDF (the shared model of cpp/urdf/model.hpp): forward kinematics,
/// Jacobians, damped-least-squares IK with joint limits, and link capsules for arm-arm distances.
/// Units: metres, radians.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "common/dual_arm_layout.hpp"
#include "urdf/model.hpp"

namespace ea::kinematics {

/// URDF joint types supported on a chain: the URDF model's enum ("floating" and "planar" are
/// rejected by the parser).
using JointType = urdf::JointType;

/// Options of Chain::ik. Defaults suit a 7-DoF arm at metre scale.
struct IkOptions {
  int max_iterations = 200;             ///< iteration cap per attempt (first attempt + each restart)
  double position_tolerance = 1e-5;     ///< m, |p_target - p_tip|
  double orientation_tolerance = 1e-4;  ///< rad, angle of R_target R_tip^T
  double damping = 1e-4;                ///< LM bias damping mu_0 (m²); mu = mu_0 + |e|² (Sugihara)
  bool use_orientation = true;          ///< false: position-only IK (orientation ignored)
  Eigen::VectorXd rest_pose;            ///< n joint values pulled toward in the null space; empty = none
  double null_space_gain = 0.1;         ///< fraction of (rest_pose - q) per iteration, in the null space; fades out below 1 cm residual
  double max_step = 0.4;                ///< max |dq|_inf per iteration (rad or m); the step is scaled down
  double limit_margin = 0.05;           ///< rad/m: inside this band of a limit the null space pushes away
  int num_restarts = 0;                 ///< extra attempts from seeded random configurations if not converged
  std::uint64_t seed = 0;               ///< seed of the restart configurations (deterministic)
};

/// Result of Chain::ik. Never contains NaN; q always lies within the joint limits.
struct IkResult {
  Eigen::VectorXd q;               ///< n joint values of the best attempt (lowest residual)
  bool converged = false;          ///< both errors within tolerance
  double position_error = 0.0;     ///< m, at q
  double orientation_error = 0.0;  ///< rad, at q (0 when use_orientation is false)
  int iterations = 0;              ///< total iterations over all attempts
  int restarts = 0;                ///< attempt that produced q (0 = the attempt from q_init)
  std::string status;              ///< "converged", "max_iterations" or "stalled" (cost not -10% in 15 iterations)
};

/// Capsule of a link in that link's frame: segment a-b and radius (m).
struct LinkCapsule {
  int link_index = 0;   ///< index into Chain::link_names()
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

/// Capsule in the world frame (segment endpoints a, b; radius in m).
struct Capsule {
  int link_index = 0;   ///< index into Chain::link_names() of the owning link
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

/// Closest points of two segments p(s) = p0 + s (p1 - p0), q(t) = q0 + t (q1 - q0), s, t ∈ [0,1].
struct SegmentDistance {
  double distance = 0.0;  ///< |point_a - point_b| (m)
  double s = 0.0, t = 0.0;
  Eigen::Vector3d point_a = Eigen::Vector3d::Zero();
  Eigen::Vector3d point_b = Eigen::Vector3d::Zero();
};

/// Segment–segment distance (handles parallel and degenerate, zero-length segments).
SegmentDistance segment_distance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& q0,
                                 const Eigen::Vector3d& q1);

/// Capsule–capsule signed surface distance = segment distance - radius_a - radius_b (negative when
/// overlapping); the closest points are those on the two segments.
SegmentDistance capsule_distance(const Capsule& a, const Capsule& b);

/// Per-configuration cache: world poses of every link and world joint axes/origins, for repeated
/// point Jacobians without recomputing FK.
struct ChainState {
  Eigen::VectorXd q;                          ///< n
  std::vector<Eigen::Isometry3d> link_poses;  ///< world pose per link (Chain::link_names() order)
  Eigen::Matrix3Xd joint_axes;                ///< 3×n world axis of each actuated joint
  Eigen::Matrix3Xd joint_origins;             ///< 3×n world origin of each actuated joint
};

class Chain;

/// Minimum capsule distance between two chains (e.g. the two arms) and its gradient.
struct LinkDistance {
  double distance = 0.0;               ///< min signed surface distance over all capsule pairs (m)
  int capsule_a = -1, capsule_b = -1;  ///< indices into chain_a.capsules() / chain_b.capsules()
  Eigen::Vector3d point_a = Eigen::Vector3d::Zero(), point_b = Eigen::Vector3d::Zero();  ///< world
  Eigen::VectorXd gradient_a;          ///< d distance / d q_a (n_a); empty unless requested
  Eigen::VectorXd gradient_b;          ///< d distance / d q_b (n_b); empty unless requested
};

/// Min signed distance between every capsule of chain_a at q_a and every capsule of chain_b at q_b.
/// The gradient is n^T J_point (n = unit vector point_a - point_b) through point Jacobians; where the
/// segments intersect (n undefined) the common normal of the two segment directions is used.
/// Throws std::invalid_argument if a chain has no capsules.
LinkDistance min_link_distance(const Chain& chain_a, const Eigen::VectorXd& q_a, const Chain& chain_b,
                               const Eigen::VectorXd& q_b, bool with_gradient = true);

/// A serial chain base_link -> tip_link of a URDF. Immutable after construction except for the base
/// pose and capsules; all const methods are thread-safe.
class Chain {
 public:
  /// Parse `path` (urdf::parse_urdf_file, meshes not loaded) and extract the chain base_link ->
  /// tip_link. Throws urdf::FileFormatError for a missing, unreadable or invalid file (the same
  /// checks and messages as the simulator's loader) and std::invalid_argument naming base_link or
  /// tip_link for an unknown link or a tip not reachable from the base; messages name the file.
  /// Default capsules come from the chain links' collision geometry (see capsules()).
  static Chain from_urdf(const std::string& path, const std::string& base_link, const std::string& tip_link);
  /// Same from a URDF document in memory; `source_name` is used in error messages.
  static Chain from_urdf_string(const std::string& xml, const std::string& base_link, const std::string& tip_link,
                                const std::string& source_name = "<string>");
  /// Same from an already parsed model (e.g. the one a sim::Scene body was built from); error
  /// messages name model.source.
  static Chain from_model(const urdf::RobotModel& model, const std::string& base_link, const std::string& tip_link);

  /// Number n of actuated (non-fixed) joints base -> tip.
  int num_joints() const { return static_cast<int>(joint_names_.size()); }
  /// Actuated joint names, base to tip (n).
  const std::vector<std::string>& joint_names() const { return joint_names_; }
  /// Actuated joint types (n): Revolute, Continuous or Prismatic.
  const std::vector<JointType>& joint_types() const { return joint_types_; }
  /// Every link on the chain, base first, tip last (fixed-joint links included).
  const std::vector<std::string>& link_names() const { return link_names_; }
  /// Index of `link` in link_names(); throws std::invalid_argument if not on the chain.
  int link_index(const std::string& link) const;
  /// Index into link_names() of the child link of actuated joint k (n entries).
  const std::vector<int>& joint_child_links() const { return joint_child_link_; }
  /// Lower/upper position limits (n; rad or m). Continuous joints: -inf / +inf.
  const Eigen::VectorXd& lower_limits() const { return lower_; }
  const Eigen::VectorXd& upper_limits() const { return upper_; }
  /// Velocity (rad/s or m/s) and effort (N·m or N) limits from the URDF (n; 0 if absent).
  const Eigen::VectorXd& velocity_limits() const { return velocity_; }
  const Eigen::VectorXd& effort_limits() const { return effort_; }
  /// Path of the source URDF (or the source name for from_urdf_string).
  const std::string& source() const { return source_; }

  /// Pose of base_link in the world (default identity).
  void set_base_pose(const Eigen::Isometry3d& world_from_base) { base_ = world_from_base; }
  const Eigen::Isometry3d& base_pose() const { return base_; }

  /// World pose of the tip link. q: n values (throws std::invalid_argument "q: ..." on wrong size/NaN).
  Eigen::Isometry3d forward(const Eigen::VectorXd& q) const;
  /// World pose of every link (link_names() order, base first).
  std::vector<Eigen::Isometry3d> link_poses(const Eigen::VectorXd& q) const;
  /// Geometric Jacobian at the tip origin, world frame, 6×n, rows [linear v; angular w].
  Eigen::Matrix<double, 6, Eigen::Dynamic> jacobian(const Eigen::VectorXd& q) const;
  /// Tip pose and Jacobian in one pass (what IK uses).
  void forward_with_jacobian(const Eigen::VectorXd& q, Eigen::Isometry3d& tip,
                             Eigen::Matrix<double, 6, Eigen::Dynamic>& jacobian) const;

  /// Pseudo-inverse J^+ (n×6) of jacobian(q): the IK sensitivity dq = J^+ [dp; dw] (implicit function
  /// theorem at an IK solution). damping = 0: exact Moore–Penrose pseudo-inverse (complete orthogonal
  /// decomposition, rank-revealing); damping > 0: J^T (J J^T + damping I)^-1.
  Eigen::Matrix<double, Eigen::Dynamic, 6> jacobian_pseudo_inverse(const Eigen::VectorXd& q, double damping = 0.0) const;

  /// FK cache for point Jacobians.
  ChainState state(const Eigen::VectorXd& q) const;
  /// World-frame Jacobian (3×n) of a point rigidly attached to link `link_index`, given in world
  /// coordinates at configuration state.q. Columns of joints after that link are zero.
  Eigen::Matrix3Xd point_jacobian(const ChainState& state, int link_index, const Eigen::Vector3d& point_world) const;
  /// Convenience: computes state(q) first.
  Eigen::Matrix3Xd point_jacobian(const Eigen::VectorXd& q, int link_index, const Eigen::Vector3d& point_world) const;

  /// Inverse kinematics of the tip to `target` (world) from q_init (n, clamped into the limits):
  /// Levenberg–Marquardt damped least squares (mu = damping + |e|²), active-set clamping at joint
  /// limits, null-space pull toward rest_pose and away from limits, step cap, optional seeded random
  /// restarts. Never throws for unreachable targets (converged = false, finite residual); throws
  /// std::invalid_argument for bad arguments (wrong sizes, NaN, non-rotation target).
  IkResult ik(const Eigen::Isometry3d& target, const Eigen::VectorXd& q_init, const IkOptions& options = {}) const;

  /// Clamp q into [lower, upper].
  Eigen::VectorXd clamp(const Eigen::VectorXd& q) const;
  /// True when lower - tol <= q <= upper + tol for every joint.
  bool within_limits(const Eigen::VectorXd& q, double tolerance = 0.0) const;
  /// Uniform random configuration within the limits (continuous joints: [-pi, pi]).
  Eigen::VectorXd random_configuration(std::mt19937_64& rng) const;

  /// Capsules of the chain's links in link frames. Default from the URDF collision elements of the
  /// chain links: a cylinder (length l, radius r) -> segment ±l/2 along its z, radius r (its
  /// spherical caps are then the URDF's end spheres); a capsule -> the same segment and radius; a
  /// sphere -> zero-length capsule; a box -> a capsule along its longest axis enclosing it. Meshes
  /// are skipped.
  const std::vector<LinkCapsule>& capsules() const { return capsules_; }
  /// Replace the capsules (link_index must be a valid link, radius >= 0).
  void set_capsules(std::vector<LinkCapsule> capsules);
  /// World-frame capsules at q (capsules() order).
  std::vector<Capsule> link_capsules(const Eigen::VectorXd& q) const;

 private:
  struct Segment {  // one URDF joint on the path, parent link -> child link
    std::string name;
    JointType type = JointType::Fixed;
    Eigen::Isometry3d origin = Eigen::Isometry3d::Identity();  // parent link frame -> joint frame
    Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();           // unit, joint frame
    int actuated_index = -1;                                   // -1 for fixed joints
  };
  Chain() = default;
  Eigen::Isometry3d joint_motion(int k, double value) const;   // k = actuated index
  void check_q(const Eigen::VectorXd& q, const char* argument) const;
  double ik_attempt(const Eigen::Isometry3d& target, Eigen::VectorXd& q, const IkOptions& options, int& iterations,
                    double& position_error, double& orientation_error, std::string& status) const;

  std::string source_;
  std::vector<std::string> link_names_;
  std::vector<std::string> joint_names_;
  std::vector<JointType> joint_types_;
  std::vector<int> joint_child_link_;
  std::vector<Segment> segments_;              // segments_[i] connects link i -> link i+1
  // Collapsed form for fast FK: actuated joint k has origin fixed_before_[k] relative to the frame
  // after joint k-1's motion (or the base link); tip_offset_ follows the last actuated joint.
  std::vector<Eigen::Isometry3d> fixed_before_;
  std::vector<Eigen::Vector3d> axes_;
  Eigen::Isometry3d tip_offset_ = Eigen::Isometry3d::Identity();
  Eigen::VectorXd lower_, upper_, velocity_, effort_;
  Eigen::Isometry3d base_ = Eigen::Isometry3d::Identity();
  std::vector<LinkCapsule> capsules_;
};

/// Franka Panda in the dual-arm layout (docs/design.md §2): world pose of the base of `arm` ("left" at
/// y = +0.37 m, "right" at y = -0.37 m, z = 0, both facing +x). Throws std::invalid_argument otherwise.
Eigen::Isometry3d dual_arm_base_pose(const std::string& arm);
using ::ea::kDualArmBaseY;  ///< lateral base offset of the dual-arm layout (m), common/dual_arm_layout.hpp

/// Panda chain panda_link0 -> tip_link from `urdf_path` with the base pose of `arm` ("left"/"right").
Chain panda_chain(const std::string& urdf_path, const std::string& arm, const std::string& tip_link = "panda_grasptarget");

/// Panda home configuration [0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4] (rad).
Eigen::Matrix<double, 7, 1> panda_home_q();

}  // namespace ea::kinematics
