// energyaction._core.denoise: schedules, step functions, fields (C++ and Python-implemented), samplers.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings/field_binding.hpp"
#include "denoise/analytic.hpp"
#include "denoise/policy.hpp"
#include "denoise/sampler.hpp"
#include "denoise/schedule.hpp"
#include "denoise/steps.hpp"

namespace py = pybind11;
using namespace ea;
using namespace ea::denoise;

namespace ea::bindings {

namespace {
using ConstRef = Eigen::Ref<const RowMatrixXd>;

py::array_t<double> to_numpy(const RowMatrixXd& m) {
  py::array_t<double> a({m.rows(), m.cols()});
  std::copy(m.data(), m.data() + m.size(), a.mutable_data());
  return a;
}

py::array_t<double> to_numpy(const std::vector<double>& v) {
  py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

/// Read one output matrix of a Python field: float array of shape (B, D), finite.
void read_output(const py::handle& value, Eigen::Index rows, Eigen::Index cols, const std::string& name,
                 RowMatrixXd& dst) {
  auto arr = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(value);
  if (!arr) throw std::invalid_argument(name + ": expected a float array");
  if (arr.ndim() != 2 || arr.shape(0) != rows || arr.shape(1) != cols) {
    std::string shape = "(";
    for (py::ssize_t i = 0; i < arr.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(arr.shape(i));
    shape += arr.ndim() == 1 ? ",)" : ")";
    throw std::invalid_argument(name + ": expected shape (" + std::to_string(rows) + ", " + std::to_string(cols) +
                                "), got " + shape);
  }
  dst = Eigen::Map<const RowMatrixXd>(arr.data(), rows, cols);
  require_finite(dst, name);
}

py::tuple eval_to_tuple(const FieldEval& ev) { return py::make_tuple(to_numpy(ev.x1_hat), to_numpy(ev.eps_hat), to_numpy(ev.v)); }

py::object result_trajectory(const SampleResult& r) {
  py::list traj;
  for (const auto& x : r.trajectory) traj.append(to_numpy(x));
  return std::move(traj);
}
}  // namespace

PythonField::PythonField(py::object obj) : obj_(std::move(obj)) {
  for (const char* attr : {"dim", "cond_dim", "evaluate"}) {
    if (!py::hasattr(obj_, attr)) {
      throw std::invalid_argument(std::string("field: expected an object with dim, cond_dim and evaluate(x, s, cond, "
                                              "use_condition); missing '") + attr + "'");
    }
  }
  dim_ = obj_.attr("dim").cast<int>();
  cond_dim_ = obj_.attr("cond_dim").cast<int>();
  require(dim_ >= 1, "field", "expected dim >= 1, got " + std::to_string(dim_));
  require(cond_dim_ >= 0, "field", "expected cond_dim >= 0, got " + std::to_string(cond_dim_));
}

PythonField::~PythonField() {
  py::gil_scoped_acquire gil;
  obj_ = py::object();
}

void PythonField::evaluate(const ConstRef& x, double s, const ConstRef& cond, bool use_condition, FieldEval& out) const {
  check_evaluate_args(*this, x, s, cond, use_condition);
  py::gil_scoped_acquire gil;
  RowMatrixXd cond_in = cond;
  if (use_condition && cond_dim_ == 0 && cond_in.rows() != x.rows()) cond_in.resize(x.rows(), 0);
  py::object res = obj_.attr("evaluate")(to_numpy(RowMatrixXd(x)), s, to_numpy(cond_in), use_condition);
  py::sequence seq;
  if (!py::isinstance<py::sequence>(res) || py::len(res) != 3) {
    throw std::invalid_argument("field.evaluate: expected a tuple (x1_hat, eps_hat, v) of three (B, D) arrays");
  }
  seq = res.cast<py::sequence>();
  read_output(seq[0], x.rows(), x.cols(), "field.evaluate()[0] (x1_hat)", out.x1_hat);
  read_output(seq[1], x.rows(), x.cols(), "field.evaluate()[1] (eps_hat)", out.eps_hat);
  read_output(seq[2], x.rows(), x.cols(), "field.evaluate()[2] (v)", out.v);
}

std::shared_ptr<Field> as_field(const py::object& obj) {
  if (py::isinstance<Field>(obj)) return obj.cast<std::shared_ptr<Field>>();
  return std::make_shared<PythonField>(obj);
}

}  // namespace ea::bindings

using ea::bindings::as_field;
using ea::bindings::ConstRef;
using ea::bindings::eval_to_tuple;
using ea::bindings::result_trajectory;
using ea::bindings::to_numpy;

void bind_denoise(py::module_& m) {
  m.doc() = "Denoising core: VP schedules, step functions, common-frame fields, samplers (docs/design.md §2)";

  py::class_<DiffusionSchedule>(m, "DiffusionSchedule")
      .def(py::init<int, const std::string&, double, double>(), py::arg("num_train_steps"),
           py::arg("beta_schedule") = "linear", py::arg("beta_start") = 1e-4, py::arg("beta_end") = 0.02)
      .def_property_readonly("num_train_steps", &DiffusionSchedule::num_train_steps)
      .def_property_readonly("beta_schedule", [](const DiffusionSchedule& s) { return to_string(s.beta_schedule()); })
      .def_property_readonly("beta_start", &DiffusionSchedule::beta_start)
      .def_property_readonly("beta_end", &DiffusionSchedule::beta_end)
      .def_property_readonly("betas", [](const DiffusionSchedule& s) { return to_numpy(s.betas()); })
      .def_property_readonly("alphas", [](const DiffusionSchedule& s) { return to_numpy(s.alphas()); })
      .def_property_readonly("alpha_bars", [](const DiffusionSchedule& s) { return to_numpy(s.alpha_bars()); })
      .def_property_readonly("log_snr", [](const DiffusionSchedule& s) { return to_numpy(s.log_snr()); })
      .def("alpha_bar", &DiffusionSchedule::alpha_bar, py::arg("k"))
      .def("level_for_time",
           [](const DiffusionSchedule& sch, double s) {
             const LevelQuery q = sch.level_for_time(s);
             return py::make_tuple(q.level, q.alpha_bar, q.clamped);
           },
           py::arg("s"))
      .def("time_for_level", &DiffusionSchedule::time_for_level, py::arg("level"))
      .def("alpha_bar_at", &DiffusionSchedule::alpha_bar_at, py::arg("level"))
      .def("__repr__", [](const DiffusionSchedule& s) {
        return "DiffusionSchedule(num_train_steps=" + std::to_string(s.num_train_steps()) + ", beta_schedule='" +
               to_string(s.beta_schedule()) + "')";
      });

  py::class_<Field, std::shared_ptr<Field>>(m, "Field")
      .def_property_readonly("dim", &Field::dim)
      .def_property_readonly("cond_dim", &Field::cond_dim)
      .def("evaluate",
           [](const Field& f, const ConstRef& x, double s, const ConstRef& cond, bool use_condition) {
             FieldEval ev;
             {
               py::gil_scoped_release release;
               f.evaluate(x, s, cond, use_condition, ev);
             }
             return eval_to_tuple(ev);
           },
           py::arg("x"), py::arg("s"), py::arg("cond"), py::arg("use_condition") = true);

  py::class_<ea::bindings::PythonField, Field, std::shared_ptr<ea::bindings::PythonField>>(m, "PythonField")
      .def(py::init<py::object>(), py::arg("field"))
      .def_property_readonly("wrapped", &ea::bindings::PythonField::wrapped);

  py::class_<EpsilonField, Field, std::shared_ptr<EpsilonField>>(m, "EpsilonField")
      .def_property_readonly("schedule", &EpsilonField::schedule);

  py::class_<GaussianField, Field, std::shared_ptr<GaussianField>>(m, "GaussianField")
      .def(py::init<const Eigen::Ref<const Eigen::VectorXd>&, const ConstRef&>(), py::arg("mean"), py::arg("cov"))
      .def_property_readonly("mean", &GaussianField::mean)
      .def_property_readonly("cov", &GaussianField::cov);

  py::class_<GaussianMixtureField, Field, std::shared_ptr<GaussianMixtureField>>(m, "GaussianMixtureField")
      .def(py::init<const Eigen::Ref<const Eigen::VectorXd>&, const ConstRef&, const std::vector<RowMatrixXd>&>(),
           py::arg("weights"), py::arg("means"), py::arg("covs"))
      .def_property_readonly("weights", &GaussianMixtureField::weights)
      .def_property_readonly("means", &GaussianMixtureField::means)
      .def_property_readonly("covs", &GaussianMixtureField::covs);

  py::class_<ConditionSwitchField, Field, std::shared_ptr<ConditionSwitchField>>(m, "ConditionSwitchField")
      .def(py::init([](const py::object& conditioned, const py::object& unconditioned) {
             return std::make_shared<ConditionSwitchField>(as_field(conditioned), as_field(unconditioned));
           }),
           py::arg("conditioned"), py::arg("unconditioned"));

  py::class_<GaussianEpsilonField, EpsilonField, std::shared_ptr<GaussianEpsilonField>>(m, "GaussianEpsilonField")
      .def(py::init<const Eigen::Ref<const Eigen::VectorXd>&, const ConstRef&, DiffusionSchedule>(), py::arg("mean"),
           py::arg("cov"), py::arg("schedule"))
      .def_property_readonly("mean", &GaussianEpsilonField::mean)
      .def_property_readonly("cov", &GaussianEpsilonField::cov);

  py::class_<FlowPolicy, Field, std::shared_ptr<FlowPolicy>>(m, "FlowPolicy")
      .def(py::init([](std::shared_ptr<ea::nn::Network> network) { return std::make_shared<FlowPolicy>(network); }),
           py::arg("network"))
      .def_property_readonly("network",
                             [](const FlowPolicy& p) { return std::const_pointer_cast<ea::nn::Network>(p.network_ptr()); });

  py::class_<DiffusionPolicy, EpsilonField, std::shared_ptr<DiffusionPolicy>>(m, "DiffusionPolicy")
      .def(py::init([](std::shared_ptr<ea::nn::Network> network, const DiffusionSchedule& schedule) {
             return std::make_shared<DiffusionPolicy>(network, schedule);
           }),
           py::arg("network"), py::arg("schedule"))
      .def_property_readonly(
          "network", [](const DiffusionPolicy& p) { return std::const_pointer_cast<ea::nn::Network>(p.network_ptr()); });

  // ---- step functions
  m.def("flow_euler_step", &flow_euler_step, py::arg("x"), py::arg("v"), py::arg("s"), py::arg("ds"));
  m.def("ddim_sigma", &ddim_sigma, py::arg("schedule"), py::arg("k"), py::arg("k_prev"), py::arg("eta"));
  m.def("ddim_step", &ddim_step, py::arg("schedule"), py::arg("x_t"), py::arg("eps"), py::arg("k"), py::arg("k_prev"),
        py::arg("eta"), py::arg("noise"));
  m.def("ddpm_sigma", &ddpm_sigma, py::arg("schedule"), py::arg("k"), py::arg("k_prev"));
  m.def("ddpm_step", &ddpm_step, py::arg("schedule"), py::arg("x_t"), py::arg("eps"), py::arg("k"), py::arg("noise"),
        py::arg("clip_sample") = false, py::arg("k_prev") = py::none());

  // ---- samplers
  py::class_<SampleResult>(m, "SampleResult")
      .def_property_readonly("samples", [](const SampleResult& r) { return to_numpy(r.samples); })
      .def_property_readonly("steps", [](const SampleResult& r) { return r.stats.steps; })
      .def_property_readonly("field_evaluations", [](const SampleResult& r) { return r.stats.field_evaluations; })
      .def_property_readonly("wall_time_us", [](const SampleResult& r) { return r.stats.wall_time_us; })
      .def_property_readonly("trajectory", &result_trajectory)
      .def_property_readonly("trajectory_times", [](const SampleResult& r) { return to_numpy(r.trajectory_times); });

  m.def("standard_normal", &standard_normal, py::arg("rows"), py::arg("cols"), py::arg("seed"));
  m.def("step_noise_seed", &step_noise_seed, py::arg("seed"));
  m.def("vp_timesteps",
        [](int num_train_steps, int num_steps, const std::string& timestep_spacing) {
          return vp_timesteps(num_train_steps, num_steps, parse_timestep_spacing(timestep_spacing));
        },
        py::arg("num_train_steps"), py::arg("num_steps"), py::arg("timestep_spacing") = "trailing");

  m.def("sample_flow",
        [](const py::object& field, const ConstRef& x0, const ConstRef& cond, int num_steps, bool use_condition,
           bool return_trajectory) {
          const auto f = as_field(field);
          py::gil_scoped_release release;
          return sample_flow(*f, x0, cond, num_steps, use_condition, return_trajectory);
        },
        py::arg("field"), py::arg("x0"), py::arg("cond"), py::arg("num_steps"), py::arg("use_condition") = true,
        py::arg("return_trajectory") = false);
  m.def("sample_flow_midpoint",
        [](const py::object& field, const ConstRef& x0, const ConstRef& cond, int num_steps, bool use_condition,
           bool return_trajectory) {
          const auto f = as_field(field);
          py::gil_scoped_release release;
          return sample_flow_midpoint(*f, x0, cond, num_steps, use_condition, return_trajectory);
        },
        py::arg("field"), py::arg("x0"), py::arg("cond"), py::arg("num_steps"), py::arg("use_condition") = true,
        py::arg("return_trajectory") = false);
  m.def("sample_ddim",
        [](const py::object& field, const DiffusionSchedule& schedule, const ConstRef& x0, const ConstRef& cond,
           int num_steps, double eta, const std::string& timestep_spacing, std::uint64_t seed, bool use_condition,
           bool return_trajectory) {
          const auto f = as_field(field);
          const TimestepSpacing spacing = parse_timestep_spacing(timestep_spacing);
          py::gil_scoped_release release;
          return sample_ddim(*f, schedule, x0, cond, num_steps, eta, spacing, seed, use_condition, return_trajectory);
        },
        py::arg("field"), py::arg("schedule"), py::arg("x0"), py::arg("cond"), py::arg("num_steps"),
        py::arg("eta") = 0.0, py::arg("timestep_spacing") = "trailing", py::arg("seed") = 0,
        py::arg("use_condition") = true, py::arg("return_trajectory") = false);
  m.def("sample_ddpm",
        [](const py::object& field, const DiffusionSchedule& schedule, const ConstRef& x0, const ConstRef& cond,
           int num_steps, const std::string& timestep_spacing, std::uint64_t seed, bool clip_sample, bool use_condition,
           bool return_trajectory) {
          const auto f = as_field(field);
          const TimestepSpacing spacing = parse_timestep_spacing(timestep_spacing);
          py::gil_scoped_release release;
          return sample_ddpm(*f, schedule, x0, cond, num_steps, spacing, seed, clip_sample, use_condition,
                             return_trajectory);
        },
        py::arg("field"), py::arg("schedule"), py::arg("x0"), py::arg("cond"), py::arg("num_steps") = 0,
        py::arg("timestep_spacing") = "trailing", py::arg("seed") = 0, py::arg("clip_sample") = false,
        py::arg("use_condition") = true, py::arg("return_trajectory") = false);
}
