#pragma once
/// Bullet physics scene on btMultiBodyDynamicsWorld (Featherstone articulations, double precision).
///
/// Conventions. Bodies are identified by an int id (never reused). Every body is a btMultiBody:
/// URDF robots/objects and primitive objects alike. Links use pybullet's numbering: -1 = the base
/// (URDF root link), 0..num_links-1 = the other links in depth-first URDF order. Joints are the
/// movable (revolute, continuous, prismatic) joints in the same order; joint j moves link
/// joint_info(body, j).link. Poses are URDF link frames (not Bullet's COM frames). Units: m, kg, s,
/// rad, N, N·m. Quaternions are (x, y, z, w). By default links on fixed joints are simulated as part
/// of their parent's rigid body (one Featherstone link; same dynamics, faster); the API stays per URDF
/// link. Contacts: each collider's friction/restitution/stiffness (ContactParams); Bullet's
/// persistent manifolds (breaking threshold 0.02 m), self-collision off unless requested. Not
/// thread-safe: use one Scene per thread.
///
/// Motor model. Position/velocity control uses btMultiBodyJointMotor (the model of pybullet's
/// POSITION_CONTROL): a velocity-level constraint row solved with the contacts, whose target joint
/// velocity for the step is  v* = position_gain * (q_target - q) / dt + q_dot + velocity_gain * (qd_target - q_dot),
/// clamped to the joint's velocity limit, with the impulse bounded by max_force * dt. It is implicit,
/// hence stable at dt = 1/240 s for position_gain in (0, 1]. Torque control applies the given
/// joint torques every step. URDF joint damping is applied as an explicit torque -damping * q_dot.
/// URDF joint friction acts on joints that are not position/velocity controlled (as in pybullet):
/// the joint's motor then has velocity target 0 and force bound = friction. Joint limits are
/// btMultiBodyJointLimitConstraint rows; URDF <mimic> joints become btMultiBodyGearConstraint.
///
/// Determinism. Same commands from the same state give bit-identical states. snapshot() and
/// restore() both rebuild the Bullet world in a canonical order (bodies by id, colliders, constraints)
/// and re-insert the saved contact manifolds (points with warm-start impulses), so a run after
/// restore(s) reproduces the run after snapshot() bit for bit. A snapshot therefore resets Bullet's
/// internal caches (pair order, islands); the physical state (poses, velocities, contacts, motor
/// targets, constraints) is unchanged.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "render/geometry.hpp"
#include "urdf/model.hpp"

namespace ea::sim {

// The URDF model (cpp/urdf/model.hpp) under the names the scene's API has always used.
using urdf::CollisionElement;
using urdf::ContactParams;
using urdf::Geometry;
using urdf::JointType;
using urdf::LinkModel;
using urdf::RobotModel;
using urdf::ShapeType;
using urdf::TriangleMesh;
using urdf::VisualElement;
using urdf::load_mesh;
using urdf::parse_urdf_file;
using urdf::parse_urdf_string;

/// World and solver settings. Defaults are pybullet's (3.2.x) so the two are directly comparable.
struct SceneOptions {
  double time_step = 1.0 / 240.0;                         ///< s, fixed
  Eigen::Vector3d gravity = Eigen::Vector3d(0, 0, -9.81);  ///< m/s²
  int solver_iterations = 50;          ///< sequential-impulse iterations per step
  double contact_erp = 0.08;           ///< penetration recovery per step of contacts (Bullet erp2)
  double joint_erp = 0.2;              ///< error reduction of limits, gears, fixed constraints (Bullet erp)
  double friction_erp = 0.2;           ///< error reduction of friction anchors
  double residual_threshold = 1e-7;    ///< solver stops early below this least-squares residual
  double warmstarting_factor = 0.85;   ///< fraction of last step's contact impulse used as initial guess
  double linear_slop = 1e-5;           ///< m of penetration tolerated without correction
  double collision_margin = 0.001;     ///< m, margin of convex shapes (boxes/cylinders keep their size)
  bool cone_friction = true;           ///< implicit friction cone (false: pyramid approximation)
  double linear_damping = 0.04;        ///< Bullet body damping (1/s, linear + quadratic term), every body
  double angular_damping = 0.04;       ///< 1/s
  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// Physical properties of a primitive or mesh object.
struct ObjectOptions {
  double mass = 0.1;  ///< kg; 0 makes the object static (fixed in the world)
  Eigen::Vector4f rgba = Eigen::Vector4f(0.8f, 0.3f, 0.2f, 1.0f);
  /// Default: lateral friction 0.5 and a rolling resistance of 1 mm (without it Bullet's persistent
  /// contact points let cylinders and capsules lying on their side creep into rolling).
  ContactParams contact = default_object_contact();
  std::string name;   ///< optional; defaults to "<shape>_<id>"
  static ContactParams default_object_contact() {
    ContactParams c;
    c.rolling_friction = 1e-3;
    return c;
  }
};

/// A movable joint of a body.
struct JointInfo {
  int index = 0;                 ///< joint index within its body (movable joints, URDF order)
  std::string name;
  JointType type = JointType::Revolute;
  int link = 0;                  ///< link moved by the joint
  double lower_limit = 0.0;      ///< rad or m (-inf for continuous joints)
  double upper_limit = 0.0;      ///< rad or m (+inf for continuous joints)
  double max_force = 0.0;        ///< URDF effort limit (N·m or N; 0 = not given)
  double max_velocity = 0.0;     ///< URDF velocity limit (rad/s or m/s; 0 = not given)
  double damping = 0.0;          ///< N·m·s/rad or N·s/m
  double friction = 0.0;         ///< N·m or N
};

/// Control mode of a joint.
enum class ControlMode { None, Position, Velocity, Torque };

/// Control state of one joint (see the motor model above).
struct JointControl {
  ControlMode mode = ControlMode::None;
  double target_position = 0.0;  ///< rad or m (Position)
  double target_velocity = 0.0;  ///< rad/s or m/s (Position: feed-forward; Velocity: target)
  double position_gain = 0.1;    ///< dimensionless, fraction of the position error removed per step
  double velocity_gain = 1.0;    ///< dimensionless
  double max_force = 100.0;      ///< N·m or N, motor force bound
  double torque = 0.0;           ///< N·m or N (Torque)
};

/// One contact point (from Bullet's persistent manifolds after the last step).
struct ContactPoint {
  int body_a = -1, link_a = -1;
  int body_b = -1, link_b = -1;
  Eigen::Vector3d position_on_a = Eigen::Vector3d::Zero();  ///< world
  Eigen::Vector3d position_on_b = Eigen::Vector3d::Zero();  ///< world
  Eigen::Vector3d normal_on_b = Eigen::Vector3d::UnitZ();   ///< unit, world, from B towards A
  double distance = 0.0;        ///< m, signed (negative = penetration)
  double normal_force = 0.0;    ///< N, force of the last step along normal_on_b (on A)
  Eigen::Vector3d friction_force = Eigen::Vector3d::Zero();  ///< N, world, on A
};

/// Opaque full state of a Scene (see Scene::snapshot).
class Snapshot {
 public:
  Snapshot() = default;
  /// Simulated time at the snapshot (s).
  double time() const;
  bool empty() const { return !data_; }
  struct Data;

 private:
  friend class Scene;
  std::shared_ptr<const Data> data_;
};

namespace detail {
struct SceneBody;
struct SceneConstraint;
}  // namespace detail

/// Wildcard for "any link" in contact queries.
constexpr int kAnyLink = -2;
/// Wildcard for "any body" in contact queries.
constexpr int kAnyBody = -1;

/// Segmentation id of (body, link): body_id * 1024 + (link + 1); the base is link -1 (id body*1024).
/// Background pixels are -1. Links must be < 1023.
int segmentation_id(int body_id, int link);
/// Inverse of segmentation_id: (body_id, link); (-1, -1) for the background (-1).
std::pair<int, int> decode_segmentation_id(int segmentation_id);

class Scene {
 public:
  explicit Scene(const SceneOptions& options = SceneOptions());
  ~Scene();
  Scene(const Scene&) = delete;
  Scene& operator=(const Scene&) = delete;

  const SceneOptions& options() const { return options_; }
  double time_step() const { return options_.time_step; }
  /// Simulated time (s) = step_count * time_step.
  double time() const;
  std::int64_t step_count() const { return step_count_; }

  // ----------------------------------------------------------------- bodies
  /// Loads a URDF at base pose (position m, orientation xyzw). fixed_base pins the root link.
  /// self_collision enables collisions between non-adjacent links of the body. merge_fixed_links
  /// simulates links on fixed joints as part of their parent's rigid body (identical dynamics, fewer
  /// Featherstone links, faster); it only merges links with the same contact parameters, and merged
  /// links then share them (set_contact_params on one sets the group). Link indices, poses, contacts
  /// and visuals stay per URDF link either way. Returns the body id. Throws std::invalid_argument
  /// naming the file for missing/malformed URDFs.
  int load_urdf(const std::string& urdf_path, const Eigen::Vector3d& position = Eigen::Vector3d::Zero(),
                const Eigen::Vector4d& orientation = Eigen::Vector4d(0, 0, 0, 1), bool fixed_base = false,
                bool self_collision = false, const std::string& name = "", bool merge_fixed_links = true);
  /// Adds an already parsed model (see load_urdf).
  int add_model(const RobotModel& model, const Eigen::Vector3d& position, const Eigen::Vector4d& orientation,
                bool fixed_base, bool self_collision = false, const std::string& name = "",
                bool merge_fixed_links = true);
  /// Free box: size = full extents (3, m).
  int add_box(const Eigen::Vector3d& size, const Eigen::Vector3d& position,
              const Eigen::Vector4d& orientation = Eigen::Vector4d(0, 0, 0, 1),
              const ObjectOptions& options = ObjectOptions());
  int add_sphere(double radius, const Eigen::Vector3d& position,
                 const Eigen::Vector4d& orientation = Eigen::Vector4d(0, 0, 0, 1),
                 const ObjectOptions& options = ObjectOptions());
  /// Cylinder along its local z: radius, full length (m).
  int add_cylinder(double radius, double length, const Eigen::Vector3d& position,
                   const Eigen::Vector4d& orientation = Eigen::Vector4d(0, 0, 0, 1),
                   const ObjectOptions& options = ObjectOptions());
  /// Capsule along its local z: radius, length of the cylindrical part between the cap centres (m).
  int add_capsule(double radius, double length, const Eigen::Vector3d& position,
                  const Eigen::Vector4d& orientation = Eigen::Vector4d(0, 0, 0, 1),
                  const ObjectOptions& options = ObjectOptions());
  /// Convex object from a mesh file (OBJ/STL; collision = convex hull of the vertices, visual = the mesh).
  int add_mesh(const std::string& mesh_path, const Eigen::Vector3d& scale, const Eigen::Vector3d& position,
               const Eigen::Vector4d& orientation = Eigen::Vector4d(0, 0, 0, 1),
               const ObjectOptions& options = ObjectOptions());
  /// Removes a body with its constraints. Throws std::invalid_argument for an unknown id.
  void remove_body(int body_id);

  int num_bodies() const { return static_cast<int>(bodies_.size()); }
  std::vector<int> body_ids() const;
  bool has_body(int body_id) const { return bodies_.count(body_id) != 0; }
  const std::string& body_name(int body_id) const;
  /// Id of the body called `name`, -1 if none.
  int find_body(const std::string& name) const;
  /// The parsed model of a body (URDF or primitive).
  const RobotModel& model(int body_id) const;
  bool is_fixed_base(int body_id) const;
  /// Total mass (kg).
  double mass(int body_id) const;

  // ----------------------------------------------------------------- links and joints
  /// Links other than the base.
  int num_links(int body_id) const;
  /// Name of `link` (-1 = base).
  const std::string& link_name(int body_id, int link) const;
  /// Link index of `link_name` (-1 = base); throws std::invalid_argument("link_name: ...") if unknown.
  int link_index(int body_id, const std::string& link_name) const;
  int num_joints(int body_id) const;
  const JointInfo& joint_info(int body_id, int joint) const;
  /// Joint index of `joint_name`; throws std::invalid_argument("joint_name: ...") if unknown.
  int joint_index(int body_id, const std::string& joint_name) const;
  Eigen::VectorXd joint_positions(int body_id) const;   ///< (num_joints)
  Eigen::VectorXd joint_velocities(int body_id) const;  ///< (num_joints)
  /// Teleports the joints (num_joints values; velocities default 0). Position-controlled joints get
  /// their target set to the new position (and target velocity 0) so they hold there.
  void set_joint_positions(int body_id, const Eigen::VectorXd& positions,
                           const Eigen::VectorXd& velocities = Eigen::VectorXd());

  /// World pose of the base link frame.
  Eigen::Isometry3d base_pose(int body_id) const;
  /// Teleports the base (the URDF root link frame) of a floating or fixed body; keeps velocities.
  void set_base_pose(int body_id, const Eigen::Vector3d& position, const Eigen::Vector4d& orientation);
  /// Base velocity [v (m/s) of the base centre of mass; w (rad/s)], world frame (6).
  Eigen::Matrix<double, 6, 1> base_velocity(int body_id) const;
  void set_base_velocity(int body_id, const Eigen::Vector3d& linear, const Eigen::Vector3d& angular);
  /// World pose of a link frame (URDF frame, -1 = base).
  Eigen::Isometry3d link_pose(int body_id, int link) const;
  /// World poses of all links, base first (entry k = link k-1), num_links + 1.
  std::vector<Eigen::Isometry3d> link_poses(int body_id) const;
  /// World position of a link's centre of mass (its URDF <inertial> origin; the link origin without one).
  Eigen::Vector3d link_com(int body_id, int link) const;

  // ----------------------------------------------------------------- control
  /// Position control of `joints` (empty = all joints, in order). Empty optional vectors keep each
  /// joint's current setting. Sizes must equal the number of controlled joints.
  void set_joint_position_targets(int body_id, const Eigen::VectorXd& targets, const std::vector<int>& joints = {},
                                  const Eigen::VectorXd& max_forces = Eigen::VectorXd(),
                                  const Eigen::VectorXd& position_gains = Eigen::VectorXd(),
                                  const Eigen::VectorXd& velocity_gains = Eigen::VectorXd(),
                                  const Eigen::VectorXd& target_velocities = Eigen::VectorXd());
  /// Velocity control of `joints` (empty = all).
  void set_joint_velocity_targets(int body_id, const Eigen::VectorXd& targets, const std::vector<int>& joints = {},
                                  const Eigen::VectorXd& max_forces = Eigen::VectorXd(),
                                  const Eigen::VectorXd& velocity_gains = Eigen::VectorXd());
  /// Torque control of `joints` (empty = all): torques applied every step until changed.
  void set_joint_torques(int body_id, const Eigen::VectorXd& torques, const std::vector<int>& joints = {});
  /// Passive joints (motors off; damping, friction and limits remain).
  void disable_joint_control(int body_id, const std::vector<int>& joints = {});
  const JointControl& joint_control(int body_id, int joint) const;
  /// Generalised force of each joint's motor in the last step (num_joints): the control force, or the
  /// friction force of an uncontrolled joint (plus the command in torque mode).
  Eigen::VectorXd joint_motor_forces(int body_id) const;

  /// Adds a world-frame force (N) at a world point on `link` for the next step only.
  void apply_external_force(int body_id, int link, const Eigen::Vector3d& force, const Eigen::Vector3d& position);

  // ----------------------------------------------------------------- contact material
  /// Contact parameters of a link (-1 = base); links merged into one rigid group share them.
  const ContactParams& contact_params(int body_id, int link) const;
  /// Sets the contact parameters of `link` (and of the links merged with it), or of every link when
  /// link = kAnyLink.
  void set_contact_params(int body_id, int link, const ContactParams& params);

  // ----------------------------------------------------------------- stepping
  /// Advances num_steps fixed steps.
  void step(int num_steps = 1);

  // ----------------------------------------------------------------- contacts
  /// Contact points of the last step between body_a/link_a and body_b/link_b (kAnyBody / kAnyLink
  /// are wildcards; the pair is matched in either order and reported with body_a/link_a first when
  /// given). Points with distance > max_distance (m) are left out.
  std::vector<ContactPoint> contacts(int body_a = kAnyBody, int body_b = kAnyBody, int link_a = kAnyLink,
                                     int link_b = kAnyLink, double max_distance = 0.001) const;
  /// True when the two bodies (any links) have a contact point within max_distance.
  bool in_contact(int body_a, int body_b, double max_distance = 0.001) const;

  // ----------------------------------------------------------------- constraints
  /// Welds child (body, link) to parent (body, link) at their current relative pose
  /// (btMultiBodyFixedConstraint, force bound max_force N). Returns the constraint id.
  int add_fixed_constraint(int parent_body, int parent_link, int child_body, int child_link,
                           double max_force = 1000.0);
  /// Gear between two joints of one body: q_a + ratio * q_b = offset (btMultiBodyGearConstraint,
  /// force bound max_force). ratio = -1, offset = 0 keeps two joints equal. Returns the constraint id.
  int add_gear_constraint(int body_id, int joint_a, int joint_b, double ratio = -1.0, double offset = 0.0,
                          double max_force = 1000.0);
  void remove_constraint(int constraint_id);
  bool has_constraint(int constraint_id) const { return user_constraints_.count(constraint_id) != 0; }
  std::vector<int> constraint_ids() const;

  // ----------------------------------------------------------------- state
  /// Full state (bodies, joints, motor targets, constraints, contact manifolds, time). Rebuilds the
  /// Bullet world canonically (see the header comment).
  Snapshot snapshot();
  /// Restores a snapshot of this scene. The set of bodies must be the one at snapshot time
  /// (throws std::invalid_argument "snapshot: ..." otherwise). User constraints are restored.
  void restore(const Snapshot& snapshot);
  /// Every body in id order: Bullet base (COM) position (3), orientation xyzw (4), base velocity (6),
  /// joint positions, joint velocities. For determinism checks and logging.
  Eigen::VectorXd state_vector() const;

  // ----------------------------------------------------------------- rendering interface
  /// Visual shapes (URDF <visual> with material colours; primitive objects) at current link poses.
  /// segmentation_id as in segmentation_id(body, link).
  std::vector<render::VisualInstance> visual_instances() const;
  /// Overrides the colour of every visual of `link` (kAnyLink = all links).
  void set_rgba(int body_id, int link, const Eigen::Vector4f& rgba);

  struct Impl;

 private:
  SceneOptions options_;
  std::unique_ptr<Impl> impl_;
  std::map<int, std::unique_ptr<detail::SceneBody>> bodies_;
  std::map<int, std::unique_ptr<detail::SceneConstraint>> user_constraints_;
  std::int64_t step_count_ = 0;
  int next_body_id_ = 0;
  int next_constraint_id_ = 0;

  detail::SceneBody& body(int body_id);
  const detail::SceneBody& body(int body_id) const;
  void build_multibody(detail::SceneBody& body, const Eigen::Isometry3d& base_pose, bool merge_fixed_links);
  void attach_body(detail::SceneBody& body);
  void detach_body(detail::SceneBody& body);
  void sync_colliders(detail::SceneBody& body);
  void create_user_constraint(detail::SceneConstraint& c);
  void create_world();
  void destroy_world();
  void apply_controls();
  std::vector<int> resolve_joints(const detail::SceneBody& body, const std::vector<int>& joints,
                                 const char* argument) const;
  void update_motor(detail::SceneBody& body, int joint);
  void apply_contact_params(detail::SceneBody& body, int bullet_link);
  int add_primitive(const Geometry& geometry, const Eigen::Vector3d& position, const Eigen::Vector4d& orientation,
                    const ObjectOptions& options, const char* kind);
  int insert_body(std::unique_ptr<detail::SceneBody> body, const Eigen::Isometry3d& base_pose);
};

/// Converts a position and xyzw quaternion to a pose (the quaternion is normalised; throws
/// std::invalid_argument naming `argument` for a zero or non-finite quaternion).
Eigen::Isometry3d make_pose(const Eigen::Vector3d& position, const Eigen::Vector4d& orientation,
                            const std::string& argument = "orientation");
/// xyzw quaternion of a pose's rotation (w >= 0).
Eigen::Vector4d pose_quaternion(const Eigen::Isometry3d& pose);

}  // namespace ea::sim
