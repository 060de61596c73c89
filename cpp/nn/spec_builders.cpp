#include <cmath>
#include <random>

#include "nn/network.hpp"

namespace ea::nn {

namespace {

LayerSpec input_layer(const std::string& output, int dim) {
  LayerSpec L;
  L.type = "input";
  L.output = output;
  L.dim = dim;
  return L;
}

LayerSpec unary(const std::string& type, const std::string& input, const std::string& output) {
  LayerSpec L;
  L.type = type;
  L.inputs = {input};
  L.output = output;
  return L;
}

LayerSpec linear(const std::string& name, const std::string& input, int in, int out) {
  LayerSpec L = unary("linear", input, name);
  L.name = name;
  L.in_features = in;
  L.out_features = out;
  return L;
}

LayerSpec layer_norm(const std::string& name, const std::string& input, int dim) {
  LayerSpec L = unary("layer_norm", input, name);
  L.name = name;
  L.dim = dim;
  return L;
}

LayerSpec multi(const std::string& type, std::vector<std::string> inputs, const std::string& output) {
  LayerSpec L;
  L.type = type;
  L.inputs = std::move(inputs);
  L.output = output;
  return L;
}

}  // namespace

std::vector<LayerSpec> denoiser_spec(const DenoiserOptions& o) {
  require(o.input_dim >= 1, "input_dim", "expected ≥ 1, got " + std::to_string(o.input_dim));
  require(o.cond_dim >= 0, "cond_dim", "expected ≥ 0, got " + std::to_string(o.cond_dim));
  require(o.output_dim >= 0, "output_dim", "expected ≥ 0 (0 = input_dim), got " + std::to_string(o.output_dim));
  require(o.hidden >= 1, "hidden", "expected ≥ 1, got " + std::to_string(o.hidden));
  require(o.depth >= 1, "depth", "expected ≥ 1, got " + std::to_string(o.depth));
  require(o.time_embed_dim >= 0 && o.time_embed_dim % 2 == 0, "time_embed_dim",
          "expected an even number ≥ 0 (0 = no time input), got " + std::to_string(o.time_embed_dim));
  require(o.cond_embed_dim >= 0, "cond_embed_dim", "expected ≥ 0 (0 = hidden), got " + std::to_string(o.cond_embed_dim));
  require(o.activation == "relu" || o.activation == "silu" || o.activation == "gelu" || o.activation == "mish",
          "activation", "expected relu, silu, gelu or mish, got '" + o.activation + "'");
  require(!o.film || o.time_embed_dim > 0 || o.cond_dim > 0, "film",
          "FiLM needs a time input or a condition (time_embed_dim and cond_dim are both 0)");

  const int H = o.hidden;
  const int out_dim = o.output_dim > 0 ? o.output_dim : o.input_dim;
  const bool residual = o.residual || o.film;
  const std::string& act = o.activation;
  std::vector<LayerSpec> s;

  s.push_back(input_layer("x", o.input_dim));
  if (o.time_embed_dim > 0) s.push_back(input_layer("t", 1));
  if (o.cond_dim > 0) s.push_back(input_layer("cond", o.cond_dim));
  if (o.time_embed_dim > 0) {
    LayerSpec te = unary("time_embedding", "t", "temb");
    te.dim = o.time_embed_dim;
    te.time_scale = o.time_scale;
    te.max_period = o.max_period;
    te.freq_shift = o.freq_shift;
    s.push_back(te);
  }
  // Concat of the present parts among x, temb, cond (returns the tensor name and width).
  auto concat_of = [&](bool with_x, const std::string& out_name) -> std::pair<std::string, int> {
    std::vector<std::string> parts;
    int width = 0;
    if (with_x) { parts.push_back("x"); width += o.input_dim; }
    if (o.time_embed_dim > 0) { parts.push_back("temb"); width += o.time_embed_dim; }
    if (o.cond_dim > 0) { parts.push_back("cond"); width += o.cond_dim; }
    if (parts.size() == 1) return {parts[0], width};
    s.push_back(multi("concat", parts, out_name));
    return {out_name, width};
  };

  if (!residual) {
    auto [h, w] = concat_of(true, "h_in");
    for (int i = 0; i + 1 < o.depth; ++i) {
      const std::string fc = "fc" + std::to_string(i);
      s.push_back(linear(fc, h, w, H));
      s.push_back(unary(act, fc, fc + "_act"));
      h = fc + "_act";
      w = H;
    }
    s.push_back(linear("out", h, w, out_dim));
    return s;
  }

  std::string emb;
  int E = o.cond_embed_dim > 0 ? o.cond_embed_dim : H;
  std::string h;
  if (o.film) {
    auto [c, cw] = concat_of(false, "emb_in");
    s.push_back(linear("emb_fc1", c, cw, E));
    s.push_back(unary(act, "emb_fc1", "emb_fc1_act"));
    s.push_back(linear("emb_fc2", "emb_fc1_act", E, E));
    s.push_back(unary(act, "emb_fc2", "emb"));
    emb = "emb";
    s.push_back(linear("in", "x", o.input_dim, H));
  } else {
    auto [c, cw] = concat_of(true, "h_in");
    s.push_back(linear("in", c, cw, H));
  }
  h = "in";
  for (int i = 0; i < o.depth; ++i) {
    const std::string b = "b" + std::to_string(i);
    s.push_back(layer_norm(b + "_norm", h, H));
    std::string u = b + "_norm";
    if (o.film) {
      s.push_back(linear(b + "_film", emb, E, 2 * H));
      LayerSpec f = multi("film", {u, b + "_film"}, b + "_filmed");
      f.scale_offset = 1.0f;
      s.push_back(f);
      u = b + "_filmed";
    }
    s.push_back(unary(act, u, b + "_act"));
    s.push_back(linear(b + "_fc", b + "_act", H, H));
    s.push_back(multi("add", {h, b + "_fc"}, b + "_out"));
    h = b + "_out";
  }
  s.push_back(layer_norm("out_norm", h, H));
  s.push_back(unary(act, "out_norm", "out_act"));
  s.push_back(linear("out", "out_act", H, out_dim));
  return s;
}

WeightMap init_weights(const std::vector<LayerSpec>& layers, std::uint64_t seed) {
  std::mt19937_64 gen(seed);
  WeightMap w;
  for (const LayerSpec& L : layers) {
    if (L.type == "linear") {
      require(L.in_features >= 1 && L.out_features >= 1, "layers",
              "linear '" + L.name + "': in_features and out_features must be ≥ 1");
      const double bound = 1.0 / std::sqrt(static_cast<double>(L.in_features));
      std::uniform_real_distribution<double> u(-bound, bound);
      RowMatrixXf W(L.out_features, L.in_features);
      for (Eigen::Index i = 0; i < W.size(); ++i) W.data()[i] = static_cast<float>(u(gen));
      w[L.name + ".weight"] = W;
      if (L.bias) {
        RowMatrixXf b(1, L.out_features);
        for (Eigen::Index i = 0; i < b.size(); ++i) b.data()[i] = static_cast<float>(u(gen));
        w[L.name + ".bias"] = b;
      }
    } else if (L.type == "layer_norm" && L.affine) {
      require(L.dim >= 1, "layers", "layer_norm '" + L.name + "': dim must be ≥ 1");
      w[L.name + ".weight"] = RowMatrixXf::Ones(1, L.dim);
      w[L.name + ".bias"] = RowMatrixXf::Zero(1, L.dim);
    }
  }
  return w;
}

}  // namespace ea::nn
