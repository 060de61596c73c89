// energyaction._core.nn: the float32 MLP runtime (see cpp/nn/network.hpp for the spec format).
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>

#include "nn/network.hpp"

namespace py = pybind11;
using ea::RowMatrixXf;
using ea::nn::LayerSpec;
using ea::nn::Network;

namespace {

LayerSpec layer_from_dict(const py::dict& d, std::size_t index) {
  LayerSpec L;
  const std::string where = "layers[" + std::to_string(index) + "]";
  for (auto item : d) {
    const std::string key = py::cast<std::string>(item.first);
    py::handle v = item.second;
    try {
      if (key == "type") L.type = py::cast<std::string>(v);
      else if (key == "name") L.name = py::cast<std::string>(v);
      else if (key == "inputs") L.inputs = py::cast<std::vector<std::string>>(v);
      else if (key == "output") L.output = py::cast<std::string>(v);
      else if (key == "dim") L.dim = py::cast<int>(v);
      else if (key == "in_features") L.in_features = py::cast<int>(v);
      else if (key == "out_features") L.out_features = py::cast<int>(v);
      else if (key == "bias") L.bias = py::cast<bool>(v);
      else if (key == "eps") L.eps = py::cast<float>(v);
      else if (key == "affine") L.affine = py::cast<bool>(v);
      else if (key == "max_period") L.max_period = py::cast<float>(v);
      else if (key == "freq_shift") L.freq_shift = py::cast<float>(v);
      else if (key == "time_scale") L.time_scale = py::cast<float>(v);
      else if (key == "cos_first") L.cos_first = py::cast<bool>(v);
      else if (key == "scale_offset") L.scale_offset = py::cast<float>(v);
      else throw std::invalid_argument(where + ": unknown key '" + key + "'");
    } catch (const py::cast_error&) {
      throw std::invalid_argument(where + ": " + key + ": wrong type " + py::str(py::type::of(v)).cast<std::string>());
    }
  }
  return L;
}

py::dict layer_to_dict(const LayerSpec& L) {
  py::dict d;
  d["type"] = L.type;
  d["name"] = L.name;
  d["inputs"] = L.inputs;
  d["output"] = L.output;
  d["dim"] = L.dim;
  d["in_features"] = L.in_features;
  d["out_features"] = L.out_features;
  d["bias"] = L.bias;
  d["eps"] = L.eps;
  d["affine"] = L.affine;
  d["max_period"] = L.max_period;
  d["freq_shift"] = L.freq_shift;
  d["time_scale"] = L.time_scale;
  d["cos_first"] = L.cos_first;
  d["scale_offset"] = L.scale_offset;
  return d;
}

std::vector<LayerSpec> layers_from_list(const py::list& layers) {
  std::vector<LayerSpec> out;
  for (std::size_t i = 0; i < layers.size(); ++i) {
    if (!py::isinstance<py::dict>(layers[i])) throw std::invalid_argument("layers[" + std::to_string(i) + "]: expected a dict");
    out.push_back(layer_from_dict(layers[i].cast<py::dict>(), i));
  }
  return out;
}

using ConstRowRef = Eigen::Ref<const RowMatrixXf>;
using ConstVecRef = Eigen::Ref<const Eigen::VectorXf>;

}  // namespace

void bind_nn(py::module_& m) {
  m.def("kernel_isa", &ea::nn::kernel_isa,
        "Instruction set of the MLP kernels: 'avx2-fma' (default x86-64-v3 build) or 'generic'.");
  m.doc() = "float32 MLP runtime (Eigen): layer-spec networks f(x, t, cond), batched forward, "
            "allocation-free batch-1 forward, input VJP";

  py::class_<Network, std::shared_ptr<Network>>(m, "Network")
      .def(py::init([](const py::list& layers, const ea::nn::WeightMap& weights) {
             return std::make_shared<Network>(layers_from_list(layers), weights);
           }),
           py::arg("layers"), py::arg("weights"),
           "layers: list of layer dicts (spec format of cpp/nn/network.hpp); weights: name -> float32 "
           "2-D array (vectors as 1×N)")
      .def_property_readonly("input_dim", &Network::input_dim)
      .def_property_readonly("cond_dim", &Network::cond_dim)
      .def_property_readonly("uses_time", &Network::uses_time)
      .def_property_readonly("output_dim", &Network::output_dim)
      .def_property_readonly("num_parameters", &Network::num_parameters)
      .def(
          "forward",
          [](const Network& net, const ConstRowRef& x, const ConstVecRef& t, const ConstRowRef& cond) {
            RowMatrixXf out;
            {
              py::gil_scoped_release release;
              net.forward(x, t, cond, out);
            }
            return out;
          },
          py::arg("x"), py::arg("t"), py::arg("cond"), "x (B, input_dim), t (B,), cond (B, cond_dim) -> (B, output_dim)")
      .def(
          "input_vjp",
          [](const Network& net, const ConstRowRef& x, const ConstVecRef& t, const ConstRowRef& cond,
             const ConstRowRef& out_grad) {
            RowMatrixXf x_grad;
            {
              py::gil_scoped_release release;
              net.input_vjp(x, t, cond, out_grad, x_grad);
            }
            return x_grad;
          },
          py::arg("x"), py::arg("t"), py::arg("cond"), py::arg("out_grad"),
          "d<out_grad, f(x, t, cond)>/dx, (B, input_dim)")
      .def(
          "forward_one",
          [](const Network& net, const ConstVecRef& x, float t, const ConstVecRef& cond) {
            ea::require(x.size() == net.input_dim(), "x", "expected length " + std::to_string(net.input_dim()) +
                                                              ", got " + std::to_string(x.size()));
            ea::require(cond.size() == net.cond_dim(), "cond", "expected length " + std::to_string(net.cond_dim()) +
                                                                    ", got " + std::to_string(cond.size()));
            auto ws = net.make_workspace();
            Eigen::VectorXf out(net.output_dim());
            net.forward_one(x.data(), t, cond.data(), out.data(), ws);
            return out;
          },
          py::arg("x"), py::arg("t"), py::arg("cond"), "batch-1 path: x (input_dim,), cond (cond_dim,) -> (output_dim,)")
      .def(
          "time_forward_one",
          [](const Network& net, const ConstVecRef& x, float t, const ConstVecRef& cond, int repeats) {
            ea::require(repeats >= 1, "repeats", "expected ≥ 1, got " + std::to_string(repeats));
            ea::require(x.size() == net.input_dim(), "x", "expected length " + std::to_string(net.input_dim()));
            ea::require(cond.size() == net.cond_dim(), "cond", "expected length " + std::to_string(net.cond_dim()));
            py::gil_scoped_release release;
            auto ws = net.make_workspace();
            Eigen::VectorXf out(net.output_dim());
            net.forward_one(x.data(), t, cond.data(), out.data(), ws);
            const auto t0 = std::chrono::steady_clock::now();
            for (int i = 0; i < repeats; ++i) net.forward_one(x.data(), t, cond.data(), out.data(), ws);
            return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / repeats;
          },
          py::arg("x"), py::arg("t"), py::arg("cond"), py::arg("repeats"),
          "mean wall time in seconds of one forward_one call (timed in C++, after one warm-up call)")
      .def(
          "time_forward_rows",
          [](const Network& net, const ConstRowRef& x, const ConstVecRef& t, const ConstRowRef& cond, int repeats) {
            ea::require(repeats >= 1, "repeats", "expected ≥ 1, got " + std::to_string(repeats));
            const int rows = static_cast<int>(x.rows());
            ea::require_shape(x, -1, net.input_dim(), "x");
            ea::require(rows >= 1 && rows <= Network::kMaxSmallBatch, "x",
                        "expected 1..." + std::to_string(Network::kMaxSmallBatch) + " rows, got " + std::to_string(rows));
            ea::require(!net.uses_time() || t.size() == rows, "t", "expected length " + std::to_string(rows));
            if (net.cond_dim() > 0) ea::require_shape(cond, rows, net.cond_dim(), "cond");
            py::gil_scoped_release release;
            auto ws = net.make_workspace(rows);
            RowMatrixXf out(rows, net.output_dim());
            net.forward_rows(x.data(), t.data(), cond.data(), rows, out.data(), ws);
            const auto t0 = std::chrono::steady_clock::now();
            for (int i = 0; i < repeats; ++i) net.forward_rows(x.data(), t.data(), cond.data(), rows, out.data(), ws);
            return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / repeats;
          },
          py::arg("x"), py::arg("t"), py::arg("cond"), py::arg("repeats"),
          "mean wall time in seconds of one allocation-free forward_rows call on x's rows (≤ 16)")
      .def(
          "time_forward",
          [](const Network& net, const ConstRowRef& x, const ConstVecRef& t, const ConstRowRef& cond, int repeats) {
            ea::require(repeats >= 1, "repeats", "expected ≥ 1, got " + std::to_string(repeats));
            py::gil_scoped_release release;
            RowMatrixXf out;
            net.forward(x, t, cond, out);
            const auto t0 = std::chrono::steady_clock::now();
            for (int i = 0; i < repeats; ++i) net.forward(x, t, cond, out);
            return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / repeats;
          },
          py::arg("x"), py::arg("t"), py::arg("cond"), py::arg("repeats"),
          "mean wall time in seconds of one batched forward call (timed in C++, after one warm-up call)");

  m.def(
      "denoiser_spec",
      [](int input_dim, int cond_dim, int output_dim, int hidden, int depth, int time_embed_dim,
         const std::string& activation, bool residual, bool film, int cond_embed_dim, float time_scale,
         float max_period, float freq_shift) {
        ea::nn::DenoiserOptions o;
        o.input_dim = input_dim;
        o.cond_dim = cond_dim;
        o.output_dim = output_dim;
        o.hidden = hidden;
        o.depth = depth;
        o.time_embed_dim = time_embed_dim;
        o.activation = activation;
        o.residual = residual;
        o.film = film;
        o.cond_embed_dim = cond_embed_dim;
        o.time_scale = time_scale;
        o.max_period = max_period;
        o.freq_shift = freq_shift;
        py::list out;
        for (const auto& L : ea::nn::denoiser_spec(o)) out.append(layer_to_dict(L));
        return out;
      },
      py::arg("input_dim"), py::arg("cond_dim"), py::arg("output_dim"), py::arg("hidden"), py::arg("depth"),
      py::arg("time_embed_dim"), py::arg("activation"), py::arg("residual"), py::arg("film"),
      py::arg("cond_embed_dim"), py::arg("time_scale"), py::arg("max_period"), py::arg("freq_shift"),
      "standard denoiser spec as a list of layer dicts (every field present)");

  m.def(
      "init_weights",
      [](const py::list& layers, std::uint64_t seed) { return ea::nn::init_weights(layers_from_list(layers), seed); },
      py::arg("layers"), py::arg("seed"), "PyTorch-default initialisation (deterministic in seed); vectors as 1×N");
}
