// energyaction._core.sim.Scene: the Bullet scene bound as the Python API itself (issue 13): links and
// joints by index or name, per-joint scalars broadcast, keyword options, contact parameters as
// keywords, argument errors naming the argument, docstrings here only. energyaction.sim adds the
// camera methods (Python-only: the camera rig and the shared renderer live in energyaction.render).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <filesystem>
#include <string>
#include <vector>

#include "bindings/pose_arrays.hpp"
#include "bindings/py_args.hpp"
#include "common/types.hpp"
#include "sim/scene.hpp"

namespace py = pybind11;
using namespace ea::sim;

using namespace ea::bindings::args;

namespace {

Eigen::Matrix4d mat(const Eigen::Isometry3d& t) { return t.matrix(); }

/// A link by index (range-checked) or name; -1 is the base.
int link_arg(const Scene& s, int body_id, const py::handle& link, const char* name = "link") {
  if (py::isinstance<py::str>(link)) return s.link_index(body_id, link.cast<std::string>());
  if (!is_integer(link)) value_error(std::string(name) + ": expected a link index or name, got " + repr_of(link));
  const int l = py::int_(py::reinterpret_borrow<py::object>(link)).cast<int>();
  (void)s.link_name(body_id, l);  // range check: ValueError("link: ...")
  return l;
}

/// A movable joint by index (range-checked) or name.
int joint_arg(const Scene& s, int body_id, const py::handle& joint, const char* name = "joint") {
  if (py::isinstance<py::str>(joint)) return s.joint_index(body_id, joint.cast<std::string>());
  if (!is_integer(joint)) value_error(std::string(name) + ": expected a joint index or name, got " + repr_of(joint));
  const int j = py::int_(py::reinterpret_borrow<py::object>(joint)).cast<int>();
  (void)s.joint_info(body_id, j);  // range check
  return j;
}

/// Joints by index or name: None = all movable joints, one joint, or a sequence of them.
std::vector<int> joints_arg(const Scene& s, int body_id, const py::handle& joints) {
  std::vector<int> out;
  if (joints.is_none()) {
    for (int j = 0; j < s.num_joints(body_id); ++j) out.push_back(j);
  } else if (py::isinstance<py::str>(joints) || is_integer(joints)) {
    out.push_back(joint_arg(s, body_id, joints, "joints"));
  } else {
    for (const py::handle j : py::reinterpret_borrow<py::iterable>(joints)) out.push_back(joint_arg(s, body_id, j, "joints"));
  }
  return out;
}

/// (n,) values; a scalar is repeated n times.
Eigen::VectorXd per_joint(const char* name, const py::handle& value, Eigen::Index n) {
  static const py::object* ndim = new py::object(py::module_::import("numpy").attr("ndim"));  // leaked
  if ((*ndim)(value).cast<int>() == 0) return Eigen::VectorXd::Constant(n, number(name, value));
  return vec(name, value, n);
}

/// Empty (= keep the current setting) for None, else per_joint.
Eigen::VectorXd optional_per_joint(const char* name, const py::handle& value, Eigen::Index n) {
  return value.is_none() ? Eigen::VectorXd() : per_joint(name, value, n);
}

std::string existing_file(const char* name, const py::object& path) {
  const std::string p = py::str(py::module_::import("os").attr("fspath")(path)).cast<std::string>();
  if (!std::filesystem::is_regular_file(p)) {
    PyErr_SetString(PyExc_FileNotFoundError, (std::string(name) + ": " + p + ": file not found").c_str());
    throw py::error_already_set();
  }
  return p;
}

const char* const kContactFields[] = {"lateral_friction",  "spinning_friction", "rolling_friction", "restitution",
                                      "contact_stiffness", "contact_damping",   "friction_anchor"};

std::string contact_field_list() {
  std::string out;
  for (const char* f : kContactFields) out += (out.empty() ? "" : ", ") + std::string(f);
  return out;
}

/// `base` with the keyword contact parameters applied; TypeError for an unknown keyword.
ContactParams contact_params(const py::dict& values, ContactParams p) {
  for (const auto& item : values) {
    const std::string key = item.first.cast<std::string>();
    const py::handle v = item.second;
    if (key == "lateral_friction") p.lateral_friction = number("lateral_friction", v);
    else if (key == "spinning_friction") p.spinning_friction = number("spinning_friction", v);
    else if (key == "rolling_friction") p.rolling_friction = number("rolling_friction", v);
    else if (key == "restitution") p.restitution = number("restitution", v);
    else if (key == "contact_stiffness") p.contact_stiffness = number("contact_stiffness", v);
    else if (key == "contact_damping") p.contact_damping = number("contact_damping", v);
    else if (key == "friction_anchor") p.friction_anchor = py::bool_(py::reinterpret_borrow<py::object>(v));
    else throw py::type_error("unexpected contact parameter '" + key + "'; expected one of " + contact_field_list());
  }
  return p;
}

py::dict contact_dict(const ContactParams& p) {
  py::dict d;
  d["lateral_friction"] = p.lateral_friction;
  d["spinning_friction"] = p.spinning_friction;
  d["rolling_friction"] = p.rolling_friction;
  d["restitution"] = p.restitution;
  d["contact_stiffness"] = p.contact_stiffness;
  d["contact_damping"] = p.contact_damping;
  d["friction_anchor"] = p.friction_anchor;
  return d;
}

ObjectOptions object_options(const py::handle& mass, const py::handle& rgba, const std::string& name,
                             const py::dict& contact) {
  ObjectOptions o;
  o.mass = number("mass", mass);
  o.rgba = vec("rgba", rgba, 4).cast<float>();
  o.name = name;
  o.contact = contact_params(contact, ObjectOptions::default_object_contact());
  return o;
}

const char* const kSceneOptionNames =
    "time_step, gravity, solver_iterations, contact_erp, joint_erp, friction_erp, residual_threshold, "
    "warmstarting_factor, linear_slop, collision_margin, cone_friction, linear_damping, angular_damping";

SceneOptions scene_options(const py::dict& kwargs) {
  SceneOptions o;
  for (const auto& item : kwargs) {
    const std::string k = item.first.cast<std::string>();
    const py::handle v = item.second;
    if (k == "time_step") o.time_step = number("time_step", v);
    else if (k == "gravity") o.gravity = vec("gravity", v, 3);
    else if (k == "solver_iterations") o.solver_iterations = v.cast<int>();
    else if (k == "contact_erp") o.contact_erp = number("contact_erp", v);
    else if (k == "joint_erp") o.joint_erp = number("joint_erp", v);
    else if (k == "friction_erp") o.friction_erp = number("friction_erp", v);
    else if (k == "residual_threshold") o.residual_threshold = number("residual_threshold", v);
    else if (k == "warmstarting_factor") o.warmstarting_factor = number("warmstarting_factor", v);
    else if (k == "linear_slop") o.linear_slop = number("linear_slop", v);
    else if (k == "collision_margin") o.collision_margin = number("collision_margin", v);
    else if (k == "cone_friction") o.cone_friction = py::bool_(py::reinterpret_borrow<py::object>(v));
    else if (k == "linear_damping") o.linear_damping = number("linear_damping", v);
    else if (k == "angular_damping") o.angular_damping = number("angular_damping", v);
    else throw py::type_error("unexpected scene option '" + k + "'; expected one of " + std::string(kSceneOptionNames));
  }
  o.validate();
  return o;
}

const char* shape_name(ShapeType t) {
  switch (t) {
    case ShapeType::Box: return "box";
    case ShapeType::Sphere: return "sphere";
    case ShapeType::Cylinder: return "cylinder";
    case ShapeType::Capsule: return "capsule";
    case ShapeType::Mesh: return "mesh";
  }
  return "?";
}

const Eigen::Vector4d kIdentityQuat(0, 0, 0, 1);
const Eigen::Vector4d kObjectRgba(0.8, 0.3, 0.2, 1.0);

/// Keyword arguments shared by the add_<shape> methods.
#define EA_OBJECT_KWARGS py::kw_only(), py::arg("mass") = 0.1, py::arg("rgba") = kObjectRgba, py::arg("name") = ""

constexpr const char* kObjectDoc =
    " mass (kg) 0 makes it static. Contact keywords: lateral_friction (0.5), spinning_friction (0 m), "
    "rolling_friction (0.001 m; keeps lying cylinders/capsules from creeping into rolling), restitution (0), "
    "contact_stiffness (0 = rigid, N/m), contact_damping (N s/m), friction_anchor (False). Returns the body id.";

}  // namespace

void bind_sim_scene(py::module_& m) {
  m.def(
      "scene_options", [](const py::kwargs& options) { return scene_options(options); },
      "SceneOptions from the keyword options of Scene (validated; TypeError for an unknown one).");
  m.def(
      "contact_params",
      [](const py::object& base, const py::kwargs& params) {
        return contact_params(params, base.is_none() ? ContactParams() : base.cast<ContactParams>());
      },
      py::arg("base") = py::none(),
      "ContactParams: base (default: ContactParams()) with the keyword contact parameters applied (TypeError for "
      "an unknown one).");
  py::class_<JointInfo>(m, "JointInfo",
                        "A movable joint: type 'revolute' | 'continuous' | 'prismatic', the link it moves, limits (rad "
                        "or m; +-inf for continuous joints), URDF effort/velocity limits (0 = not given), damping, "
                        "friction.")
      .def_readonly("index", &JointInfo::index, "Joint index within its body.")
      .def_readonly("name", &JointInfo::name)
      .def_property_readonly(
          "type", [](const JointInfo& j) { return py::str(py::cast(j.type).attr("name")); },
          "'revolute', 'continuous' or 'prismatic'.")
      .def_readonly("link", &JointInfo::link, "Link moved by the joint.")
      .def_readonly("lower_limit", &JointInfo::lower_limit, "rad or m (-inf for continuous joints).")
      .def_readonly("upper_limit", &JointInfo::upper_limit, "rad or m (+inf for continuous joints).")
      .def_readonly("max_force", &JointInfo::max_force, "URDF effort limit (N m or N; 0 = not given).")
      .def_readonly("max_velocity", &JointInfo::max_velocity, "URDF velocity limit (rad/s or m/s; 0 = not given).")
      .def_readonly("damping", &JointInfo::damping, "N m s/rad or N s/m.")
      .def_readonly("friction", &JointInfo::friction, "N m or N.")
      .def("__repr__", [](const JointInfo& j) {
        return "JointInfo(index=" + std::to_string(j.index) + ", name='" + j.name + "', link=" + std::to_string(j.link) + ")";
      });

  py::class_<ContactPoint>(m, "Contact",
                           "One contact point of the last step (A = the first body of the query). normal_on_b is the "
                           "unit world normal from B towards A; distance is signed (m, negative = penetration); "
                           "normal_force (N) is the force of the last step along the normal; friction_force (3,) N "
                           "world, on A.")
      .def_readonly("body_a", &ContactPoint::body_a)
      .def_readonly("link_a", &ContactPoint::link_a)
      .def_readonly("body_b", &ContactPoint::body_b)
      .def_readonly("link_b", &ContactPoint::link_b)
      .def_property_readonly("position_on_a", [](const ContactPoint& c) { return Eigen::Vector3d(c.position_on_a); },
                             "(3,) m, world.")
      .def_property_readonly("position_on_b", [](const ContactPoint& c) { return Eigen::Vector3d(c.position_on_b); },
                             "(3,) m, world.")
      .def_property_readonly("normal_on_b", [](const ContactPoint& c) { return Eigen::Vector3d(c.normal_on_b); },
                             "(3,) unit, world, from B towards A.")
      .def_readonly("distance", &ContactPoint::distance, "m, signed (negative = penetration).")
      .def_readonly("normal_force", &ContactPoint::normal_force, "N, last step, along normal_on_b (on A).")
      .def_property_readonly("friction_force", [](const ContactPoint& c) { return Eigen::Vector3d(c.friction_force); },
                             "(3,) N, world, on A.")
      .def("__repr__", [](const ContactPoint& c) {
        return "Contact(body_a=" + std::to_string(c.body_a) + ", link_a=" + std::to_string(c.link_a) +
               ", body_b=" + std::to_string(c.body_b) + ", link_b=" + std::to_string(c.link_b) +
               ", distance=" + std::to_string(c.distance) + ")";
      });

  py::class_<Scene>(m, "Scene", py::dynamic_attr(),
                    "A Bullet world (btMultiBodyDynamicsWorld) with URDF bodies and primitive objects.\n\n"
                    "Keyword options (defaults = pybullet's): time_step (s, 1/240), gravity (3,), solver_iterations "
                    "(50), contact_erp, joint_erp, friction_erp, residual_threshold, warmstarting_factor, linear_slop "
                    "(m), collision_margin (m), cone_friction, linear_damping, angular_damping (1/s). Bodies have int "
                    "ids; links use pybullet's numbering (-1 = base) and, like joints, may be given by index or name. "
                    "Poses are 4x4 float64 world transforms, quaternions (x, y, z, w).")
      .def(py::init([](const py::kwargs& options) { return std::make_unique<Scene>(scene_options(options)); }))
      .def_property_readonly("core", [](py::object self) { return self; },
                             "This scene (the object other subsystems' bindings take).")
      .def_property_readonly(
          "options", [](const Scene& s) { return SceneOptions(s.options()); },
          "A copy of the scene's options (they are fixed at construction).")
      .def_property_readonly("time_step", &Scene::time_step, "Fixed step (s).")
      .def_property_readonly("time", &Scene::time, "Simulated time (s).")
      .def_property_readonly("step_count", &Scene::step_count)
      .def_property_readonly("num_bodies", &Scene::num_bodies)
      // ---------------------------------------------------------------- bodies
      .def(
          "load_urdf",
          [](Scene& s, const py::object& urdf_path, const py::object& position, const py::object& orientation,
             bool fixed_base, bool self_collision, const std::string& name, bool merge_fixed_links) {
            return s.load_urdf(existing_file("urdf_path", urdf_path), vec("position", position, 3),
                               vec("orientation", orientation, 4), fixed_base, self_collision, name, merge_fixed_links);
          },
          py::arg("urdf_path"), py::arg("position") = Eigen::Vector3d::Zero().eval(),
          py::arg("orientation") = kIdentityQuat, py::arg("fixed_base") = false, py::arg("self_collision") = false,
          py::arg("name") = "", py::arg("merge_fixed_links") = true,
          "Load a URDF (any tree of revolute/continuous/prismatic/fixed joints) at the base pose (position (3,) m, "
          "orientation (4,) xyzw). merge_fixed_links simulates links on fixed joints as part of their parent's rigid "
          "body (same dynamics, faster; link indices, poses and contacts stay per URDF link; merged links share "
          "contact parameters). Returns the body id. FileNotFoundError for a missing file, "
          "energyaction.errors.FileFormatError (a ValueError) naming the file for a malformed URDF.")
      .def(
          "add_box",
          [](Scene& s, const py::object& size, const py::object& position, const py::object& orientation,
             const py::object& mass, const py::object& rgba, const std::string& name, const py::kwargs& contact) {
            return s.add_box(vec("size", size, 3), vec("position", position, 3), vec("orientation", orientation, 4),
                             object_options(mass, rgba, name, contact));
          },
          py::arg("size"), py::arg("position"), py::arg("orientation") = kIdentityQuat, EA_OBJECT_KWARGS,
          (std::string("Free box; size (3,) full extents (m).") + kObjectDoc).c_str())
      .def(
          "add_sphere",
          [](Scene& s, const py::object& radius, const py::object& position, const py::object& orientation,
             const py::object& mass, const py::object& rgba, const std::string& name, const py::kwargs& contact) {
            return s.add_sphere(number("radius", radius), vec("position", position, 3),
                                vec("orientation", orientation, 4), object_options(mass, rgba, name, contact));
          },
          py::arg("radius"), py::arg("position"), py::arg("orientation") = kIdentityQuat, EA_OBJECT_KWARGS,
          (std::string("Free sphere of radius (m).") + kObjectDoc).c_str())
      .def(
          "add_cylinder",
          [](Scene& s, const py::object& radius, const py::object& length, const py::object& position,
             const py::object& orientation, const py::object& mass, const py::object& rgba, const std::string& name,
             const py::kwargs& contact) {
            return s.add_cylinder(number("radius", radius), number("length", length), vec("position", position, 3),
                                  vec("orientation", orientation, 4), object_options(mass, rgba, name, contact));
          },
          py::arg("radius"), py::arg("length"), py::arg("position"), py::arg("orientation") = kIdentityQuat,
          EA_OBJECT_KWARGS, (std::string("Free cylinder along its local z (radius, full length in m).") + kObjectDoc).c_str())
      .def(
          "add_capsule",
          [](Scene& s, const py::object& radius, const py::object& length, const py::object& position,
             const py::object& orientation, const py::object& mass, const py::object& rgba, const std::string& name,
             const py::kwargs& contact) {
            return s.add_capsule(number("radius", radius), number("length", length), vec("position", position, 3),
                                 vec("orientation", orientation, 4), object_options(mass, rgba, name, contact));
          },
          py::arg("radius"), py::arg("length"), py::arg("position"), py::arg("orientation") = kIdentityQuat,
          EA_OBJECT_KWARGS,
          (std::string("Free capsule along its local z; length = cylindrical part between the cap centres (m).") +
           kObjectDoc)
              .c_str())
      .def(
          "add_mesh",
          [](Scene& s, const py::object& mesh_path, const py::object& position, const py::object& orientation,
             const py::object& scale, const py::object& mass, const py::object& rgba, const std::string& name,
             const py::kwargs& contact) {
            return s.add_mesh(existing_file("mesh_path", mesh_path), vec("scale", scale, 3), vec("position", position, 3),
                              vec("orientation", orientation, 4), object_options(mass, rgba, name, contact));
          },
          py::arg("mesh_path"), py::arg("position"), py::arg("orientation") = kIdentityQuat, py::kw_only(),
          py::arg("scale") = Eigen::Vector3d::Ones().eval(), py::arg("mass") = 0.1, py::arg("rgba") = kObjectRgba,
          py::arg("name") = "",
          (std::string("Convex object from an OBJ/STL mesh (collision: convex hull; inertia from the closed mesh); "
                       "scale (3,).") +
           kObjectDoc)
              .c_str())
      .def("remove_body", &Scene::remove_body, py::arg("body_id"), "Remove a body and the constraints attached to it.")
      .def("body_ids", &Scene::body_ids)
      .def("has_body", &Scene::has_body, py::arg("body_id"))
      .def("body_name", &Scene::body_name, py::arg("body_id"))
      .def(
          "find_body",
          [](const Scene& s, const std::string& name) { return id_or_none(s.find_body(name)); },
          py::arg("name"), "Id of the body called name, or None.")
      .def("is_fixed_base", &Scene::is_fixed_base, py::arg("body_id"))
      .def("mass", &Scene::mass, py::arg("body_id"), "Total mass (kg).")
      // ---------------------------------------------------------------- links and joints
      .def("num_links", &Scene::num_links, py::arg("body_id"), "Number of links other than the base.")
      .def(
          "link_index", [](const Scene& s, int body_id, const py::object& link) { return link_arg(s, body_id, link); },
          py::arg("body_id"), py::arg("link"), "Link index of a name (or an index, checked); -1 = base.")
      .def("link_name", &Scene::link_name, py::arg("body_id"), py::arg("link"))
      .def(
          "link_names",
          [](const Scene& s, int body_id) {
            std::vector<std::string> out;
            for (int l = -1; l < s.num_links(body_id); ++l) out.push_back(s.link_name(body_id, l));
            return out;
          },
          py::arg("body_id"), "All link names, base first (entry k is link k - 1).")
      .def("num_joints", &Scene::num_joints, py::arg("body_id"))
      .def(
          "joint_index", [](const Scene& s, int body_id, const py::object& joint) { return joint_arg(s, body_id, joint); },
          py::arg("body_id"), py::arg("joint"), "Joint index of a name (or an index, checked).")
      .def(
          "joint_info",
          [](const Scene& s, int body_id, const py::object& joint) { return s.joint_info(body_id, joint_arg(s, body_id, joint)); },
          py::arg("body_id"), py::arg("joint"), py::return_value_policy::copy)
      .def(
          "joint_names",
          [](const Scene& s, int body_id) {
            std::vector<std::string> out;
            for (int j = 0; j < s.num_joints(body_id); ++j) out.push_back(s.joint_info(body_id, j).name);
            return out;
          },
          py::arg("body_id"))
      .def("joint_positions", &Scene::joint_positions, py::arg("body_id"), "(num_joints,) rad or m.")
      .def("joint_velocities", &Scene::joint_velocities, py::arg("body_id"), "(num_joints,) rad/s or m/s.")
      .def(
          "set_joint_positions",
          [](Scene& s, int body_id, const py::object& positions, const py::object& velocities) {
            const int n = s.num_joints(body_id);
            s.set_joint_positions(body_id, vec("positions", positions, n),
                                  velocities.is_none() ? Eigen::VectorXd() : vec("velocities", velocities, n));
          },
          py::arg("body_id"), py::arg("positions"), py::arg("velocities") = py::none(),
          "Teleport all joints (num_joints,); velocities default to 0. Position-controlled joints hold the new "
          "position.")
      .def(
          "base_pose", [](const Scene& s, int body_id) { return mat(s.base_pose(body_id)); }, py::arg("body_id"),
          "World pose (4, 4) of the base link frame.")
      .def(
          "set_base_pose",
          [](Scene& s, int body_id, const py::object& position, const py::object& orientation) {
            s.set_base_pose(body_id, vec("position", position, 3), vec("orientation", orientation, 4));
          },
          py::arg("body_id"), py::arg("position"), py::arg("orientation") = kIdentityQuat,
          "Teleport the base (position (3,) m, orientation (4,) xyzw); velocities are kept.")
      .def("base_velocity", &Scene::base_velocity, py::arg("body_id"),
           "(6,) [linear velocity of the base COM (m/s); angular velocity (rad/s)], world frame.")
      .def(
          "set_base_velocity",
          [](Scene& s, int body_id, const py::object& linear, const py::object& angular) {
            s.set_base_velocity(body_id, vec("linear", linear, 3), vec("angular", angular, 3));
          },
          py::arg("body_id"), py::arg("linear") = Eigen::Vector3d::Zero().eval(),
          py::arg("angular") = Eigen::Vector3d::Zero().eval())
      .def(
          "link_pose",
          [](const Scene& s, int body_id, const py::object& link) { return mat(s.link_pose(body_id, link_arg(s, body_id, link))); },
          py::arg("body_id"), py::arg("link"), "World pose (4, 4) of a link frame (URDF frame; -1 = base).")
      .def(
          "link_poses", [](const Scene& s, int body_id) { return ea::bindings::stack_poses(s.link_poses(body_id)); },
          py::arg("body_id"), "World poses (num_links + 1, 4, 4) of all links, base first.")
      .def(
          "link_com",
          [](const Scene& s, int body_id, const py::object& link) { return s.link_com(body_id, link_arg(s, body_id, link)); },
          py::arg("body_id"), py::arg("link"), "World position (3,) of a link's centre of mass.")
      // ---------------------------------------------------------------- control
      .def(
          "set_joint_position_targets",
          [](Scene& s, int body_id, const py::object& targets, const py::object& joints, const py::object& max_forces,
             const py::object& position_gains, const py::object& velocity_gains, const py::object& target_velocities) {
            const std::vector<int> js = joints_arg(s, body_id, joints);
            const Eigen::Index k = static_cast<Eigen::Index>(js.size());
            s.set_joint_position_targets(body_id, per_joint("targets", targets, k), js,
                                         optional_per_joint("max_forces", max_forces, k),
                                         optional_per_joint("position_gains", position_gains, k),
                                         optional_per_joint("velocity_gains", velocity_gains, k),
                                         optional_per_joint("target_velocities", target_velocities, k));
          },
          py::arg("body_id"), py::arg("targets"), py::arg("joints") = py::none(), py::arg("max_forces") = py::none(),
          py::arg("position_gains") = py::none(), py::arg("velocity_gains") = py::none(),
          py::arg("target_velocities") = py::none(),
          "Position control of joints (indices or names; None = all). targets (k,) rad or m; optional (k,) or "
          "scalar: max_forces (N m / N), position_gains and velocity_gains in [0, 1] (None keeps each joint's "
          "setting), target_velocities (feed-forward).")
      .def(
          "set_joint_velocity_targets",
          [](Scene& s, int body_id, const py::object& targets, const py::object& joints, const py::object& max_forces,
             const py::object& velocity_gains) {
            const std::vector<int> js = joints_arg(s, body_id, joints);
            const Eigen::Index k = static_cast<Eigen::Index>(js.size());
            s.set_joint_velocity_targets(body_id, per_joint("targets", targets, k), js,
                                         optional_per_joint("max_forces", max_forces, k),
                                         optional_per_joint("velocity_gains", velocity_gains, k));
          },
          py::arg("body_id"), py::arg("targets"), py::arg("joints") = py::none(), py::arg("max_forces") = py::none(),
          py::arg("velocity_gains") = py::none(), "Velocity control of joints (None = all): targets (k,) rad/s or m/s.")
      .def(
          "set_joint_torques",
          [](Scene& s, int body_id, const py::object& torques, const py::object& joints) {
            const std::vector<int> js = joints_arg(s, body_id, joints);
            s.set_joint_torques(body_id, per_joint("torques", torques, static_cast<Eigen::Index>(js.size())), js);
          },
          py::arg("body_id"), py::arg("torques"), py::arg("joints") = py::none(),
          "Torque control of joints (None = all): torques (k,) N m or N, applied every step.")
      .def(
          "disable_joint_control",
          [](Scene& s, int body_id, const py::object& joints) { s.disable_joint_control(body_id, joints_arg(s, body_id, joints)); },
          py::arg("body_id"), py::arg("joints") = py::none(),
          "Make joints passive (motors off; damping, friction and limits remain).")
      .def(
          "joint_control",
          [](const Scene& s, int body_id, const py::object& joint) {
            const JointControl& c = s.joint_control(body_id, joint_arg(s, body_id, joint));
            const char* mode = c.mode == ControlMode::Position   ? "position"
                               : c.mode == ControlMode::Velocity ? "velocity"
                               : c.mode == ControlMode::Torque   ? "torque"
                                                                 : "none";
            py::dict d;
            d["mode"] = mode;
            d["target_position"] = c.target_position;
            d["target_velocity"] = c.target_velocity;
            d["position_gain"] = c.position_gain;
            d["velocity_gain"] = c.velocity_gain;
            d["max_force"] = c.max_force;
            d["torque"] = c.torque;
            return d;
          },
          py::arg("body_id"), py::arg("joint"),
          "Control state of one joint: mode ('none' | 'position' | 'velocity' | 'torque'), targets, gains.")
      .def("joint_motor_forces", &Scene::joint_motor_forces, py::arg("body_id"),
           "(num_joints,) generalised force of each joint's motor in the last step (N m or N).")
      .def(
          "apply_external_force",
          [](Scene& s, int body_id, const py::object& link, const py::object& force, const py::object& position) {
            s.apply_external_force(body_id, link_arg(s, body_id, link), vec("force", force, 3),
                                   vec("position", position, 3));
          },
          py::arg("body_id"), py::arg("link"), py::arg("force"), py::arg("position"),
          "World force (3,) N at world point position (3,) on link, for the next step only.")
      // ---------------------------------------------------------------- contact material
      .def(
          "contact_params",
          [](const Scene& s, int body_id, const py::object& link) {
            return contact_dict(s.contact_params(body_id, link_arg(s, body_id, link)));
          },
          py::arg("body_id"), py::arg("link") = -1,
          "Contact parameters of a link (the keywords of set_contact_params).")
      .def(
          "set_contact_params",
          [](Scene& s, int body_id, const py::object& link, const py::kwargs& params) {
            std::vector<int> links;
            if (link.is_none()) {
              for (int l = -1; l < s.num_links(body_id); ++l) links.push_back(l);
            } else {
              links.push_back(link_arg(s, body_id, link));
            }
            for (int l : links) s.set_contact_params(body_id, l, contact_params(params, s.contact_params(body_id, l)));
          },
          py::arg("body_id"), py::arg("link") = py::none(),
          "Update contact parameters of link (None = every link): lateral_friction, spinning_friction (m), "
          "rolling_friction (m), restitution, contact_stiffness (N/m; 0 = rigid), contact_damping (N s/m), "
          "friction_anchor. Unspecified parameters keep their value.")
      .def(
          "set_rgba",
          [](Scene& s, int body_id, const py::object& rgba, const py::object& link) {
            const int l = link.is_none() ? kAnyLink : link_arg(s, body_id, link);
            s.set_rgba(body_id, l, vec("rgba", rgba, 4).cast<float>());
          },
          py::arg("body_id"), py::arg("rgba"), py::arg("link") = py::none(),
          "Colour (4,) in [0, 1] of link's visuals (None = all links).")
      // ---------------------------------------------------------------- stepping, contacts
      .def(
          "step",
          [](Scene& s, const py::object& num_steps) {
            if (!is_integer(num_steps) || py::int_(num_steps).cast<long long>() < 0)
              value_error("num_steps: expected an integer >= 0, got " + repr_of(num_steps));
            const int n = num_steps.cast<int>();
            py::gil_scoped_release release;
            s.step(n);
          },
          py::arg("num_steps") = 1, "Advance num_steps fixed steps (GIL released).")
      .def(
          "contacts",
          [](const Scene& s, const py::object& body_a, const py::object& body_b, const py::object& link_a,
             const py::object& link_b, const py::object& max_distance) {
            auto link = [&](const py::object& body, const py::object& l, const char* name, const char* body_name) {
              if (l.is_none()) return kAnyLink;
              if (body.is_none()) value_error(std::string(name) + ": a link needs its body (" + body_name + ")");
              return link_arg(s, body.cast<int>(), l, name);
            };
            const int la = link(body_a, link_a, "link_a", "body_a"), lb = link(body_b, link_b, "link_b", "body_b");
            return s.contacts(body_a.is_none() ? kAnyBody : body_a.cast<int>(),
                              body_b.is_none() ? kAnyBody : body_b.cast<int>(), la, lb,
                              number("max_distance", max_distance));
          },
          py::arg("body_a") = py::none(), py::arg("body_b") = py::none(), py::arg("link_a") = py::none(),
          py::arg("link_b") = py::none(), py::arg("max_distance") = 0.001,
          "Contact points (Contact) of the last step between (body_a, link_a) and (body_b, link_b); None = any. "
          "Points farther apart than max_distance (m) are left out.")
      .def(
          "in_contact",
          [](const Scene& s, int body_a, int body_b, const py::object& max_distance) {
            return s.in_contact(body_a, body_b, number("max_distance", max_distance));
          },
          py::arg("body_a"), py::arg("body_b"), py::arg("max_distance") = 0.001)
      // ---------------------------------------------------------------- constraints
      .def(
          "add_fixed_constraint",
          [](Scene& s, int parent_body, const py::object& parent_link, int child_body, const py::object& child_link,
             const py::object& max_force) {
            return s.add_fixed_constraint(parent_body, link_arg(s, parent_body, parent_link, "parent_link"), child_body,
                                          link_arg(s, child_body, child_link, "child_link"),
                                          number("max_force", max_force));
          },
          py::arg("parent_body"), py::arg("parent_link"), py::arg("child_body"), py::arg("child_link"),
          py::arg("max_force") = 1000.0,
          "Weld child to parent at their current relative pose (force bound N). Returns its id.")
      .def(
          "add_gear_constraint",
          [](Scene& s, int body_id, const py::object& joint_a, const py::object& joint_b, const py::object& ratio,
             const py::object& offset, const py::object& max_force) {
            return s.add_gear_constraint(body_id, joint_arg(s, body_id, joint_a, "joint_a"),
                                         joint_arg(s, body_id, joint_b, "joint_b"), number("ratio", ratio),
                                         number("offset", offset), number("max_force", max_force));
          },
          py::arg("body_id"), py::arg("joint_a"), py::arg("joint_b"), py::arg("ratio") = -1.0, py::arg("offset") = 0.0,
          py::arg("max_force") = 1000.0, "Couple two joints of a body: q_a + ratio * q_b = offset. Returns its id.")
      .def("remove_constraint", &Scene::remove_constraint, py::arg("constraint_id"))
      .def("has_constraint", &Scene::has_constraint, py::arg("constraint_id"))
      .def("constraint_ids", &Scene::constraint_ids)
      // ---------------------------------------------------------------- state
      .def("snapshot", &Scene::snapshot,
           "Full state (bodies, joints, motor targets, constraints, contacts, time) for fast resets.")
      .def(
          "restore",
          [](Scene& s, const py::object& snapshot) {
            if (!py::isinstance<Snapshot>(snapshot))
              value_error("snapshot: expected a Scene.snapshot() result, got " +
                          py::str(py::type::of(snapshot).attr("__name__")).cast<std::string>());
            s.restore(snapshot.cast<const Snapshot&>());
          },
          py::arg("snapshot"), "Restore a snapshot of this scene (the set of bodies must be unchanged).")
      .def("state_vector", &Scene::state_vector,
           "All bodies' base poses/velocities and joint positions/velocities, concatenated (determinism checks).")
      .def(
          "visual_instances",
          [](const Scene& s) {
            py::list out;
            for (const auto& v : s.visual_instances()) {
              py::dict d;
              d["type"] = shape_name(v.type);
              d["size"] = v.size;
              d["world_from_shape"] = mat(v.world_from_shape);
              d["rgba"] = Eigen::Vector4d(v.rgba.cast<double>());
              d["segmentation_id"] = v.segmentation_id;
              if (v.mesh) {
                Eigen::MatrixXd verts(v.mesh->vertices.size(), 3);
                for (size_t i = 0; i < v.mesh->vertices.size(); ++i) verts.row(i) = v.mesh->vertices[i].cast<double>().transpose();
                Eigen::MatrixXi tris(v.mesh->triangles.size(), 3);
                for (size_t i = 0; i < v.mesh->triangles.size(); ++i) tris.row(i) = v.mesh->triangles[i].transpose();
                d["vertices"] = verts;
                d["triangles"] = tris;
              }
              out.append(d);
            }
            return out;
          },
          "Visual shapes at current poses: dicts with type, size, world_from_shape (4, 4), rgba (4,), segmentation_id, "
          "and vertices/triangles for meshes.")
      .def("__repr__", [](const Scene& s) {
        char buf[128];
        std::snprintf(buf, sizeof(buf), "Scene(bodies=%d, time=%.4f s, time_step=%.6g s)", s.num_bodies(), s.time(),
                      s.time_step());
        return std::string(buf);
      });
}
