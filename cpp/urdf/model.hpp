#pragma once
/// The project's one URDF model: a URDF document parsed once (urdfdom, plus the raw-XML checks and
/// extensions urdfdom drops) into a tree of links. Both the Bullet scene (sim::Scene builds its
/// multibodies from it) and the kinematic chains (kinematics::Chain extracts a base -> tip path from
/// it) read this model, so they accept the same files and report the same errors.
/// Also OBJ/STL mesh loading. Units: metres, kilograms, radians. Poses are Eigen::Isometry3d.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "render/geometry.hpp"

namespace ea::urdf {

using ShapeType = render::ShapeType;
using TriangleMesh = render::TriangleMesh;

/// A URDF document or mesh file that cannot be used: missing, unreadable, malformed, or with values
/// out of range. what() = "<argument>: <file>: <problem>", argument being "urdf_path" or
/// "mesh_path". A std::invalid_argument, so callers that catch argument errors catch it too; Python
/// sees energyaction.errors.FileFormatError (a ValueError).
class FileFormatError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Loads a triangle mesh (OBJ: v/f records, polygons fan-triangulated, negative indices; STL: binary
/// or ASCII), each vertex multiplied by `scale`. Throws FileFormatError("mesh_path: <file>: ...")
/// when the file is missing, unreadable, malformed or has no triangles, std::invalid_argument
/// ("scale: ...") for a zero or non-finite scale.
std::shared_ptr<const TriangleMesh> load_mesh(const std::string& mesh_path,
                                              const Eigen::Vector3d& scale = Eigen::Vector3d::Ones());

/// Geometry of a collision or visual element.
struct Geometry {
  ShapeType type = ShapeType::Box;
  /// Box: full extents; Sphere: (radius, 0, 0); Cylinder/Capsule: (radius, length along z, 0);
  /// Mesh: per-axis scale already applied to `mesh`.
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  std::string mesh_path;                     ///< Mesh only: resolved absolute file name
  std::shared_ptr<const TriangleMesh> mesh;  ///< Mesh only: scaled vertices (m) in the element frame; null if not loaded
};

/// Contact material of a link (Bullet per-collider parameters). Bullet combines two bodies as:
/// friction = product (capped at 10), restitution = product, stiffness/damping = series combination.
/// URDF extension (pybullet-compatible), inside <link>:
///   <contact> <lateral_friction value="1"/> <spinning_friction value="0.1"/> <rolling_friction value="0"/>
///             <restitution value="0"/> <stiffness value="3e4"/> <damping value="1e3"/> <friction_anchor/> </contact>
struct ContactParams {
  double lateral_friction = 0.5;   ///< Coulomb coefficient (dimensionless)
  double spinning_friction = 0.0;  ///< torsional friction about the contact normal (m)
  double rolling_friction = 0.0;   ///< rolling resistance (m)
  double restitution = 0.0;        ///< coefficient of restitution in [0, 1]
  double contact_stiffness = 0.0;  ///< N/m; > 0 turns the contact into a spring-damper (ERP/CFM from k, d)
  double contact_damping = 0.0;    ///< N·s/m; used only when contact_stiffness > 0
  bool friction_anchor = false;    ///< keep the contact anchor fixed (reduces creep of held objects)
};

/// Collision element of a link: geometry at `origin` in the link frame.
struct CollisionElement {
  Geometry geometry;
  Eigen::Isometry3d origin = Eigen::Isometry3d::Identity();
};

/// Visual element of a link with its material colour (linear RGBA in [0, 1]).
struct VisualElement {
  Geometry geometry;
  Eigen::Isometry3d origin = Eigen::Isometry3d::Identity();
  Eigen::Vector4f rgba = Eigen::Vector4f(0.7f, 0.7f, 0.7f, 1.0f);
};

/// Joint connecting a link to its parent: the URDF joint types the project supports ("floating"
/// and "planar" are rejected by the parser).
enum class JointType { Fixed, Revolute, Continuous, Prismatic };

/// One URDF link with the joint to its parent. links[0] of a RobotModel is the root (no joint).
struct LinkModel {
  std::string name;
  int parent = -1;                ///< index into RobotModel::links; -1 for the root
  std::string joint_name;         ///< empty for the root
  JointType joint_type = JointType::Fixed;
  Eigen::Isometry3d joint_origin = Eigen::Isometry3d::Identity();  ///< parent link frame -> link frame at q = 0
  Eigen::Vector3d joint_axis = Eigen::Vector3d::UnitZ();          ///< unit, in the link (= joint) frame
  double lower_limit = 0.0, upper_limit = 0.0;  ///< rad or m (revolute/prismatic only)
  double effort_limit = 0.0;                    ///< N·m or N; 0 = not given
  double velocity_limit = 0.0;                  ///< rad/s or m/s; 0 = not given
  double damping = 0.0;                         ///< N·m·s/rad or N·s/m (URDF <dynamics damping>)
  double friction = 0.0;                        ///< N·m or N, Coulomb (URDF <dynamics friction>)
  std::string mimic_joint;                      ///< leader joint name of a <mimic> element (empty = none)
  double mimic_multiplier = 1.0, mimic_offset = 0.0;  ///< q = multiplier * q_leader + offset
  double mass = 0.0;                                   ///< kg (0 when the link has no <inertial>)
  Eigen::Isometry3d inertial_origin = Eigen::Isometry3d::Identity();  ///< COM frame in the link frame
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();  ///< kg·m², about the COM, in the inertial frame
  bool has_inertial = false;
  std::vector<CollisionElement> collisions;
  std::vector<VisualElement> visuals;
  ContactParams contact;
  bool has_contact = false;  ///< the link carries a <contact> element
};

/// A parsed URDF: links in depth-first order (children in document order of their joints).
struct RobotModel {
  std::string name;
  std::string source;  ///< file name (or source name of an in-memory document)
  std::vector<LinkModel> links;
  /// Index of the link called `link_name`, -1 if none.
  int find_link(const std::string& link_name) const;
  /// Index of the link whose parent joint is `joint_name`, -1 if none.
  int find_joint(const std::string& joint_name) const;
};

/// What parse_urdf_file / parse_urdf_string do besides building the link tree.
struct ParseOptions {
  /// Load (and check) every mesh file of <collision>/<visual> elements. false: mesh file names are
  /// resolved but not opened (Geometry::mesh stays null), for users that need no mesh data
  /// (kinematic chains).
  bool load_meshes = true;
};

/// Checks every number of a URDF document that urdfdom would silently drop or zero when it does not
/// parse ("nan", "inf", "1e400"): link <inertial> (mass finite >= 0, 0 = massless; inertia finite,
/// moments >= 0), <collision>/<visual> geometry (box size, sphere radius, cylinder/capsule radius and
/// cylinder length finite and > 0, capsule length >= 0; mesh scale finite non-zero), origins, joint axes, limits and dynamics.
/// Throws FileFormatError("urdf_path: <source_name>: link '<name>': <element> <attribute>=...: expected ...").
/// parse_urdf_string runs these checks itself.
void validate_urdf_values(const std::string& xml, const std::string& source_name);

/// Parses `urdf_path`. Relative and package:// mesh file names are resolved against the URDF's
/// directory (package://pkg/x is looked up as <dir>/x, then <dir>/../x, ...). Throws
/// FileFormatError("urdf_path: <file>: <problem>") for a missing file, malformed XML/URDF
/// (urdfdom's message included), a non-tree structure, unsupported joints (floating, planar),
/// non-finite, unparsable or out-of-range numbers (see validate_urdf_values; a link with mass > 0 needs a
/// positive-definite inertia), bad meshes, bad <contact> values, or any element urdfdom reports and drops.
/// Thread-safe (urdfdom's process-global log handler is taken under one lock).
RobotModel parse_urdf_file(const std::string& urdf_path, const ParseOptions& options = ParseOptions());

/// Same for a document in memory; meshes are resolved against `base_directory`, errors name `source_name`.
RobotModel parse_urdf_string(const std::string& xml, const std::string& base_directory,
                             const std::string& source_name = "<string>",
                             const ParseOptions& options = ParseOptions());

}  // namespace ea::urdf
