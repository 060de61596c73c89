// energyaction._core.energy: action codec, coordination / compositional / total energies,
// coordination guidance (GuidedField), landscapes, energy-aware samplers (docs/design.md §2, §4, §5).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings/field_binding.hpp"
#include "energy/energy_aware.hpp"
#include "energy/action_codec.hpp"
#include "energy/compositional.hpp"
#include "energy/coordination.hpp"
#include "energy/guidance.hpp"
#include "energy/landscape.hpp"
#include "kinematics/chain.hpp"
#include "nn/network.hpp"

namespace py = pybind11;
using namespace ea;
using namespace ea::energy;
using ConstRef = Eigen::Ref<const RowMatrixXd>;
using ConstVec = Eigen::Ref<const Eigen::VectorXd>;

namespace {

py::array_t<double> to_numpy(const RowMatrixXd& m) {
  py::array_t<double> a({m.rows(), m.cols()});
  std::copy(m.data(), m.data() + m.size(), a.mutable_data());
  return a;
}

py::array_t<double> to_numpy(const Eigen::VectorXd& v) {
  py::array_t<double> a(v.size());
  std::copy(v.data(), v.data() + v.size(), a.mutable_data());
  return a;
}

py::array_t<int> to_numpy(const Eigen::VectorXi& v) {
  py::array_t<int> a(v.size());
  std::copy(v.data(), v.data() + v.size(), a.mutable_data());
  return a;
}

GradientMode parse_gradient(const std::string& gradient) {
  if (gradient == "none") return GradientMode::none;
  if (gradient == "total") return GradientMode::total;
  if (gradient == "per_term") return GradientMode::per_term;
  throw std::invalid_argument("gradient: expected 'none', 'total' or 'per_term', got '" + gradient + "'");
}

JointTermMode parse_joint_mode(const std::string& mode) {
  if (mode == "joint_space") return JointTermMode::joint_space;
  if (mode == "link_distance") return JointTermMode::link_distance;
  throw std::invalid_argument("joint_mode: expected 'joint_space' or 'link_distance', got '" + mode + "'");
}

std::string joint_mode_name(JointTermMode mode) {
  return mode == JointTermMode::joint_space ? "joint_space" : "link_distance";
}

EndEffectorTermMode parse_ee_mode(const std::string& mode) {
  if (mode == "tcp_distance") return EndEffectorTermMode::tcp_distance;
  if (mode == "hand_capsules") return EndEffectorTermMode::hand_capsules;
  throw std::invalid_argument("ee_mode: expected 'tcp_distance' or 'hand_capsules', got '" + mode + "'");
}

std::string ee_mode_name(EndEffectorTermMode mode) {
  return mode == EndEffectorTermMode::tcp_distance ? "tcp_distance" : "hand_capsules";
}

std::shared_ptr<const kinematics::Chain> chain_copy(const py::object& chain, const char* name) {
  if (chain.is_none()) throw std::invalid_argument(std::string(name) + ": expected a kinematic chain, got None");
  if (!py::isinstance<kinematics::Chain>(chain))
    throw std::invalid_argument(std::string(name) + ": expected an energyaction._core.kinematics.Chain");
  return std::make_shared<const kinematics::Chain>(chain.cast<const kinematics::Chain&>());
}

py::dict coordination_dict(const CoordinationEval& ev) {
  py::dict d;
  d["energy"] = to_numpy(ev.energy);
  d["terms"] = to_numpy(ev.terms);
  d["weights"] = to_numpy(ev.weights);
  d["grad"] = to_numpy(ev.grad);
  d["term_grads"] = to_numpy(ev.term_grads);
  d["joints"] = to_numpy(ev.joints);
  RowMatrixXd conv = ev.ik_converged.cast<double>().matrix();
  d["ik_converged"] = to_numpy(conv);
  d["ik_error"] = to_numpy(ev.ik_error);
  d["link_distance"] = to_numpy(ev.link_distance);
  d["hand_clearance"] = to_numpy(ev.hand_clearance);
  return d;
}

py::dict total_dict(const TotalEval& ev) {
  py::dict d;
  d["total"] = to_numpy(ev.total);
  d["comp"] = to_numpy(ev.comp);
  d["coord"] = to_numpy(ev.coord);
  d["terms"] = to_numpy(ev.terms);
  d["weights"] = to_numpy(ev.weights);
  d["action"] = to_numpy(ev.action);
  return d;
}

py::object field_object(const denoise::FieldPtr& f) {
  auto mutable_ptr = std::const_pointer_cast<denoise::Field>(f);
  if (auto pf = std::dynamic_pointer_cast<bindings::PythonField>(mutable_ptr)) return pf->wrapped();
  return py::cast(mutable_ptr);
}

py::list matrices(const std::vector<RowMatrixXd>& ms) {
  py::list out;
  for (const auto& m : ms) out.append(to_numpy(m));
  return out;
}

}  // namespace

void bind_energy(py::module_& m) {
  m.doc() = "Energies of EnergyAction (docs/design.md §4-5): codec, coordination, compositional, guidance, landscapes, "
            "energy-aware denoising";

  m.attr("term_names") = py::cast(std::vector<std::string>(term_names().begin(), term_names().end()));
  m.attr("history_dim") = kHistoryDim;
  m.attr("joints_dim") = kJointsDim;
  m.attr("context_dim") = kContextDim;
  m.attr("weight_input_dim") = kWeightInputDim;
  m.def("default_box_lower_relative", &default_box_lower_relative);
  m.def("default_box_upper_relative", &default_box_upper_relative);

  // ---------------------------------------------------------------- codec
  py::class_<ArmCodec>(m, "ArmCodec")
      .def(py::init<>())
      .def(py::init<const Eigen::Vector3d&, const Eigen::Vector3d&>(), py::arg("lower"), py::arg("upper"))
      .def_static("for_base", &ArmCodec::for_base, py::arg("base_position"))
      .def_property_readonly("lower", &ArmCodec::lower)
      .def_property_readonly("upper", &ArmCodec::upper)
      .def("encode", &ArmCodec::encode, py::arg("action"))
      .def("decode", &ArmCodec::decode, py::arg("x"))
      .def("decode_jacobian", &ArmCodec::decode_jacobian, py::arg("x"))
      .def("decode_vjp", &ArmCodec::decode_vjp, py::arg("x"), py::arg("grad_action"));

  py::class_<BimanualCodec>(m, "BimanualCodec")
      .def(py::init<>())
      .def(py::init<const ArmCodec&, const ArmCodec&>(), py::arg("left"), py::arg("right"))
      .def_property_readonly("left", &BimanualCodec::left)
      .def_property_readonly("right", &BimanualCodec::right)
      .def("encode", &BimanualCodec::encode, py::arg("action"))
      .def("decode", &BimanualCodec::decode, py::arg("x"))
      .def("decode_jacobian", &BimanualCodec::decode_jacobian, py::arg("x"))
      .def("decode_vjp", &BimanualCodec::decode_vjp, py::arg("x"), py::arg("grad_action"));

  // ---------------------------------------------------------------- coordination
  py::class_<CoordinationParams>(m, "CoordinationParams")
      .def(py::init<>())
      .def_readwrite("d_ee", &CoordinationParams::d_ee)
      .def_readwrite("d_joint", &CoordinationParams::d_joint)
      .def_readwrite("d_link", &CoordinationParams::d_link)
      .def_property(
          "joint_mode", [](const CoordinationParams& p) { return joint_mode_name(p.joint_mode); },
          [](CoordinationParams& p, const std::string& mode) { p.joint_mode = parse_joint_mode(mode); })
      .def_property(
          "ee_mode", [](const CoordinationParams& p) { return ee_mode_name(p.ee_mode); },
          [](CoordinationParams& p, const std::string& mode) { p.ee_mode = parse_ee_mode(mode); })
      .def_readwrite("d_hand", &CoordinationParams::d_hand)
      .def_readwrite("hand_half_width", &CoordinationParams::hand_half_width)
      .def_readwrite("hand_radius", &CoordinationParams::hand_radius)
      .def_readwrite("hand_offset", &CoordinationParams::hand_offset)
      .def_readwrite("sync_eps", &CoordinationParams::sync_eps)
      .def_readwrite("distance_eps", &CoordinationParams::distance_eps)
      .def_readwrite("lam", &CoordinationParams::lam)
      .def_readwrite("temperature", &CoordinationParams::temperature)
      .def_readwrite("ik_max_iterations", &CoordinationParams::ik_max_iterations)
      .def_readwrite("ik_position_tolerance", &CoordinationParams::ik_position_tolerance)
      .def_readwrite("ik_orientation_tolerance", &CoordinationParams::ik_orientation_tolerance)
      .def_readwrite("ik_damping", &CoordinationParams::ik_damping)
      .def_readwrite("pinv_damping", &CoordinationParams::pinv_damping)
      .def("validate", &CoordinationParams::validate);

  m.def(
      "hand_clearance",
      [](const ConstRef& action, const CoordinationParams& params) {
        return Eigen::VectorXd(hand_clearance(action, params));
      },
      py::arg("action"), py::arg("params"),
      "Hand-capsule clearance (m) of B bimanual actions (B×16), params' hand geometry.");

  py::class_<CoordinationEnergy, std::shared_ptr<CoordinationEnergy>>(m, "CoordinationEnergy")
      .def(py::init([](const CoordinationParams& params, const py::object& left_chain, const py::object& right_chain,
                       std::shared_ptr<nn::Network> weight_network) {
             return std::make_shared<CoordinationEnergy>(params, chain_copy(left_chain, "left_chain"),
                                                         chain_copy(right_chain, "right_chain"), weight_network);
           }),
           py::arg("params"), py::arg("left_chain"), py::arg("right_chain"), py::arg("weight_network") = py::none())
      .def_property_readonly("params", &CoordinationEnergy::params)
      .def_property_readonly("has_weight_network", [](const CoordinationEnergy& e) { return e.weight_network() != nullptr; })
      .def(
          "evaluate",
          [](const CoordinationEnergy& e, const ConstRef& action, const ConstRef& history, const ConstRef& joints,
             const std::string& gradient) {
            const GradientMode mode = parse_gradient(gradient);
            CoordinationEval ev;
            {
              py::gil_scoped_release release;
              e.evaluate(action, history, joints, mode, ev);
            }
            return coordination_dict(ev);
          },
          py::arg("action"), py::arg("history"), py::arg("joints"), py::arg("gradient") = "total")
      .def(
          "weights",
          [](const CoordinationEnergy& e, const ConstRef& action, const ConstRef& history) {
            py::gil_scoped_release release;
            return e.weights(action, history);
          },
          py::arg("action"), py::arg("history"));

  // ---------------------------------------------------------------- compositional / total
  py::class_<CompositionalEnergy, std::shared_ptr<CompositionalEnergy>>(m, "CompositionalEnergy")
      .def(py::init([](const py::object& left, const py::object& right, std::vector<double> probe_times,
                       std::uint64_t seed) {
             if (left.is_none()) throw std::invalid_argument("left: expected a field, got None");
             if (right.is_none()) throw std::invalid_argument("right: expected a field, got None");
             return std::make_shared<CompositionalEnergy>(bindings::as_field(left), bindings::as_field(right),
                                                          std::move(probe_times), seed);
           }),
           py::arg("left"), py::arg("right"), py::arg("probe_times") = std::vector<double>{0.3, 0.7},
           py::arg("seed") = 0)
      .def_property_readonly("cond_dim", &CompositionalEnergy::cond_dim)
      .def_property_readonly("left_cond_dim", &CompositionalEnergy::left_cond_dim)
      .def_property_readonly("right_cond_dim", &CompositionalEnergy::right_cond_dim)
      .def_property_readonly("probe_times", &CompositionalEnergy::probe_times)
      .def_property_readonly("probe_noise", [](const CompositionalEnergy& e) { return to_numpy(e.probe_noise()); })
      .def_property_readonly("left", [](const CompositionalEnergy& e) { return field_object(e.left_field()); })
      .def_property_readonly("right", [](const CompositionalEnergy& e) { return field_object(e.right_field()); })
      .def(
          "evaluate",
          [](const CompositionalEnergy& e, const ConstRef& x1, const ConstRef& cond) {
            py::gil_scoped_release release;
            return Eigen::VectorXd(e.evaluate(x1, cond));
          },
          py::arg("x1"), py::arg("cond"))
      .def(
          "evaluate_per_arm",
          [](const CompositionalEnergy& e, const ConstRef& x1, const ConstRef& cond) {
            py::gil_scoped_release release;
            return e.evaluate_per_arm(x1, cond);
          },
          py::arg("x1"), py::arg("cond"));

  py::class_<TotalEnergy, std::shared_ptr<TotalEnergy>>(m, "TotalEnergy")
      .def(py::init([](std::shared_ptr<CompositionalEnergy> comp, std::shared_ptr<CoordinationEnergy> coord,
                       const BimanualCodec& codec, int composed_cond_dim) {
             return std::make_shared<TotalEnergy>(comp, coord, codec, composed_cond_dim);
           }),
           py::arg("compositional"), py::arg("coordination"), py::arg("codec"), py::arg("composed_cond_dim"))
      .def_property_readonly("cond_dim", &TotalEnergy::cond_dim)
      .def_property_readonly("composed_cond_dim", &TotalEnergy::composed_cond_dim)
      .def_property_readonly("codec", &TotalEnergy::codec)
      .def_property_readonly("compositional",
                             [](const TotalEnergy& e) { return std::const_pointer_cast<CompositionalEnergy>(e.compositional()); })
      .def_property_readonly("coordination",
                             [](const TotalEnergy& e) { return std::const_pointer_cast<CoordinationEnergy>(e.coordination()); })
      .def(
          "evaluate",
          [](const TotalEnergy& e, const ConstRef& x1, const ConstRef& cond) {
            TotalEval ev;
            {
              py::gil_scoped_release release;
              e.evaluate(x1, cond, ev);
            }
            return total_dict(ev);
          },
          py::arg("x1"), py::arg("cond"));

  // ---------------------------------------------------------------- guidance
  py::class_<GammaSchedule>(m, "GammaSchedule")
      .def(py::init([](double gamma_max, double power, double s_start, double s_end, double max_norm,
                       const std::vector<double>& fixed_weights) {
             GammaSchedule g{gamma_max, power, s_start, s_end, max_norm};
             if (static_cast<int>(fixed_weights.size()) != kNumTerms)
               throw std::invalid_argument("fixed_weights: expected " + std::to_string(kNumTerms) + " values, got " +
                                           std::to_string(fixed_weights.size()));
             std::copy(fixed_weights.begin(), fixed_weights.end(), g.fixed_weights.begin());
             g.validate();
             return g;
           }),
           py::arg("gamma_max") = 1.0, py::arg("power") = 2.0, py::arg("s_start") = 0.0, py::arg("s_end") = 1.0,
           py::arg("max_norm") = 1.0, py::arg("fixed_weights") = std::vector<double>(kNumTerms, 0.0))
      .def_property_readonly("fixed_weights", [](const GammaSchedule& g) {
        return std::vector<double>(g.fixed_weights.begin(), g.fixed_weights.end());
      })
      .def_readonly("gamma_max", &GammaSchedule::gamma_max)
      .def_readonly("power", &GammaSchedule::power)
      .def_readonly("s_start", &GammaSchedule::s_start)
      .def_readonly("s_end", &GammaSchedule::s_end)
      .def_readonly("max_norm", &GammaSchedule::max_norm)
      .def("__call__", &GammaSchedule::operator(), py::arg("s"));

  py::class_<GuidedField, denoise::Field, std::shared_ptr<GuidedField>>(m, "GuidedField")
      .def(py::init([](const py::object& composed, std::shared_ptr<CoordinationEnergy> energy, const BimanualCodec& codec,
                       const GammaSchedule& gamma) {
             if (composed.is_none()) throw std::invalid_argument("composed: expected a field, got None");
             return std::make_shared<GuidedField>(bindings::as_field(composed), energy, codec, gamma);
           }),
           py::arg("composed"), py::arg("energy"), py::arg("codec"), py::arg("gamma"))
      .def_property_readonly("composed_cond_dim", &GuidedField::composed_cond_dim)
      .def_property_readonly("gamma", &GuidedField::gamma)
      .def_property_readonly("codec", &GuidedField::codec)
      .def_property_readonly("composed", [](const GuidedField& g) { return field_object(g.composed()); })
      .def_property_readonly("energy",
                             [](const GuidedField& g) { return std::const_pointer_cast<CoordinationEnergy>(g.energy()); });

  // ---------------------------------------------------------------- landscapes
  m.def(
      "landscape",
      [](const TotalEnergy& energy, const ConstVec& action, const ConstRef& cond, int axis0, const ConstVec& values0,
         int axis1, const ConstVec& values1, int chunk) {
        Landscape L;
        {
          py::gil_scoped_release release;
          L = landscape(energy, action, cond, axis0, values0, axis1, values1, chunk);
        }
        py::dict d;
        d["total"] = to_numpy(L.total);
        d["comp"] = to_numpy(L.comp);
        d["coord"] = to_numpy(L.coord);
        d["terms"] = matrices(L.terms);
        return d;
      },
      py::arg("energy"), py::arg("action"), py::arg("cond"), py::arg("axis0"), py::arg("values0"), py::arg("axis1"),
      py::arg("values1"), py::arg("chunk") = 4096);

  // ---------------------------------------------------------------- energy-aware denoising
  py::class_<EnergyAwareParams>(m, "EnergyAwareParams")
      .def(py::init([](double tau_low, double tau_high, int k_max, int k_min) {
             EnergyAwareParams p{tau_low, tau_high, k_max, k_min};
             p.validate();
             return p;
           }),
           py::arg("tau_low") = 4.0, py::arg("tau_high") = 10.0, py::arg("k_max") = 5, py::arg("k_min") = 1)
      .def_readonly("tau_low", &EnergyAwareParams::tau_low)
      .def_readonly("tau_high", &EnergyAwareParams::tau_high)
      .def_readonly("k_max", &EnergyAwareParams::k_max)
      .def_readonly("k_min", &EnergyAwareParams::k_min);

  py::class_<EnergyAwareResult>(m, "EnergyAwareResult")
      .def_property_readonly("samples", [](const EnergyAwareResult& r) { return to_numpy(r.x); })
      .def_property_readonly("steps", [](const EnergyAwareResult& r) { return to_numpy(r.steps); })
      .def_property_readonly("field_evaluations", [](const EnergyAwareResult& r) { return to_numpy(r.field_evaluations); })
      .def_property_readonly("energy_evaluations",
                             [](const EnergyAwareResult& r) { return to_numpy(r.energy_evaluations); })
      .def_property_readonly("energy_trace",
                             [](const EnergyAwareResult& r) {
                               py::list out;
                               for (const auto& t : r.energy_trace)
                                 out.append(to_numpy(Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(
                                     t.data(), static_cast<Eigen::Index>(t.size())))));
                               return out;
                             })
      .def_property_readonly("term_trace", [](const EnergyAwareResult& r) { return matrices(r.term_trace); })
      .def_property_readonly("trajectory", [](const EnergyAwareResult& r) { return matrices(r.trajectory); })
      .def_property_readonly("x1_hat_trace", [](const EnergyAwareResult& r) { return matrices(r.x1_hat_trace); })
      .def_property_readonly("wall_time_us", [](const EnergyAwareResult& r) { return r.wall_time_us; })
      .def_property_readonly("batched_field_calls", [](const EnergyAwareResult& r) { return r.batched_field_calls; });

  m.def("adaptive_step_count", &adaptive_step_count, py::arg("energy"), py::arg("params"));
  m.def("quantile", &energy::quantile, py::arg("values"), py::arg("q"));
  m.def(
      "sample_adaptive",
      [](const py::object& field, const TotalEnergy& energy, const ConstRef& x0, const ConstRef& cond,
         const ConstRef& energy_cond, const EnergyAwareParams& params) {
        const auto f = bindings::as_field(field);
        py::gil_scoped_release release;
        return sample_adaptive(*f, energy, x0, cond, energy_cond, params);
      },
      py::arg("field"), py::arg("energy"), py::arg("x0"), py::arg("cond"), py::arg("energy_cond"), py::arg("params"));
  m.def(
      "sample_early_stop",
      [](const py::object& field, const TotalEnergy& energy, const ConstRef& x0, const ConstRef& cond,
         const ConstRef& energy_cond, const EnergyAwareParams& params) {
        const auto f = bindings::as_field(field);
        py::gil_scoped_release release;
        return sample_early_stop(*f, energy, x0, cond, energy_cond, params);
      },
      py::arg("field"), py::arg("energy"), py::arg("x0"), py::arg("cond"), py::arg("energy_cond"), py::arg("params"));
  m.def(
      "calibrate_thresholds",
      [](const py::object& field, const TotalEnergy& energy, const ConstRef& cond, const ConstRef& energy_cond,
         int samples_per_observation, std::uint64_t seed, double q_low, double q_high) {
        const auto f = bindings::as_field(field);
        Calibration c;
        {
          py::gil_scoped_release release;
          c = calibrate_thresholds(*f, energy, cond, energy_cond, samples_per_observation, seed, q_low, q_high);
        }
        return py::make_tuple(c.tau_low, c.tau_high, to_numpy(c.energies));
      },
      py::arg("field"), py::arg("energy"), py::arg("cond"), py::arg("energy_cond"),
      py::arg("samples_per_observation") = 1, py::arg("seed") = 0, py::arg("q_low") = 0.5, py::arg("q_high") = 0.9);
}
