// energyaction._core.kinematics: serial chains (FK, Jacobians, IK), capsules, Panda helpers.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "common/types.hpp"
#include "bindings/pose_arrays.hpp"
#include "kinematics/chain.hpp"
#include "urdf/model.hpp"

namespace py = pybind11;
using namespace ea::kinematics;
using ea::bindings::stack_poses;
using ea::bindings::to_isometry;

namespace {

py::dict capsules_dict(const std::vector<int>& link, const std::vector<Eigen::Vector3d>& a,
                       const std::vector<Eigen::Vector3d>& b, const std::vector<double>& radius) {
  const py::ssize_t k = static_cast<py::ssize_t>(link.size());
  py::array_t<int> li(k);
  py::array_t<double> pa({k, py::ssize_t(3)}), pb({k, py::ssize_t(3)}), rr(k);
  auto l = li.mutable_unchecked<1>();
  auto ua = pa.mutable_unchecked<2>(), ub = pb.mutable_unchecked<2>();
  auto ur = rr.mutable_unchecked<1>();
  for (py::ssize_t i = 0; i < k; ++i) {
    l(i) = link[i];
    ur(i) = radius[i];
    for (int c = 0; c < 3; ++c) {
      ua(i, c) = a[i][c];
      ub(i, c) = b[i][c];
    }
  }
  py::dict d;
  d["link_index"] = li;
  d["a"] = pa;
  d["b"] = pb;
  d["radius"] = rr;
  return d;
}

template <typename C>
py::dict capsules_to_dict(const std::vector<C>& caps) {
  std::vector<int> link;
  std::vector<Eigen::Vector3d> a, b;
  std::vector<double> r;
  for (const auto& c : caps) {
    link.push_back(c.link_index);
    a.push_back(c.a);
    b.push_back(c.b);
    r.push_back(c.radius);
  }
  return capsules_dict(link, a, b, r);
}

}  // namespace

void bind_kinematics(py::module_& m) {
  m.doc() = "Serial kinematic chains from URDF: FK, Jacobians, damped-least-squares IK, link capsules";

  // The URDF model (cpp/urdf) is shared by kinematics and sim; its Python-side pieces are bound
  // here, in the first submodule, and the sim module re-exports them.
  py::enum_<JointType>(m, "JointType", "URDF joint type (shared with energyaction._core.sim.JointType)")
      .value("fixed", JointType::Fixed)
      .value("revolute", JointType::Revolute)
      .value("continuous", JointType::Continuous)
      .value("prismatic", JointType::Prismatic);
  // A bad URDF or mesh file raises energyaction.errors.FileFormatError (a ValueError; README "Errors").
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ea::urdf::FileFormatError& e) {
      py::object type = py::reinterpret_borrow<py::object>(PyExc_ValueError);
      try {
        type = py::module_::import("energyaction.errors").attr("FileFormatError");
      } catch (py::error_already_set&) {  // _core used without the package: a plain ValueError
      }
      PyErr_SetString(type.ptr(), e.what());
    }
  });

  py::class_<IkOptions>(m, "IkOptions", "Options of Chain.ik (see chain.hpp for meaning and units)")
      .def(py::init<>())
      .def_readwrite("max_iterations", &IkOptions::max_iterations)
      .def_readwrite("position_tolerance", &IkOptions::position_tolerance)
      .def_readwrite("orientation_tolerance", &IkOptions::orientation_tolerance)
      .def_readwrite("damping", &IkOptions::damping)
      .def_readwrite("use_orientation", &IkOptions::use_orientation)
      .def_readwrite("rest_pose", &IkOptions::rest_pose)
      .def_readwrite("null_space_gain", &IkOptions::null_space_gain)
      .def_readwrite("max_step", &IkOptions::max_step)
      .def_readwrite("limit_margin", &IkOptions::limit_margin)
      .def_readwrite("num_restarts", &IkOptions::num_restarts)
      .def_readwrite("seed", &IkOptions::seed);

  py::class_<IkResult>(m, "IkResult")
      .def_property_readonly("q", [](const IkResult& r) { return Eigen::VectorXd(r.q); })
      .def_readonly("converged", &IkResult::converged)
      .def_readonly("position_error", &IkResult::position_error)
      .def_readonly("orientation_error", &IkResult::orientation_error)
      .def_readonly("iterations", &IkResult::iterations)
      .def_readonly("restarts", &IkResult::restarts)
      .def_readonly("status", &IkResult::status);

  py::class_<Chain>(m, "Chain")
      .def_static("from_urdf", &Chain::from_urdf, py::arg("path"), py::arg("base_link"), py::arg("tip_link"))
      .def_static("from_urdf_string", &Chain::from_urdf_string, py::arg("xml"), py::arg("base_link"),
                  py::arg("tip_link"), py::arg("source_name") = "<string>")
      .def("copy", [](const Chain& c) { return Chain(c); })
      .def_property_readonly("num_joints", &Chain::num_joints)
      .def_property_readonly("joint_names", &Chain::joint_names)
      .def_property_readonly("joint_types", &Chain::joint_types)
      .def_property_readonly("link_names", &Chain::link_names)
      .def_property_readonly("joint_child_links", &Chain::joint_child_links)
      .def_property_readonly("lower_limits", &Chain::lower_limits)
      .def_property_readonly("upper_limits", &Chain::upper_limits)
      .def_property_readonly("velocity_limits", &Chain::velocity_limits)
      .def_property_readonly("effort_limits", &Chain::effort_limits)
      .def_property_readonly("source", &Chain::source)
      .def("link_index", &Chain::link_index, py::arg("link"))
      .def("set_base_pose",
           [](Chain& c, const Eigen::Matrix4d& world_from_base) {
             c.set_base_pose(to_isometry(world_from_base, "world_from_base"));
           },
           py::arg("world_from_base"))
      .def("base_pose", [](const Chain& c) { return Eigen::Matrix4d(c.base_pose().matrix()); })
      .def("forward", [](const Chain& c, const Eigen::VectorXd& q) { return Eigen::Matrix4d(c.forward(q).matrix()); },
           py::arg("q"))
      .def("link_poses", [](const Chain& c, const Eigen::VectorXd& q) { return stack_poses(c.link_poses(q)); },
           py::arg("q"))
      .def("jacobian", [](const Chain& c, const Eigen::VectorXd& q) { return Eigen::MatrixXd(c.jacobian(q)); },
           py::arg("q"))
      .def("jacobian_pseudo_inverse",
           [](const Chain& c, const Eigen::VectorXd& q, double damping) {
             return Eigen::MatrixXd(c.jacobian_pseudo_inverse(q, damping));
           },
           py::arg("q"), py::arg("damping") = 0.0)
      .def("point_jacobian",
           [](const Chain& c, const Eigen::VectorXd& q, int link_index, const Eigen::Vector3d& point_world) {
             return Eigen::MatrixXd(c.point_jacobian(q, link_index, point_world));
           },
           py::arg("q"), py::arg("link_index"), py::arg("point_world"))
      .def("ik",
           [](const Chain& c, const Eigen::Matrix4d& target, const Eigen::VectorXd& q_init, const IkOptions& options) {
             const Eigen::Isometry3d t = to_isometry(target, "target");
             py::gil_scoped_release release;
             return c.ik(t, q_init, options);
           },
           py::arg("target"), py::arg("q_init"), py::arg("options") = IkOptions())
      .def("clamp", &Chain::clamp, py::arg("q"))
      .def("within_limits", &Chain::within_limits, py::arg("q"), py::arg("tolerance") = 0.0)
      .def("random_configuration",
           [](const Chain& c, std::uint64_t seed) {
             std::mt19937_64 rng(seed);
             return c.random_configuration(rng);
           },
           py::arg("seed"))
      .def("capsules", [](const Chain& c) { return capsules_to_dict(c.capsules()); })
      .def("set_capsules",
           [](Chain& c, const Eigen::VectorXi& link_index, const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
              const Eigen::VectorXd& radius) {
             const Eigen::Index k = link_index.size();
             ea::require_shape(a, k, 3, "a");
             ea::require_shape(b, k, 3, "b");
             ea::require(radius.size() == k, "radius", "expected " + std::to_string(k) + " values");
             std::vector<LinkCapsule> caps(k);
             for (Eigen::Index i = 0; i < k; ++i) caps[i] = {link_index[i], a.row(i).transpose(), b.row(i).transpose(), radius[i]};
             c.set_capsules(std::move(caps));
           },
           py::arg("link_index"), py::arg("a"), py::arg("b"), py::arg("radius"))
      .def("link_capsules", [](const Chain& c, const Eigen::VectorXd& q) { return capsules_to_dict(c.link_capsules(q)); },
           py::arg("q"));

  m.def("segment_distance",
        [](const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& q0, const Eigen::Vector3d& q1) {
          const SegmentDistance d = segment_distance(p0, p1, q0, q1);
          return py::make_tuple(d.distance, d.s, d.t, d.point_a, d.point_b);
        },
        py::arg("p0"), py::arg("p1"), py::arg("q0"), py::arg("q1"),
        "Closest points of segments p0-p1 and q0-q1: (distance, s, t, point_a, point_b)");
  m.def("min_link_distance",
        [](const Chain& chain_a, const Eigen::VectorXd& q_a, const Chain& chain_b, const Eigen::VectorXd& q_b,
           bool with_gradient) {
          LinkDistance d;
          {
            py::gil_scoped_release release;
            d = min_link_distance(chain_a, q_a, chain_b, q_b, with_gradient);
          }
          py::dict out;
          out["distance"] = d.distance;
          out["capsule_a"] = d.capsule_a;
          out["capsule_b"] = d.capsule_b;
          out["point_a"] = d.point_a;
          out["point_b"] = d.point_b;
          if (with_gradient) {
            out["gradient_a"] = d.gradient_a;
            out["gradient_b"] = d.gradient_b;
          }
          return out;
        },
        py::arg("chain_a"), py::arg("q_a"), py::arg("chain_b"), py::arg("q_b"), py::arg("with_gradient") = true);
  m.def("dual_arm_base_pose", [](const std::string& arm) { return Eigen::Matrix4d(dual_arm_base_pose(arm).matrix()); },
        py::arg("arm"));
  m.def("panda_chain", &panda_chain, py::arg("urdf_path"), py::arg("arm"), py::arg("tip_link") = "panda_grasptarget");
  m.def("panda_home_q", []() { return Eigen::VectorXd(panda_home_q()); });
  m.attr("dual_arm_base_y") = kDualArmBaseY;
}
