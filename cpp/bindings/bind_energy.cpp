// energyaction._core.energy: action codec, coordination / compositional / total energies,
// coordination guidance (GuidedField), landscapes, energy-aware samplers (docs/design.md §2, §4, §5).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <functional>

#include "bindings/field_binding.hpp"
#include "bindings/value_struct.hpp"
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

py::array_t<bool> to_numpy_bool(const Eigen::ArrayXXi& m) {
  py::array_t<bool> a({m.rows(), m.cols()});
  auto out = a.mutable_unchecked<2>();
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) out(i, j) = m(i, j) != 0;
  return a;
}

/// An array, or None where the evaluation did not compute it (empty).
template <class M>
py::object optional_numpy(const M& m) {
  if (m.size() == 0) return py::none();
  return to_numpy(m);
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
  using bindings::int_field;
  using bindings::real_field;
  using bindings::ValueField;
  auto str_field = [](const char* name, const char* doc, std::function<std::string(const CoordinationParams&)> get,
                      std::function<void(CoordinationParams&, const std::string&)> set, const char* expected) {
    const std::string n = name, want = expected;
    return ValueField<CoordinationParams>{
        n, doc, [get](const CoordinationParams& p) { return py::object(py::str(get(p))); },
        [n, want, set](CoordinationParams& p, const py::handle& v) {
          if (!py::isinstance<py::str>(v))
            throw py::value_error(n + ": expected " + want + ", got " + py::repr(v).cast<std::string>());
          set(p, v.cast<std::string>());
        }};
  };
  using P = CoordinationParams;
  bindings::bind_value_struct<P>(
      m, "CoordinationParams",
      "Parameters of E_coord (units: m, rad; docs/design.md section 4). Defaults: the authors' code where "
      "the paper and the code differ (d_ee 0.15 m and d_joint 0.12 rad; paper 0.001).",
      {
          real_field<P>("d_ee", &P::d_ee, "End-effector safety distance (m), ee_mode 'tcp_distance'."),
          real_field<P>("d_joint", &P::d_joint, "Joint-space safety distance (rad), joint_mode 'joint_space'."),
          real_field<P>("d_link", &P::d_link, "Capsule-surface clearance (m), joint_mode 'link_distance'."),
          str_field(
              "joint_mode", "'joint_space' (paper, reference) or 'link_distance' (capsule clearance of the arms).",
              [](const P& p) { return joint_mode_name(p.joint_mode); },
              [](P& p, const std::string& v) { p.joint_mode = parse_joint_mode(v); },
              "'joint_space' or 'link_distance'"),
          str_field("ee_mode",
                    "'tcp_distance' (paper, reference: d_ee - |p_L - p_R|) or 'hand_capsules' (d_hand - clearance "
                    "of the two hands' capsules: parallel hands side by side touch at a TCP distance of 0.2 m, "
                    "hands facing each other far closer, which no single d_ee separates).",
                    [](const P& p) { return ee_mode_name(p.ee_mode); },
                    [](P& p, const std::string& v) { p.ee_mode = parse_ee_mode(v); },
                    "'tcp_distance' or 'hand_capsules'"),
          real_field<P>("d_hand", &P::d_hand,
                        "Hand-capsule surface clearance (m) below which E_ee fires, ee_mode 'hand_capsules' (the "
                        "experts keep >= 0.040 m at every keypose of the 13 bimanual tasks)."),
          real_field<P>("hand_half_width", &P::hand_half_width,
                        "Hand capsule: segment half-length (m) along the hand's y axis."),
          real_field<P>("hand_radius", &P::hand_radius, "Hand capsule radius (m)."),
          real_field<P>("hand_offset", &P::hand_offset,
                        "Distance (m) of the hand capsule's centre behind the TCP along the hand's z axis (with "
                        "half width and radius it encloses the Panda hand's collision box)."),
          real_field<P>("sync_eps", &P::sync_eps,
                        "Smooth-norm epsilon of the sync term (m): direction differences of motions much smaller "
                        "than this fade out."),
          real_field<P>("distance_eps", &P::distance_eps, "Smooth-norm epsilon of the distance terms (m or rad)."),
          real_field<P>("lam", &P::lam, "Global scale of E_coord."),
          real_field<P>("temperature", &P::temperature, "Softmax temperature of the adaptive weights."),
          int_field<P>("ik_max_iterations", &P::ik_max_iterations, "IK iterations of the joint term (>= 1)."),
          real_field<P>("ik_position_tolerance", &P::ik_position_tolerance, "IK position tolerance (m)."),
          real_field<P>("ik_orientation_tolerance", &P::ik_orientation_tolerance, "IK orientation tolerance (rad)."),
          real_field<P>("ik_damping", &P::ik_damping, "Levenberg-Marquardt damping mu_0 of the IK iterations (m^2)."),
          real_field<P>("pinv_damping", &P::pinv_damping,
                        "Damping of J^+ in the joint term's gradient (sigma / (sigma^2 + pinv_damping^2))."),
      },
      /*frozen=*/false);

  m.def(
      "hand_clearance",
      [](const ConstRef& action, const CoordinationParams& params) {
        return Eigen::VectorXd(hand_clearance(action, params));
      },
      py::arg("action"), py::arg("params"),
      "Hand-capsule clearance (m) of B bimanual actions (B×16), params' hand geometry.");

  py::class_<CoordinationEval>(m, "CoordinationEval",
                               "Output of CoordinationEnergy.evaluate for B candidate actions. Each attribute "
                               "returns a new numpy array (float64 unless stated).")
      .def_property_readonly(
          "energy", [](const CoordinationEval& e) { return to_numpy(e.energy); }, "(B,) E_coord = lam sum_k w_k E_k.")
      .def_property_readonly(
          "terms", [](const CoordinationEval& e) { return to_numpy(e.terms); }, "(B, 6) raw terms E_k (TERM_NAMES).")
      .def_property_readonly(
          "weights", [](const CoordinationEval& e) { return to_numpy(e.weights); },
          "(B, 6) softmax weights w_k (rows sum to 1).")
      .def_property_readonly(
          "grad", [](const CoordinationEval& e) { return optional_numpy(e.grad); },
          "(B, 16) dE_coord/da, or None (gradient 'none').")
      .def_property_readonly(
          "term_grads",
          [](const CoordinationEval& e) -> py::object {
            if (e.term_grads.size() == 0) return py::none();
            return to_numpy(e.term_grads).attr("reshape")(e.term_grads.rows(), kNumTerms, kBimanualActionDim);
          },
          "(B, 6, 16) dE_k/da (gradient 'per_term'), else None.")
      .def_property_readonly(
          "joints", [](const CoordinationEval& e) { return to_numpy(e.joints); },
          "(B, 14) IK solutions [j_L; j_R] (rad).")
      .def_property_readonly(
          "ik_converged", [](const CoordinationEval& e) { return to_numpy_bool(e.ik_converged); },
          "(B, 2) bool: the arm's IK met both tolerances.")
      .def_property_readonly(
          "ik_error", [](const CoordinationEval& e) { return to_numpy(e.ik_error); },
          "(B, 2) final IK position errors (m).")
      .def_property_readonly(
          "link_distance", [](const CoordinationEval& e) { return optional_numpy(e.link_distance); },
          "(B,) min capsule distance between the arms (m), joint_mode 'link_distance'; else None.")
      .def_property_readonly(
          "hand_clearance", [](const CoordinationEval& e) { return optional_numpy(e.hand_clearance); },
          "(B,) hand-capsule clearance (m), ee_mode 'hand_capsules'; else None.")
      .def(
          "term",
          [](const CoordinationEval& e, const std::string& name) {
            const auto& names = term_names();
            for (int k = 0; k < kNumTerms; ++k)
              if (names[k] == name) return Eigen::VectorXd(e.terms.col(k));
            std::string valid;
            for (int k = 0; k < kNumTerms; ++k) valid += (k ? ", '" : "'") + std::string(names[k]) + "'";
            throw std::invalid_argument("name: expected one of " + valid + ", got '" + name + "'");
          },
          py::arg("name"), "(B,) values of the term `name` (one of TERM_NAMES).")
      .def("__repr__", [](const CoordinationEval& e) {
        return "CoordinationEval(B=" + std::to_string(e.energy.size()) + ")";
      });

  py::class_<CoordinationEnergy, std::shared_ptr<CoordinationEnergy>>(m, "CoordinationEnergy")
      .def(py::init([](const CoordinationParams& params, const py::object& left_chain, const py::object& right_chain,
                       std::shared_ptr<nn::Network> weight_network) {
             return std::make_shared<CoordinationEnergy>(params, chain_copy(left_chain, "left_chain"),
                                                         chain_copy(right_chain, "right_chain"), weight_network);
           }),
           py::arg("params"), py::arg("left_chain"), py::arg("right_chain"), py::arg("weight_network") = py::none())
      .def_property_readonly(
          "params", [](const CoordinationEnergy& e) { return CoordinationParams(e.params()); },
          "A copy of the energy's parameters (the energy is immutable and safe to share).")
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
            return ev;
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
  using G = GammaSchedule;
  ValueField<G> fixed_weights_field{
      "fixed_weights",
      "Fixed, non-learned guidance weight beta_k >= 0 of each term (6 values, TERM_NAMES order).",
      [](const G& g) {
        py::tuple t(kNumTerms);
        for (int k = 0; k < kNumTerms; ++k) t[k] = py::float_(g.fixed_weights[k]);
        return py::object(t);
      },
      [](G& g, const py::handle& v) {
        const std::string expected = "fixed_weights: expected " + std::to_string(kNumTerms) +
                                     " finite values >= 0 in the order of TERM_NAMES, got " +
                                     py::repr(v).cast<std::string>();
        if (py::isinstance<py::str>(v) || py::isinstance<py::bytes>(v) || !py::isinstance<py::iterable>(v))
          throw py::value_error(expected);
        const py::list values(py::reinterpret_borrow<py::iterable>(v));
        if (static_cast<int>(values.size()) != kNumTerms) throw py::value_error(expected);
        for (int k = 0; k < kNumTerms; ++k) {
          double b = 0.0;
          try {
            b = bindings::to_real("fixed_weights", values[k]);
          } catch (const py::value_error&) {
            throw py::value_error(expected);
          }
          if (b < 0.0) throw py::value_error(expected);
          g.fixed_weights[k] = b;
        }
      }};
  bindings::bind_value_struct<G>(
      m, "GammaSchedule",
      "Guidance strength gamma(s) = gamma_max * ((s - s_start) / (s_end - s_start))**power on [s_start, s_end], "
      "0 outside (power 0: constant). The guidance velocity gamma(s) J_dec^T grad E_coord is clipped per row to "
      "norm max_norm (internal units per unit s; inf disables).\n\n"
      "Default gamma_max 1, power 2 on [0, 1], max_norm 1: off at s = 0 (x1_hat is pure noise there), growing "
      "quadratically; the clip bounds a 5-step sampler's correction to about 0.1 m per step where E_coord is "
      "stiff (the sync term at small velocities). gamma_max 0 is exact composition. These are the library's "
      "neutral defaults; the evaluated methods use energyaction.eval.methods.MethodOptions (gamma_max, "
      "ee_weight; measured ablation in docs/results/README.md).\n\n"
      "fixed_weights (6 values >= 0, TERM_NAMES order) add a fixed weight to each term in the guidance "
      "gradient, gamma(s) J_dec^T sum_k (lam w_k + beta_k) grad E_k: the learned softmax weights give a rarely "
      "active safety term almost no weight, so a hinge term needs its own. The energy itself (E_coord, "
      "Algorithms 1/2, landscapes) is unchanged. All zeros (default) is the paper's guidance, bit for bit. "
      "Immutable (use replace()); calling it, g(s), gives gamma(s).",
      {
          real_field<G>("gamma_max", &G::gamma_max, "Peak guidance strength."),
          real_field<G>("power", &G::power, "Exponent of the ramp (0: constant)."),
          real_field<G>("s_start", &G::s_start, "Start of the guidance window in s."),
          real_field<G>("s_end", &G::s_end, "End of the guidance window in s (> s_start)."),
          real_field<G>("max_norm", &G::max_norm, "Per-row clip of the guidance velocity norm (inf disables).",
                        /*allow_inf=*/true),
          fixed_weights_field,
      },
      /*frozen=*/true)
      .def(
          "__call__",
          [](const G& g, const py::object& s) { return g(bindings::to_real("s", s)); }, py::arg("s"),
          "gamma(s).");

  py::class_<GuidedField, denoise::Field, std::shared_ptr<GuidedField>>(m, "GuidedField")
      .def(py::init([](const py::object& composed, std::shared_ptr<CoordinationEnergy> energy, const BimanualCodec& codec,
                       const GammaSchedule& gamma, bool split_ik) {
             if (composed.is_none()) throw std::invalid_argument("composed: expected a field, got None");
             return std::make_shared<GuidedField>(bindings::as_field(composed), energy, codec, gamma, split_ik);
           }),
           py::arg("composed"), py::arg("energy"), py::arg("codec"), py::arg("gamma"), py::arg("split_ik") = true)
      .def_property_readonly("split_ik", &GuidedField::split_ik,
                             "The energy's IK solves are split over the composed field's helper thread.")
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
