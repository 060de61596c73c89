#include "nn/network.hpp"

#include <atomic>

#include <unsupported/Eigen/SpecialFunctions>

#include <cmath>
#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#endif
#include <set>
#include <sstream>
#include <unordered_map>

namespace ea::nn {

using detail::Op;
using Kind = Op::Kind;
using Eigen::Index;

namespace {

using RowMap = Eigen::Map<RowMatrixXf>;
using ConstRowMap = Eigen::Map<const RowMatrixXf>;
using ArrMap = Eigen::Map<Eigen::ArrayXf>;
using ConstArrMap = Eigen::Map<const Eigen::ArrayXf>;

constexpr float kSqrt1_2 = 0.70710678118654752440f;
constexpr float kInvSqrt2Pi = 0.39894228040143267794f;
constexpr float kMishThreshold = 20.0f;  // beyond this tanh(softplus(a)) == 1 in float32

const std::set<std::string>& known_types() {
  static const std::set<std::string> types = {"input", "linear", "relu",   "silu",   "gelu", "mish",
                                              "layer_norm", "time_embedding", "concat", "add", "film"};
  return types;
}

bool is_identifier(const std::string& s) {
  if (s.empty()) return false;
  auto alpha = [](char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_'; };
  if (!alpha(s[0])) return false;
  for (char c : s)
    if (!alpha(c) && !(c >= '0' && c <= '9')) return false;
  return true;
}

std::string shape_str(Index r, Index c) {
  return "(" + std::to_string(r) + ", " + std::to_string(c) + ")";
}

template <typename T>
std::string fmt(T v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// mish(a) = a * tanh(softplus(a)), tanh(softplus(a)) = n / (n + 2), n = e^a (e^a + 2).
inline Eigen::ArrayXf mish_tanh_softplus(const ConstArrMap& a) {
  Eigen::ArrayXf e = a.min(kMishThreshold).exp();
  Eigen::ArrayXf n = e * (e + 2.0f);
  return n / (n + 2.0f);
}

#if defined(__AVX2__) && defined(__FMA__)
inline __m128 reduce4(__m256 a0, __m256 a1, __m256 a2, __m256 a3) {
  const __m256 s = _mm256_hadd_ps(_mm256_hadd_ps(a0, a1), _mm256_hadd_ps(a2, a3));
  return _mm_add_ps(_mm256_castps256_ps128(s), _mm256_extractf128_ps(s, 1));
}

// The 8 FMA chains of two inputs × four weight rows: a<i><j> sums input i times weight row j, lane
// by lane; store() reduces each chain (reduce4) into 4 outputs per input.
struct PairAccumulators {
  __m256 a00 = _mm256_setzero_ps(), a01 = a00, a02 = a00, a03 = a00, a10 = a00, a11 = a00, a12 = a00, a13 = a00;
  /// One 8-float chunk: inputs u (row 0) and v (row 1), weights q0..q3 of the four rows.
  void add(__m256 u, __m256 v, __m256 q0, __m256 q1, __m256 q2, __m256 q3) {
    a00 = _mm256_fmadd_ps(q0, u, a00);
    a10 = _mm256_fmadd_ps(q0, v, a10);
    a01 = _mm256_fmadd_ps(q1, u, a01);
    a11 = _mm256_fmadd_ps(q1, v, a11);
    a02 = _mm256_fmadd_ps(q2, u, a02);
    a12 = _mm256_fmadd_ps(q2, v, a12);
    a03 = _mm256_fmadd_ps(q3, u, a03);
    a13 = _mm256_fmadd_ps(q3, v, a13);
  }
  /// y0[0..4) and y1[0..4): the four rows' sums for each input.
  void store(float* y0, float* y1) const {
    _mm_storeu_ps(y0, reduce4(a00, a01, a02, a03));
    _mm_storeu_ps(y1, reduce4(a10, a11, a12, a13));
  }
};

// Two rows at once: y0 = W x0, y1 = W x1 (W out×in row-major). Every weight is loaded once and
// used for both rows; 4 output rows × 2 inputs = 8 independent FMA chains.
void linear_pair(const float* W, Index out, Index in, const float* x0, const float* x1, float* y0, float* y1) {
  alignas(32) static const int kMask[16] = {-1, -1, -1, -1, -1, -1, -1, -1, 0, 0, 0, 0, 0, 0, 0, 0};
  const Index kv = in / 8 * 8;
  const Index rem = in - kv;
  const __m256i mask = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kMask + 8 - rem));
  Index r = 0;
  for (; r + 4 <= out; r += 4) {
    const float* w0 = W + r * in;
    const float* w1 = w0 + in;
    const float* w2 = w1 + in;
    const float* w3 = w2 + in;
    PairAccumulators acc;
    Index k = 0;
    for (; k < kv; k += 8)
      acc.add(_mm256_loadu_ps(x0 + k), _mm256_loadu_ps(x1 + k), _mm256_loadu_ps(w0 + k), _mm256_loadu_ps(w1 + k),
              _mm256_loadu_ps(w2 + k), _mm256_loadu_ps(w3 + k));
    if (rem)
      acc.add(_mm256_maskload_ps(x0 + k, mask), _mm256_maskload_ps(x1 + k, mask), _mm256_maskload_ps(w0 + k, mask),
              _mm256_maskload_ps(w1 + k, mask), _mm256_maskload_ps(w2 + k, mask), _mm256_maskload_ps(w3 + k, mask));
    acc.store(y0 + r, y1 + r);
  }
  for (; r < out; ++r) {
    Eigen::Map<const Eigen::VectorXf> w(W + r * in, in);
    y0[r] = w.dot(Eigen::Map<const Eigen::VectorXf>(x0, in));
    y1[r] = w.dot(Eigen::Map<const Eigen::VectorXf>(x1, in));
  }
}
#endif

#if defined(__AVX2__) && defined(__FMA__)
// linear_pair on packed weights: the same FMA chains (lane j of each accumulator sums the products
// of k ≡ j mod 8 in increasing k; the zero padding of the last chunk contributes the +0 products
// the masked loads give), the same reduction, but one aligned sequential weight stream that is
// prefetched ahead.
void linear_pair_packed(const detail::PackedLinear& P, const float* x0, const float* x1, float* y0, float* y1) {
  alignas(32) static const int kMask[16] = {-1, -1, -1, -1, -1, -1, -1, -1, 0, 0, 0, 0, 0, 0, 0, 0};
  const Index in = P.in, kv = in / 8 * 8, rem = in - kv, full = kv / 8;
  const __m256i mask = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kMask + 8 - rem));
  constexpr Index kAhead = 512;  // floats (2 KiB) of prefetch distance in the stream
  const float* p = P.data.data();
  const float* const end = p + P.data.size();
  for (Index b = 0; b < P.blocks; ++b) {
    PairAccumulators acc;
    auto step = [&](__m256 u, __m256 v, const float* q) {
      acc.add(u, v, _mm256_load_ps(q), _mm256_load_ps(q + 8), _mm256_load_ps(q + 16), _mm256_load_ps(q + 24));
    };
    Index c = 0;
    for (; c < full; ++c, p += 32) {
      if (p + kAhead < end) {
        _mm_prefetch(reinterpret_cast<const char*>(p + kAhead), _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(p + kAhead + 16), _MM_HINT_T0);
      }
      step(_mm256_loadu_ps(x0 + 8 * c), _mm256_loadu_ps(x1 + 8 * c), p);
    }
    if (rem) {
      step(_mm256_maskload_ps(x0 + 8 * c, mask), _mm256_maskload_ps(x1 + 8 * c, mask), p);
      p += 32;
    }
    acc.store(y0 + 4 * b, y1 + 4 * b);
  }
}

// One row, y = W x, computed as Eigen's row-major GEMV computes each output (which it replaces):
// lane accumulators over the full 8-float chunks, Eigen's predux, then the tail columns added one
// by one, stored as 0 + result. Full chunks come from the packed stream (4 rows at a time,
// prefetched), the tail columns and the rows past the last block from W itself.
void gemv_packed(const RowMatrixXf& W, const detail::PackedLinear& P, const float* x, float* y) {
  using Eigen::internal::predux;
  const Index in = P.in, full = in / 8, out = W.rows();
  constexpr Index kAhead = 512;
  const float* p = P.data.data();
  const float* const end = p + P.data.size();
  for (Index b = 0; b < P.blocks; ++b) {
    __m256 c0 = _mm256_setzero_ps(), c1 = c0, c2 = c0, c3 = c0;
    for (Index c = 0; c < full; ++c, p += 32) {
      if (p + kAhead < end) {
        _mm_prefetch(reinterpret_cast<const char*>(p + kAhead), _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(p + kAhead + 16), _MM_HINT_T0);
      }
      const __m256 xv = _mm256_loadu_ps(x + 8 * c);
      c0 = _mm256_fmadd_ps(_mm256_load_ps(p), xv, c0);
      c1 = _mm256_fmadd_ps(_mm256_load_ps(p + 8), xv, c1);
      c2 = _mm256_fmadd_ps(_mm256_load_ps(p + 16), xv, c2);
      c3 = _mm256_fmadd_ps(_mm256_load_ps(p + 24), xv, c3);
    }
    if (P.chunks > full) p += 32;  // the zero-padded chunk is the pair kernel's; the tail goes below
    const Index r = 4 * b;
    float cc0 = predux(c0), cc1 = predux(c1), cc2 = predux(c2), cc3 = predux(c3);
    const float* w0 = W.data() + r * in;
    for (Index j = 8 * full; j < in; ++j) {
      const float b0 = x[j];
      cc0 += w0[j] * b0;
      cc1 += w0[in + j] * b0;
      cc2 += w0[2 * in + j] * b0;
      cc3 += w0[3 * in + j] * b0;
    }
    y[r] = 0.0f + cc0;
    y[r + 1] = 0.0f + cc1;
    y[r + 2] = 0.0f + cc2;
    y[r + 3] = 0.0f + cc3;
  }
  // Rows past the last block: Eigen handles them in its 2-row loop, except the last row of an odd
  // `out`, which its 1-row loop sums with a half packet (4 floats) before the scalar tail.
  for (Index r = 4 * P.blocks; r < out; ++r) {
    const float* w = W.data() + r * in;
    __m256 c = _mm256_setzero_ps();
    Index j = 0;
    for (; j + 8 <= in; j += 8) c = _mm256_fmadd_ps(_mm256_loadu_ps(w + j), _mm256_loadu_ps(x + j), c);
    float cc = predux(c);
    if (r == out - 1 && out % 2 == 1 && j + 4 <= in) {
      const __m128 h = _mm_fmadd_ps(_mm_loadu_ps(w + j), _mm_loadu_ps(x + j), _mm_setzero_ps());
      cc += predux(h);
      j += 4;
    }
    for (; j < in; ++j) cc += w[j] * x[j];
    y[r] = 0.0f + cc;
  }
}
#endif

}  // namespace

namespace detail {

void PackedLinear::pack(const RowMatrixXf& W) {
  out = W.rows();
  in = W.cols();
  blocks = out / 4;
  chunks = (in + 7) / 8;
  data.assign(static_cast<std::size_t>(blocks * chunks * 32), 0.0f);
  for (Index b = 0; b < blocks; ++b)
    for (Index c = 0; c < chunks; ++c)
      for (Index r = 0; r < 4; ++r)
        for (Index j = 0; j < 8 && 8 * c + j < in; ++j)
          data[static_cast<std::size_t>(((b * chunks + c) * 4 + r) * 8 + j)] = W(4 * b + r, 8 * c + j);
}

// Y (B×out) = A W^T for B ≤ kMaxSmallBatch, allocation-free; A's rows start `stride` floats
// apart and their first W.cols() entries are used.
void linear_small(const RowMatrixXf& W, const PackedLinear* packed, const float* a, Index stride, Index B, float* y) {
  const Index out = W.rows(), in = W.cols();
  Index b = 0;
#if defined(__AVX2__) && defined(__FMA__)
  if (packed != nullptr && !packed->empty()) {
    for (; b + 2 <= B; b += 2) {
      const float* x0 = a + b * stride;
      const float* x1 = x0 + stride;
      float* y0 = y + b * out;
      float* y1 = y0 + out;
      linear_pair_packed(*packed, x0, x1, y0, y1);
      for (Index r = 4 * packed->blocks; r < out; ++r) {  // rows past the last block: as linear_pair
        Eigen::Map<const Eigen::VectorXf> w(W.data() + r * in, in);
        y0[r] = w.dot(Eigen::Map<const Eigen::VectorXf>(x0, in));
        y1[r] = w.dot(Eigen::Map<const Eigen::VectorXf>(x1, in));
      }
    }
  }
  for (; b + 2 <= B; b += 2)
    linear_pair(W.data(), out, in, a + b * stride, a + (b + 1) * stride, y + b * out, y + (b + 1) * out);
  if (b < B && packed != nullptr && !packed->empty()) {
    gemv_packed(W, *packed, a + b * stride, y + b * out);
    ++b;
  }
#endif
  for (; b < B; ++b)
    Eigen::Map<Eigen::VectorXf>(y + b * out, out).noalias() = W * Eigen::Map<const Eigen::VectorXf>(a + b * stride, in);
}

void PackedGemm::pack(const RowMatrixXf& W) {
  out = W.rows();
  in = W.cols();
  data.clear();
  if (out % 16 != 0 || (out % 24 != 0 && out % 24 != 16)) return;
  data.resize(static_cast<std::size_t>(out * in));
  for (Index b = 0; b < out / 16; ++b)
    for (Index k = 0; k < in; ++k)
      for (Index j = 0; j < 16; ++j) data[static_cast<std::size_t>((b * in + k) * 16 + j)] = W(16 * b + j, k);
}

#if defined(__AVX2__) && defined(__FMA__)
namespace {
// R (≤ 6) rows × 16 columns: c[r] = sum_k a[r, k] w[k, :] as FMA chains in k, then y = (c + 0) + b.
template <int R>
inline void gemm_tile(const float* a, Index lda, const float* wp, Index in, const float* bias, float* y, Index ldy) {
  __m256 c0[R], c1[R];
  for (int r = 0; r < R; ++r) c0[r] = c1[r] = _mm256_setzero_ps();
  for (Index k = 0; k < in; ++k) {
    const __m256 w0 = _mm256_load_ps(wp + 16 * k), w1 = _mm256_load_ps(wp + 16 * k + 8);
    for (int r = 0; r < R; ++r) {
      const __m256 ar = _mm256_broadcast_ss(a + r * lda + k);
      c0[r] = _mm256_fmadd_ps(w0, ar, c0[r]);
      c1[r] = _mm256_fmadd_ps(w1, ar, c1[r]);
    }
  }
  const __m256 zero = _mm256_setzero_ps();
  const __m256 b0 = bias ? _mm256_loadu_ps(bias) : zero, b1 = bias ? _mm256_loadu_ps(bias + 8) : zero;
  for (int r = 0; r < R; ++r) {
    // Eigen stores alpha·acc + 0 (turning -0 into +0), then adds the bias in a second pass.
    __m256 v0 = _mm256_add_ps(c0[r], zero), v1 = _mm256_add_ps(c1[r], zero);
    if (bias) {
      v0 = _mm256_add_ps(v0, b0);
      v1 = _mm256_add_ps(v1, b1);
    }
    _mm256_storeu_ps(y + r * ldy, v0);
    _mm256_storeu_ps(y + r * ldy + 8, v1);
  }
}
}  // namespace
#endif

void linear_batch(const RowMatrixXf& W, const PackedGemm* packed, const Eigen::VectorXf& bias, const float* a,
                  Index B, float* y) {
  const Index out = W.rows(), in = W.cols();
#if defined(__AVX2__) && defined(__FMA__)
  if (packed != nullptr && !packed->empty() && packed->out == out && packed->in == in && B > 0) {
    // Eigen's blocking of this product (result row-major, so computed as W · A^T): one depth block?
    Index kc = in, mc = out, nc = B;
    Eigen::internal::computeProductBlockingSizes<float, float, 1, Index>(kc, mc, nc, 1);
    if (kc >= in) {
      const float* bp = bias.size() ? bias.data() : nullptr;
      for (Index jb = 0; jb < out / 16; ++jb) {
        const float* wp = packed->data.data() + jb * in * 16;
        const float* bj = bp ? bp + 16 * jb : nullptr;
        Index i = 0;
        for (; i + 6 <= B; i += 6) gemm_tile<6>(a + i * in, in, wp, in, bj, y + i * out + 16 * jb, out);
        switch (B - i) {
          case 5: gemm_tile<5>(a + i * in, in, wp, in, bj, y + i * out + 16 * jb, out); break;
          case 4: gemm_tile<4>(a + i * in, in, wp, in, bj, y + i * out + 16 * jb, out); break;
          case 3: gemm_tile<3>(a + i * in, in, wp, in, bj, y + i * out + 16 * jb, out); break;
          case 2: gemm_tile<2>(a + i * in, in, wp, in, bj, y + i * out + 16 * jb, out); break;
          case 1: gemm_tile<1>(a + i * in, in, wp, in, bj, y + i * out + 16 * jb, out); break;
          default: break;
        }
      }
      return;
    }
  }
#endif
  Eigen::Map<RowMatrixXf> Y(y, B, out);
  Y.noalias() = Eigen::Map<const RowMatrixXf>(a, B, in) * W.transpose();
  if (bias.size()) Y.rowwise() += bias.transpose();
}

}  // namespace detail

const char* kernel_isa() {
#if defined(__AVX2__) && defined(__FMA__)
  return "avx2-fma";
#else
  return "generic";
#endif
}

// ------------------------------------------------------------------------------------------ build

Network::Network(std::vector<LayerSpec> layers, WeightMap weights)
    : layers_(std::move(layers)), weights_(std::move(weights)) {
  std::unordered_map<std::string, int> tensor_ids;
  std::vector<int> consumers;      // per tensor: number of reads
  std::vector<bool> depends_on_x;  // per tensor
  std::set<std::string> param_names;
  std::set<std::string> used_weights;

  for (std::size_t i = 0; i < layers_.size(); ++i) {
    const LayerSpec& L = layers_[i];
    std::string where = "layers[" + std::to_string(i) + "]";
    if (!L.name.empty()) where += " '" + L.name + "'";
    where += " (" + L.type + ")";
    auto fail = [&](const std::string& what) { throw std::invalid_argument(where + ": " + what); };

    if (!known_types().count(L.type)) {
      std::string list;
      for (const auto& t : known_types()) list += (list.empty() ? "" : ", ") + t;
      fail("unknown layer type '" + L.type + "' (expected one of: " + list + ")");
    }
    if (L.output.empty()) fail("output: expected a tensor name, got an empty string");
    if (tensor_ids.count(L.output)) fail("output: tensor '" + L.output + "' is already defined");

    // Resolve inputs.
    std::vector<int> in_ids;
    for (const auto& name : L.inputs) {
      auto it = tensor_ids.find(name);
      if (it == tensor_ids.end()) fail("inputs: tensor '" + name + "' is not defined by an earlier layer");
      in_ids.push_back(it->second);
    }
    auto width = [&](std::size_t k) { return widths_[in_ids[k]]; };
    auto expect_inputs = [&](std::size_t n) {
      if (in_ids.size() != n)
        fail("inputs: expected " + std::to_string(n) + " tensor(s), got " + std::to_string(in_ids.size()));
    };

    // Fetch and validate one parameter.
    auto param = [&](const std::string& suffix, Index rows, Index cols, bool vector) -> const RowMatrixXf& {
      const std::string key = L.name + "." + suffix;
      const std::string expected = vector ? "(" + std::to_string(rows * cols) + ",)" : shape_str(rows, cols);
      auto it = weights_.find(key);
      if (it == weights_.end()) fail("missing weight '" + key + "' (expected shape " + expected + ")");
      const RowMatrixXf& w = it->second;
      bool ok = vector ? ((w.rows() == 1 || w.cols() == 1) && w.size() == rows * cols)
                       : (w.rows() == rows && w.cols() == cols);
      if (!ok) {
        std::string got = vector && (w.rows() == 1 || w.cols() == 1) ? "(" + std::to_string(w.size()) + ",)"
                                                                     : shape_str(w.rows(), w.cols());
        fail("weights['" + key + "']: expected shape " + expected + ", got " + got);
      }
      for (Index r = 0; r < w.rows(); ++r)
        for (Index c = 0; c < w.cols(); ++c)
          if (!std::isfinite(w(r, c)))
            fail("weights['" + key + "']: expected finite values (found " + fmt(w(r, c)) + " at index " +
                 (vector ? std::to_string(r * w.cols() + c) : shape_str(r, c)) + ")");
      used_weights.insert(key);
      return w;
    };
    auto require_name = [&]() {
      if (!is_identifier(L.name))
        fail("name: expected an identifier [A-Za-z_][A-Za-z0-9_]* (parameter prefix), got '" + L.name + "'");
      if (!param_names.insert(L.name).second) fail("name: '" + L.name + "' is used by another layer");
    };

    int out_width = 0;
    Op op;
    op.layer = static_cast<int>(i);
    op.in = in_ids;

    if (L.type == "input") {
      expect_inputs(0);
      if (L.output == "x") {
        if (L.dim < 1) fail("dim: expected ≥ 1 for input 'x', got " + std::to_string(L.dim));
        out_width = L.dim;
      } else if (L.output == "t") {
        if (L.dim != 0 && L.dim != 1) fail("dim: input 't' is a per-row scalar (dim 1), got " + std::to_string(L.dim));
        out_width = 1;
      } else if (L.output == "cond") {
        if (L.dim < 0) fail("dim: expected ≥ 0 for input 'cond', got " + std::to_string(L.dim));
        out_width = L.dim;
      } else {
        fail("output: an input layer defines 'x', 't' or 'cond', got '" + L.output + "'");
      }
    } else if (L.type == "linear") {
      expect_inputs(1);
      require_name();
      if (L.in_features != width(0))
        fail("in_features: expected " + std::to_string(width(0)) + " (width of input '" + L.inputs[0] + "'), got " +
             std::to_string(L.in_features));
      if (L.out_features < 1) fail("out_features: expected ≥ 1, got " + std::to_string(L.out_features));
      if (L.in_features < 1) fail("in_features: expected ≥ 1, got " + std::to_string(L.in_features));
      op.kind = Kind::Linear;
      op.weight = param("weight", L.out_features, L.in_features, false);
      op.packed.pack(op.weight);
      op.packed_gemm.pack(op.weight);
      if (L.bias) {
        const RowMatrixXf& b = param("bias", 1, L.out_features, true);
        op.bias = Eigen::Map<const Eigen::VectorXf>(b.data(), b.size());
      }
      out_width = L.out_features;
    } else if (L.type == "relu" || L.type == "silu" || L.type == "gelu" || L.type == "mish") {
      expect_inputs(1);
      op.kind = L.type == "relu" ? Kind::ReLU : L.type == "silu" ? Kind::SiLU : L.type == "gelu" ? Kind::GELU : Kind::Mish;
      out_width = width(0);
    } else if (L.type == "layer_norm") {
      expect_inputs(1);
      if (L.dim != width(0))
        fail("dim: expected " + std::to_string(width(0)) + " (width of input '" + L.inputs[0] + "'), got " +
             std::to_string(L.dim));
      if (L.dim < 1) fail("dim: expected ≥ 1, got " + std::to_string(L.dim));
      if (!(L.eps > 0.0f) || !std::isfinite(L.eps)) fail("eps: expected a finite value > 0, got " + fmt(L.eps));
      op.kind = Kind::LayerNorm;
      op.eps = L.eps;
      if (L.affine) {
        require_name();
        const RowMatrixXf& g = param("weight", 1, L.dim, true);
        const RowMatrixXf& b = param("bias", 1, L.dim, true);
        op.gamma = Eigen::Map<const Eigen::VectorXf>(g.data(), g.size());
        op.beta = Eigen::Map<const Eigen::VectorXf>(b.data(), b.size());
      }
      out_width = L.dim;
    } else if (L.type == "time_embedding") {
      expect_inputs(1);
      if (width(0) != 1)
        fail("inputs: expected a width-1 tensor (per-row time), '" + L.inputs[0] + "' has width " +
             std::to_string(width(0)));
      if (L.dim < 2 || L.dim % 2 != 0) fail("dim: expected an even number ≥ 2, got " + std::to_string(L.dim));
      if (!(L.max_period > 0.0f) || !std::isfinite(L.max_period))
        fail("max_period: expected a finite value > 0, got " + fmt(L.max_period));
      if (!std::isfinite(L.time_scale)) fail("time_scale: expected a finite value, got " + fmt(L.time_scale));
      const int half = L.dim / 2;
      const double denom = half - static_cast<double>(L.freq_shift);
      if (!std::isfinite(L.freq_shift) || !(denom > 0.0))
        fail("freq_shift: expected dim/2 - freq_shift > 0 (dim/2 = " + std::to_string(half) + "), got " +
             fmt(L.freq_shift));
      op.kind = Kind::TimeEmbedding;
      op.cos_first = L.cos_first;
      op.freqs.resize(half);
      for (int k = 0; k < half; ++k)
        op.freqs[k] = static_cast<float>(L.time_scale * std::exp(-std::log(static_cast<double>(L.max_period)) * k / denom));
      out_width = L.dim;
    } else if (L.type == "concat") {
      if (in_ids.size() < 2) fail("inputs: expected ≥ 2 tensors, got " + std::to_string(in_ids.size()));
      op.kind = Kind::Concat;
      for (std::size_t k = 0; k < in_ids.size(); ++k) out_width += width(k);
    } else if (L.type == "add") {
      if (in_ids.size() < 2) fail("inputs: expected ≥ 2 tensors, got " + std::to_string(in_ids.size()));
      for (std::size_t k = 1; k < in_ids.size(); ++k)
        if (width(k) != width(0))
          fail("inputs: expected equal widths, '" + L.inputs[0] + "' has " + std::to_string(width(0)) + ", '" +
               L.inputs[k] + "' has " + std::to_string(width(k)));
      op.kind = Kind::Add;
      out_width = width(0);
    } else if (L.type == "film") {
      expect_inputs(2);
      if (width(1) != 2 * width(0))
        fail("inputs: FiLM parameters '" + L.inputs[1] + "' must have width 2*" + std::to_string(width(0)) + " = " +
             std::to_string(2 * width(0)) + " (scale, shift of '" + L.inputs[0] + "'), got " + std::to_string(width(1)));
      if (!std::isfinite(L.scale_offset)) fail("scale_offset: expected a finite value, got " + fmt(L.scale_offset));
      op.kind = Kind::FiLM;
      op.scale_offset = L.scale_offset;
      out_width = width(0);
    }

    const int id = static_cast<int>(widths_.size());
    tensor_ids[L.output] = id;
    widths_.push_back(out_width);
    consumers.push_back(0);
    bool dep = false;
    for (int k : in_ids) {
      ++consumers[k];
      dep = dep || depends_on_x[k];
    }
    if (L.type == "input") {
      if (L.output == "x") { x_id_ = id; input_dim_ = out_width; dep = true; }
      if (L.output == "t") { t_id_ = id; uses_time_ = true; }
      if (L.output == "cond") { cond_id_ = id; cond_dim_ = out_width; }
    } else {
      op.out = id;
      op.needs_grad = dep;
      ops_.push_back(std::move(op));
    }
    depends_on_x.push_back(dep);
  }

  if (x_id_ < 0) throw std::invalid_argument("layers: no input layer defines 'x' ({type: input, output: x, dim: D})");
  if (layers_.back().type == "input")
    throw std::invalid_argument("layers: the last layer defines the network output and cannot be an input layer");
  out_id_ = static_cast<int>(widths_.size()) - 1;
  output_dim_ = widths_[out_id_];
  for (const auto& [name, id] : tensor_ids)
    if (id != out_id_ && consumers[id] == 0)
      throw std::invalid_argument("layers: tensor '" + name + "' is defined but never used (only the last layer's "
                                  "output may be unconsumed)");
  for (const auto& [key, w] : weights_)
    if (!used_weights.count(key))
      throw std::invalid_argument("weights['" + key + "']: not used by any layer (shape " + shape_str(w.rows(), w.cols()) + ")");

  offsets_.resize(widths_.size());
  for (std::size_t k = 0; k < widths_.size(); ++k) {
    offsets_[k] = workspace_size_;
    workspace_size_ += static_cast<std::size_t>(widths_[k]);
  }
  static std::atomic<std::uint64_t> next_id{1};
  id_ = next_id++;
  split_condition_layers();
}

void Network::split_condition_layers() {
  if (cond_id_ < 0 || cond_dim_ == 0) return;
  std::vector<int> producer(widths_.size(), -1);
  for (std::size_t k = 0; k < ops_.size(); ++k) producer[ops_[k].out] = static_cast<int>(k);
  for (Op& op : ops_) {
    if (op.kind != Kind::Linear || producer[op.in[0]] < 0) continue;
    const Op& src = ops_[producer[op.in[0]]];
    if (src.kind != Kind::Concat || src.in.back() != cond_id_) continue;
    const Index in = widths_[op.in[0]], C = cond_dim_, head = in - C;
    if (head < 1) continue;
    op.cond_tail = cond_dim_;
    op.weight_head = op.weight.leftCols(head);
    op.weight_cond = op.weight.rightCols(C);
    op.packed_head.pack(op.weight_head);
    op.cache_offset = cache_per_row_;
    op.cache_slot = cache_slots_++;
    cache_per_row_ += static_cast<std::size_t>(C + widths_[op.out]);
  }
}

std::size_t Network::num_parameters() const {
  std::size_t n = 0;
  for (const auto& kv : weights_) n += static_cast<std::size_t>(kv.second.size());
  return n;
}

Workspace Network::make_workspace() const { return Workspace(workspace_size_, 1, id_, cache_per_row_, cache_slots_); }

Workspace Network::make_workspace(int max_rows) const {
  require(max_rows >= 1 && max_rows <= kMaxSmallBatch, "max_rows",
          "expected 1..." + std::to_string(kMaxSmallBatch) + ", got " + std::to_string(max_rows));
  return Workspace(workspace_size_ * static_cast<std::size_t>(max_rows), max_rows, id_, cache_per_row_, cache_slots_);
}

// ---------------------------------------------------------------------------------------- forward

void Network::run(Index B, float* buf, Workspace* ws, int op_begin, int op_end) const {
  auto ptr = [&](int id) { return buf + B * static_cast<Index>(offsets_[id]); };
  if (op_end < 0) op_end = static_cast<int>(ops_.size());
  for (int op_index = op_begin; op_index < op_end; ++op_index) {
    const Op& op = ops_[static_cast<std::size_t>(op_index)];
    const Index w = widths_[op.out];
    float* y = ptr(op.out);
    switch (op.kind) {
      case Kind::Linear: {
        const Index in = widths_[op.in[0]];
        const float* a = ptr(op.in[0]);
        if (ws != nullptr && op.cond_tail > 0) {
          // y = W_head a[:, :in-C] + (W_cond cond + b), the bracket cached per row.
          const Index C = op.cond_tail, head = in - C;
          const std::size_t per_row = cache_per_row_;
          for (Index r = 0; r < B; ++r) {
            const float* c = a + r * in + head;
            float* key = ws->cond_cache_.data() + static_cast<std::size_t>(r) * per_row + op.cache_offset;
            float* value = key + C;
            unsigned char& valid = ws->cache_valid_[static_cast<std::size_t>(r) * cache_slots_ + op.cache_slot];
            if (!valid || !std::equal(c, c + C, key)) {
              std::copy(c, c + C, key);
              Eigen::Map<Eigen::VectorXf> v(value, w);
              v.noalias() = op.weight_cond * Eigen::Map<const Eigen::VectorXf>(c, C);
              if (op.bias.size()) v += op.bias;
              valid = 1;
            }
          }
          detail::linear_small(op.weight_head, &op.packed_head, a, in, B, y);
          for (Index r = 0; r < B; ++r)
            Eigen::Map<Eigen::VectorXf>(y + r * w, w) += Eigen::Map<const Eigen::VectorXf>(
                ws->cond_cache_.data() + static_cast<std::size_t>(r) * per_row + op.cache_offset + C, w);
        } else if (B <= kMaxSmallBatch) {
          detail::linear_small(op.weight, &op.packed, a, in, B, y);
          if (op.bias.size()) RowMap(y, B, w).rowwise() += op.bias.transpose();
        } else {
          detail::linear_batch(op.weight, &op.packed_gemm, op.bias, a, B, y);
        }
        break;
      }
      case Kind::ReLU: {
        ArrMap(y, B * w) = ConstArrMap(ptr(op.in[0]), B * w).max(0.0f);
        break;
      }
      case Kind::SiLU: {
        ConstArrMap a(ptr(op.in[0]), B * w);
        ArrMap(y, B * w) = a / (1.0f + (-a).exp());
        break;
      }
      case Kind::GELU: {
        ConstArrMap a(ptr(op.in[0]), B * w);
        ArrMap(y, B * w) = 0.5f * a * (1.0f + (a * kSqrt1_2).erf());
        break;
      }
      case Kind::Mish: {
        ConstArrMap a(ptr(op.in[0]), B * w);
        ArrMap Y(y, B * w);
        // Written without temporaries so the batch-1 path stays allocation-free.
        Y = a.min(kMishThreshold).exp();
        Y = Y * (Y + 2.0f);
        Y = a * Y / (Y + 2.0f);
        break;
      }
      case Kind::LayerNorm: {
        const float* a = ptr(op.in[0]);
        const float inv_w = 1.0f / static_cast<float>(w);
        for (Index r = 0; r < B; ++r) {
          Eigen::Map<const Eigen::ArrayXf> ar(a + r * w, w);
          Eigen::Map<Eigen::ArrayXf> yr(y + r * w, w);
          const float mean = ar.sum() * inv_w;
          yr = ar - mean;
          const float var = yr.square().sum() * inv_w;
          yr *= 1.0f / std::sqrt(var + op.eps);
          if (op.gamma.size()) yr = yr * op.gamma.array() + op.beta.array();
        }
        break;
      }
      case Kind::TimeEmbedding: {
        const float* a = ptr(op.in[0]);
        const Index h = op.freqs.size();
        for (Index r = 0; r < B; ++r) {
          float* yr = y + r * w;
          Eigen::Map<Eigen::ArrayXf> first(yr, h), second(yr + h, h);
          Eigen::Map<Eigen::ArrayXf>& sin_part = op.cos_first ? second : first;
          Eigen::Map<Eigen::ArrayXf>& cos_part = op.cos_first ? first : second;
          sin_part = op.freqs.array() * a[r];
          cos_part = sin_part.cos();
          sin_part = sin_part.sin();
        }
        break;
      }
      case Kind::Concat: {
        for (Index r = 0; r < B; ++r) {
          float* yr = y + r * w;
          for (int id : op.in) {
            const Index wi = widths_[id];
            std::copy(ptr(id) + r * wi, ptr(id) + (r + 1) * wi, yr);
            yr += wi;
          }
        }
        break;
      }
      case Kind::Add: {
        ArrMap Y(y, B * w);
        Y = ConstArrMap(ptr(op.in[0]), B * w) + ConstArrMap(ptr(op.in[1]), B * w);
        for (std::size_t k = 2; k < op.in.size(); ++k) Y += ConstArrMap(ptr(op.in[k]), B * w);
        break;
      }
      case Kind::FiLM: {
        const float* hp = ptr(op.in[0]);
        const float* pp = ptr(op.in[1]);
        for (Index r = 0; r < B; ++r) {
          Eigen::Map<const Eigen::ArrayXf> h(hp + r * w, w), scale(pp + r * 2 * w, w), shift(pp + r * 2 * w + w, w);
          Eigen::Map<Eigen::ArrayXf>(y + r * w, w) = h * (scale + op.scale_offset) + shift;
        }
        break;
      }
    }
  }
}

void Network::load_inputs(const Eigen::Ref<const RowMatrixXf>& x, const Eigen::Ref<const Eigen::VectorXf>& t,
                          const Eigen::Ref<const RowMatrixXf>& cond, float* buf) const {
  const Index B = x.rows();
  RowMap(buf + B * static_cast<Index>(offsets_[x_id_]), B, input_dim_) = x;
  if (t_id_ >= 0) Eigen::Map<Eigen::VectorXf>(buf + B * static_cast<Index>(offsets_[t_id_]), B) = t;
  if (cond_id_ >= 0 && cond_dim_ > 0) RowMap(buf + B * static_cast<Index>(offsets_[cond_id_]), B, cond_dim_) = cond;
}

void Network::check_batch(const Eigen::Ref<const RowMatrixXf>& x, const Eigen::Ref<const Eigen::VectorXf>& t,
                          const Eigen::Ref<const RowMatrixXf>& cond) const {
  require_shape(x, -1, input_dim_, "x");
  require_finite(x, "x");
  const Index B = x.rows();
  if (uses_time_) {
    if (t.size() != B)
      throw std::invalid_argument("t: expected length " + std::to_string(B) + " (one time per row of x), got " +
                                  std::to_string(t.size()));
    require_finite(t, "t");
  }
  if (cond_dim_ > 0) {
    require_shape(cond, B, cond_dim_, "cond");
    require_finite(cond, "cond");
  } else if (cond.cols() != 0) {
    throw std::invalid_argument("cond: the network takes no condition (cond_dim 0), got shape " +
                                shape_str(cond.rows(), cond.cols()));
  }
}

void Network::forward(const Eigen::Ref<const RowMatrixXf>& x, const Eigen::Ref<const Eigen::VectorXf>& t,
                      const Eigen::Ref<const RowMatrixXf>& cond, RowMatrixXf& out) const {
  check_batch(x, t, cond);
  const Index B = x.rows();
  out.resize(B, output_dim_);
  if (B == 0) return;
  Eigen::VectorXf buf(B * static_cast<Index>(workspace_size_));
  load_inputs(x, t, cond, buf.data());
  run(B, buf.data());
  out = ConstRowMap(buf.data() + B * static_cast<Index>(offsets_[out_id_]), B, output_dim_);
}

void Network::forward_one(const float* x, float t, const float* cond, float* out, Workspace& ws) const {
  forward_rows(x, &t, cond, 1, out, ws);
}

void Network::forward_rows(const float* x, const float* t, const float* cond, int rows, float* out,
                           Workspace& ws) const {
  if (out == nullptr) throw std::invalid_argument("out: null pointer");
  begin_rows(x, t, cond, rows, ws);
  run(rows, ws.buffer_.data(), ws.owner_ == id_ ? &ws : nullptr);  // another network's workspace: no cache
  end_rows(rows, out, ws);
}

void Network::begin_rows(const float* x, const float* t, const float* cond, int rows, Workspace& ws) const {
  if (ws.buffer_.size() != workspace_size_ * static_cast<std::size_t>(ws.max_rows_) || ws.max_rows_ < 1)
    throw std::invalid_argument("ws: workspace holds " + std::to_string(ws.buffer_.size()) + " floats, this network needs " +
                                std::to_string(workspace_size_) + " per row (use make_workspace() of the same network)");
  if (rows < 1 || rows > ws.max_rows_)
    throw std::invalid_argument("rows: expected 1..." + std::to_string(ws.max_rows_) + " (workspace capacity), got " +
                                std::to_string(rows));
  if (x == nullptr) throw std::invalid_argument("x: null pointer");
  if (uses_time_ && t == nullptr) throw std::invalid_argument("t: null pointer but the network has a time input");
  if (cond_dim_ > 0 && cond == nullptr)
    throw std::invalid_argument("cond: null pointer but cond_dim is " + std::to_string(cond_dim_));
  const Index B = rows;
  float* buf = ws.buffer_.data();
  float* xs = buf + B * static_cast<Index>(offsets_[x_id_]);
  for (Index k = 0; k < B * input_dim_; ++k) {
    if (!std::isfinite(x[k])) throw std::invalid_argument("x: expected finite values (found NaN or Inf)");
    xs[k] = x[k];
  }
  if (t_id_ >= 0) {
    float* ts = buf + B * static_cast<Index>(offsets_[t_id_]);
    for (Index r = 0; r < B; ++r) {
      if (!std::isfinite(t[r])) throw std::invalid_argument("t: expected finite values (found NaN or Inf)");
      ts[r] = t[r];
    }
  }
  if (cond_id_ >= 0) {
    float* cs = buf + B * static_cast<Index>(offsets_[cond_id_]);
    for (Index k = 0; k < B * cond_dim_; ++k) {
      if (!std::isfinite(cond[k])) throw std::invalid_argument("cond: expected finite values (found NaN or Inf)");
      cs[k] = cond[k];
    }
  }
}

namespace {
// The checks of the staged calls build their messages only on failure (the batch-1 path must not allocate).
void check_rows(int rows, int max_rows) {
  if (rows < 1 || rows > max_rows)
    throw std::invalid_argument("rows: expected 1..." + std::to_string(max_rows) + " (workspace capacity), got " +
                                std::to_string(rows));
}
void check_op_range(int op_begin, int op_end, int num_ops) {
  if (!(0 <= op_begin && op_begin <= op_end && op_end <= num_ops))
    throw std::invalid_argument("op_begin, op_end: expected 0 <= op_begin <= op_end <= " + std::to_string(num_ops) +
                                ", got " + std::to_string(op_begin) + ", " + std::to_string(op_end));
}
}  // namespace

void Network::run_rows(int rows, Workspace& ws, int op_begin, int op_end) const {
  check_rows(rows, ws.max_rows_);
  check_op_range(op_begin, op_end, num_ops());
  run(rows, ws.buffer_.data(), ws.owner_ == id_ ? &ws : nullptr, op_begin, op_end);
}

void Network::end_rows(int rows, float* out, Workspace& ws) const {
  if (out == nullptr) throw std::invalid_argument("out: null pointer");
  check_rows(rows, ws.max_rows_);
  const float* o = ws.buffer_.data() + static_cast<Index>(rows) * static_cast<Index>(offsets_[out_id_]);
  std::copy(o, o + static_cast<Index>(rows) * output_dim_, out);
}

void Network::begin_batch(const Eigen::Ref<const RowMatrixXf>& x, const Eigen::Ref<const Eigen::VectorXf>& t,
                          const Eigen::Ref<const RowMatrixXf>& cond, float* buf) const {
  check_batch(x, t, cond);
  load_inputs(x, t, cond, buf);
}

void Network::run_batch(Index B, float* buf, int op_begin, int op_end) const {
  check_op_range(op_begin, op_end, num_ops());
  run(B, buf, nullptr, op_begin, op_end);
}

std::size_t Network::weight_floats(int op_begin, int op_end) const {
  std::size_t n = 0;
  for (int k = std::max(op_begin, 0); k < std::min(op_end, num_ops()); ++k) {
    const Op& op = ops_[static_cast<std::size_t>(k)];
    if (op.kind != Kind::Linear) continue;
    n += static_cast<std::size_t>(op.cond_tail > 0 ? op.weight_head.size() : op.weight.size());
  }
  return n;
}

// ------------------------------------------------------------------------------------------- VJP

void Network::input_vjp(const Eigen::Ref<const RowMatrixXf>& x, const Eigen::Ref<const Eigen::VectorXf>& t,
                        const Eigen::Ref<const RowMatrixXf>& cond, const Eigen::Ref<const RowMatrixXf>& out_grad,
                        RowMatrixXf& x_grad) const {
  check_batch(x, t, cond);
  const Index B = x.rows();
  require_shape(out_grad, B, output_dim_, "out_grad");
  require_finite(out_grad, "out_grad");
  x_grad.setZero(B, input_dim_);
  if (B == 0) return;
  Eigen::VectorXf buf(B * static_cast<Index>(workspace_size_));
  Eigen::VectorXf grad = Eigen::VectorXf::Zero(buf.size());
  load_inputs(x, t, cond, buf.data());
  run(B, buf.data());
  auto val = [&](int id) { return buf.data() + B * static_cast<Index>(offsets_[id]); };
  auto grd = [&](int id) { return grad.data() + B * static_cast<Index>(offsets_[id]); };
  const bool out_needs_grad = ops_.back().needs_grad;
  if (!out_needs_grad) return;  // output independent of x
  RowMap(grd(out_id_), B, output_dim_) = out_grad;
  std::vector<char> needs(widths_.size(), 0);
  needs[x_id_] = 1;
  for (const Op& op : ops_) needs[op.out] = op.needs_grad ? 1 : 0;

  for (auto it = ops_.rbegin(); it != ops_.rend(); ++it) {
    const Op& op = *it;
    if (!op.needs_grad) continue;
    const Index w = widths_[op.out];
    const float* gy = grd(op.out);
    const int a_id = op.in[0];
    switch (op.kind) {
      case Kind::Linear: {
        const Index in = widths_[a_id];
        if (B <= kMaxSmallBatch) {  // per-row GEMV: Eigen's GEMM packs W on every call
          for (Index r = 0; r < B; ++r)
            Eigen::Map<Eigen::VectorXf>(grd(a_id) + r * in, in).noalias() +=
                op.weight.transpose() * Eigen::Map<const Eigen::VectorXf>(gy + r * w, w);
        } else {
          RowMap(grd(a_id), B, in).noalias() += ConstRowMap(gy, B, w) * op.weight;
        }
        break;
      }
      case Kind::ReLU: {
        ConstArrMap a(val(a_id), B * w);
        ArrMap(grd(a_id), B * w) += (a > 0.0f).select(ConstArrMap(gy, B * w), 0.0f);
        break;
      }
      case Kind::SiLU: {
        ConstArrMap a(val(a_id), B * w);
        Eigen::ArrayXf s = 1.0f / (1.0f + (-a).exp());
        ArrMap(grd(a_id), B * w) += ConstArrMap(gy, B * w) * s * (1.0f + a * (1.0f - s));
        break;
      }
      case Kind::GELU: {
        ConstArrMap a(val(a_id), B * w);
        Eigen::ArrayXf d = 0.5f * (1.0f + (a * kSqrt1_2).erf()) + a * kInvSqrt2Pi * (-0.5f * a.square()).exp();
        ArrMap(grd(a_id), B * w) += ConstArrMap(gy, B * w) * d;
        break;
      }
      case Kind::Mish: {
        ConstArrMap a(val(a_id), B * w);
        Eigen::ArrayXf tsp = mish_tanh_softplus(a);
        Eigen::ArrayXf sig = 1.0f / (1.0f + (-a).exp());
        ArrMap(grd(a_id), B * w) += ConstArrMap(gy, B * w) * (tsp + a * (1.0f - tsp.square()) * sig);
        break;
      }
      case Kind::LayerNorm: {
        const float inv_w = 1.0f / static_cast<float>(w);
        Eigen::ArrayXf xhat(w), g(w);
        for (Index r = 0; r < B; ++r) {
          Eigen::Map<const Eigen::ArrayXf> ar(val(a_id) + r * w, w), gyr(gy + r * w, w);
          const float mean = ar.sum() * inv_w;
          xhat = ar - mean;
          const float rstd = 1.0f / std::sqrt(xhat.square().sum() * inv_w + op.eps);
          xhat *= rstd;
          g = op.gamma.size() ? (gyr * op.gamma.array()).eval() : Eigen::ArrayXf(gyr);
          const float mg = g.sum() * inv_w;
          const float mgx = (g * xhat).sum() * inv_w;
          Eigen::Map<Eigen::ArrayXf>(grd(a_id) + r * w, w) += rstd * (g - mg - xhat * mgx);
        }
        break;
      }
      case Kind::TimeEmbedding: {
        const Index h = op.freqs.size();
        for (Index r = 0; r < B; ++r) {
          const float a = val(a_id)[r];
          const float* gs = gy + r * w + (op.cos_first ? h : 0);
          const float* gc = gy + r * w + (op.cos_first ? 0 : h);
          float acc = 0.0f;
          for (Index k = 0; k < h; ++k) {
            const float f = op.freqs[k];
            acc += f * (gs[k] * std::cos(f * a) - gc[k] * std::sin(f * a));
          }
          grd(a_id)[r] += acc;
        }
        break;
      }
      case Kind::Concat: {
        Index col = 0;
        for (int id : op.in) {
          const Index wi = widths_[id];
          if (needs[id]) RowMap(grd(id), B, wi) += ConstRowMap(gy, B, w).middleCols(col, wi);
          col += wi;
        }
        break;
      }
      case Kind::Add: {
        for (int id : op.in)
          if (needs[id]) ArrMap(grd(id), B * w) += ConstArrMap(gy, B * w);
        break;
      }
      case Kind::FiLM: {
        const int p_id = op.in[1];
        for (Index r = 0; r < B; ++r) {
          Eigen::Map<const Eigen::ArrayXf> gyr(gy + r * w, w), h(val(a_id) + r * w, w), scale(val(p_id) + r * 2 * w, w);
          if (needs[a_id]) Eigen::Map<Eigen::ArrayXf>(grd(a_id) + r * w, w) += gyr * (scale + op.scale_offset);
          if (needs[p_id]) {
            Eigen::Map<Eigen::ArrayXf>(grd(p_id) + r * 2 * w, w) += gyr * h;
            Eigen::Map<Eigen::ArrayXf>(grd(p_id) + r * 2 * w + w, w) += gyr;
          }
        }
        break;
      }
    }
  }
  x_grad = ConstRowMap(grd(x_id_), B, input_dim_);
}

}  // namespace ea::nn
