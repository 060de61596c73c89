#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <new>
#include <random>
#include <thread>

#include "nn/network.hpp"

// ---------------------------------------------------------------- allocation counting
// Every heap allocation of this process goes through malloc/calloc/realloc (operator new and
// Eigen's aligned_malloc call malloc), so counting them here catches any allocation made by
// the library on the batch-1 path.
// Sanitizer builds (make test-asan) own malloc: replacing it there runs this code before the
// sanitizer runtime is initialised, so the counting hook (and the test using it) is compiled out.
#if defined(__SANITIZE_ADDRESS__)
#define EA_COUNT_ALLOCATIONS 0
#else
#define EA_COUNT_ALLOCATIONS 1
#endif
static std::atomic<long> g_allocations{0};
static std::atomic<bool> g_counting{false};
#if EA_COUNT_ALLOCATIONS
extern "C" void* __libc_malloc(std::size_t);
extern "C" void* __libc_calloc(std::size_t, std::size_t);
extern "C" void* __libc_realloc(void*, std::size_t);
extern "C" void* malloc(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) ++g_allocations;
  return __libc_malloc(n);
}
extern "C" void* calloc(std::size_t n, std::size_t m) {
  if (g_counting.load(std::memory_order_relaxed)) ++g_allocations;
  return __libc_calloc(n, m);
}
extern "C" void* realloc(void* p, std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) ++g_allocations;
  return __libc_realloc(p, n);
}
#endif

namespace {

using ea::RowMatrixXf;
using ea::nn::LayerSpec;
using ea::nn::Network;
using ea::nn::WeightMap;

LayerSpec L(const std::string& type, std::vector<std::string> inputs, const std::string& output,
            const std::string& name = "") {
  LayerSpec s;
  s.type = type;
  s.inputs = std::move(inputs);
  s.output = output;
  s.name = name;
  return s;
}
LayerSpec input(const std::string& output, int dim) {
  LayerSpec s = L("input", {}, output);
  s.dim = dim;
  return s;
}
LayerSpec linear(const std::string& name, const std::string& in, int nin, int nout, bool bias = true) {
  LayerSpec s = L("linear", {in}, name, name);
  s.in_features = nin;
  s.out_features = nout;
  s.bias = bias;
  return s;
}
RowMatrixXf mat(int r, int c, std::initializer_list<float> v) {
  RowMatrixXf m(r, c);
  std::copy(v.begin(), v.end(), m.data());
  return m;
}
RowMatrixXf random(int r, int c, std::mt19937_64& gen, float scale = 1.0f) {
  std::normal_distribution<float> n(0.0f, scale);
  RowMatrixXf m(r, c);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n(gen);
  return m;
}
std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "<no exception>";
}
const Eigen::VectorXf kNoTime(0);
const RowMatrixXf kNoCond(1, 0);

/// The standard FiLM-residual denoiser used by several tests.
Network film_net(int hidden, int depth, const std::string& act, int cond_dim = 5, std::uint64_t seed = 7) {
  ea::nn::DenoiserOptions o;
  o.input_dim = 4;
  o.cond_dim = cond_dim;
  o.hidden = hidden;
  o.depth = depth;
  o.time_embed_dim = 8;
  o.activation = act;
  o.film = true;
  o.cond_embed_dim = 12;
  o.time_scale = 3.0f;
  auto spec = ea::nn::denoiser_spec(o);
  auto w = ea::nn::init_weights(spec, seed);
  // Non-trivial LayerNorm affine parameters.
  std::mt19937_64 gen(seed + 1);
  for (auto& [k, v] : w)
    if (k.find("_norm.") != std::string::npos) v += random(1, v.cols(), gen, 0.3f);
  return Network(spec, w);
}

}  // namespace

// ---------------------------------------------------------------- forward vs hand-computed values

TEST(NN, LinearReluLinearByHand) {
  std::vector<LayerSpec> spec = {input("x", 2), linear("l1", "x", 2, 2), L("relu", {"l1"}, "r"),
                                 linear("l2", "r", 2, 1)};
  WeightMap w = {{"l1.weight", mat(2, 2, {1, -2, 3, 0.5})}, {"l1.bias", mat(1, 2, {0.5, -10})},
                 {"l2.weight", mat(1, 2, {2, -1})},         {"l2.bias", mat(1, 1, {0.25})}};
  Network net(spec, w);
  EXPECT_EQ(net.input_dim(), 2);
  EXPECT_EQ(net.output_dim(), 1);
  EXPECT_EQ(net.cond_dim(), 0);
  EXPECT_FALSE(net.uses_time());
  EXPECT_EQ(net.num_parameters(), 4u + 2u + 2u + 1u);
  RowMatrixXf x = mat(2, 2, {1, 2, 4, -1});
  RowMatrixXf out;
  net.forward(x, kNoTime, RowMatrixXf(2, 0), out);
  // row 0: l1 = [1-4+0.5, 3+1-10] = [-2.5, -6] -> relu 0,0 -> 0.25
  // row 1: l1 = [4+2+0.5, 12-0.5-10] = [6.5, 1.5] -> 2*6.5 - 1.5 + 0.25 = 11.75
  EXPECT_FLOAT_EQ(out(0, 0), 0.25f);
  EXPECT_FLOAT_EQ(out(1, 0), 11.75f);
}

TEST(NN, ActivationsByHand) {
  const float xs[] = {-3.0f, -1.0f, 0.0f, 0.5f, 1.0f, 2.0f, 25.0f};
  for (const std::string act : {"relu", "silu", "gelu", "mish"}) {
    Network net({input("x", 7), L(act, {"x"}, "y")}, {});
    RowMatrixXf x(1, 7), out;
    std::copy(xs, xs + 7, x.data());
    net.forward(x, kNoTime, kNoCond, out);
    for (int i = 0; i < 7; ++i) {
      const double a = xs[i];
      double ref = 0;
      if (act == "relu") ref = a > 0 ? a : 0;
      if (act == "silu") ref = a / (1 + std::exp(-a));
      if (act == "gelu") ref = 0.5 * a * (1 + std::erf(a / std::sqrt(2.0)));
      if (act == "mish") ref = a * std::tanh(std::log1p(std::exp(a)));
      EXPECT_NEAR(out(0, i), ref, 2e-6 * (1 + std::abs(ref))) << act << "(" << a << ")";
    }
  }
  // Known constants.
  Network gelu({input("x", 1), L("gelu", {"x"}, "y")}, {});
  RowMatrixXf out;
  gelu.forward(mat(1, 1, {1.0f}), kNoTime, kNoCond, out);
  EXPECT_NEAR(out(0, 0), 0.8413447f, 1e-6);
}

TEST(NN, LayerNormTimeEmbeddingConcatAddFilmByHand) {
  // layer_norm of [1,2,3] with gamma [1,2,-1], beta [0,1,0.5]
  LayerSpec ln = L("layer_norm", {"x"}, "n", "ln");
  ln.dim = 3;
  ln.eps = 1e-5f;
  Network net({input("x", 3), ln}, {{"ln.weight", mat(1, 3, {1, 2, -1})}, {"ln.bias", mat(1, 3, {0, 1, 0.5})}});
  RowMatrixXf out;
  net.forward(mat(1, 3, {1, 2, 3}), kNoTime, kNoCond, out);
  const float r = 1.0f / std::sqrt(2.0f / 3.0f + 1e-5f);
  EXPECT_NEAR(out(0, 0), -r, 1e-6);
  EXPECT_NEAR(out(0, 1), 1.0f, 1e-6);
  EXPECT_NEAR(out(0, 2), -r + 0.5f, 1e-6);

  // time_embedding dim 4, freq_shift 0 -> freqs [1, 0.01] * time_scale 2; concat with x; film; add.
  LayerSpec te = L("time_embedding", {"t"}, "te");
  te.dim = 4;
  te.freq_shift = 0.0f;
  te.time_scale = 2.0f;
  LayerSpec te_cos = te;
  te_cos.output = "tc";
  te_cos.cos_first = true;
  LayerSpec film = L("film", {"h", "p"}, "f");
  film.scale_offset = 0.5f;
  std::vector<LayerSpec> spec = {input("x", 2),  input("t", 1), input("cond", 4), te, te_cos,
                                 L("concat", {"x", "te"}, "h6"), L("add", {"te", "tc", "cond"}, "h"),
                                 L("concat", {"h", "h"}, "p8"),  linear("p", "p8", 8, 8, false),
                                 film, L("concat", {"h6", "f"}, "y")};
  RowMatrixXf P = RowMatrixXf::Identity(8, 8);
  Network net2(spec, {{"p.weight", P}});
  EXPECT_TRUE(net2.uses_time());
  EXPECT_EQ(net2.cond_dim(), 4);
  EXPECT_EQ(net2.output_dim(), 10);
  Eigen::VectorXf t(1);
  t << 0.7f;
  RowMatrixXf cond = mat(1, 4, {0.1f, -0.2f, 0.3f, 0.4f});
  net2.forward(mat(1, 2, {5, 6}), t, cond, out);
  const double f0 = 2 * 0.7, f1 = 2 * 0.7 * 0.01;
  const double sinv[2] = {std::sin(f0), std::sin(f1)}, cosv[2] = {std::cos(f0), std::cos(f1)};
  const double teref[4] = {sinv[0], sinv[1], cosv[0], cosv[1]};
  const double tcref[4] = {cosv[0], cosv[1], sinv[0], sinv[1]};
  const double c[4] = {0.1, -0.2, 0.3, 0.4};
  EXPECT_FLOAT_EQ(out(0, 0), 5.0f);
  EXPECT_FLOAT_EQ(out(0, 1), 6.0f);
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(out(0, 2 + k), teref[k], 1e-6);
    const double h = teref[k] + tcref[k] + c[k];
    // p = [h, h]: scale = h, shift = h -> f = h * (0.5 + h) + h
    EXPECT_NEAR(out(0, 6 + k), h * (0.5 + h) + h, 1e-5);
  }
}

// ---------------------------------------------------------------- batch-1 == batched, VJP

TEST(NN, ForwardOneEqualsBatched) {
  for (const std::string act : {"relu", "silu", "gelu", "mish"}) {
    Network net = film_net(32, 3, act);
    std::mt19937_64 gen(3);
    const int B = 9;
    RowMatrixXf x = random(B, 4, gen), cond = random(B, 5, gen), out;
    Eigen::VectorXf t = Eigen::VectorXf::LinSpaced(B, 0.0f, 1.0f);
    net.forward(x, t, cond, out);
    ASSERT_EQ(out.rows(), B);
    ASSERT_EQ(out.cols(), 4);
    auto ws = net.make_workspace();
    for (int r = 0; r < B; ++r) {
      Eigen::RowVectorXf o(4);
      net.forward_one(x.row(r).data(), t[r], cond.row(r).data(), o.data(), ws);
      for (int k = 0; k < 4; ++k) EXPECT_NEAR(o[k], out(r, k), 1e-5f * (1 + std::abs(out(r, k)))) << act;
    }
  }
}

TEST(NN, ForwardRowsEqualsBatched) {
  Network net = film_net(40, 2, "gelu");  // 40 = 5 AVX blocks, odd widths elsewhere (4, 5, 12)
  std::mt19937_64 gen(4);
  for (int B : {1, 2, 3, 5, 16, 17, 40}) {
    RowMatrixXf x = random(B, 4, gen), cond = random(B, 5, gen), out;
    Eigen::VectorXf t = Eigen::VectorXf::LinSpaced(B, 0.0f, 1.0f);
    net.forward(x, t, cond, out);
    if (B > Network::kMaxSmallBatch) continue;  // batched GEMM path checked against rows below
    auto ws = net.make_workspace(B);
    EXPECT_EQ(ws.max_rows(), B);
    RowMatrixXf got(B, 4);
    net.forward_rows(x.data(), t.data(), cond.data(), B, got.data(), ws);
    EXPECT_LT((got - out).cwiseAbs().maxCoeff(), 1e-5f) << B;
    for (int r = 0; r < B; ++r) {  // and every row alone
      Eigen::RowVectorXf o(4);
      net.forward_one(x.row(r).data(), t[r], cond.row(r).data(), o.data(), ws);
      EXPECT_LT((o - out.row(r)).cwiseAbs().maxCoeff(), 1e-5f) << B;
    }
  }
  // Large batches (Eigen GEMM) against per-row evaluation.
  RowMatrixXf x = random(40, 4, gen), cond = random(40, 5, gen), out;
  Eigen::VectorXf t = Eigen::VectorXf::LinSpaced(40, 0.0f, 1.0f);
  net.forward(x, t, cond, out);
  auto ws = net.make_workspace();
  for (int r = 0; r < 40; ++r) {
    Eigen::RowVectorXf o(4);
    net.forward_one(x.row(r).data(), t[r], cond.row(r).data(), o.data(), ws);
    EXPECT_LT((o - out.row(r)).cwiseAbs().maxCoeff(), 1e-5f);
  }
  EXPECT_THROW(net.forward_rows(x.data(), t.data(), cond.data(), 2, out.data(), ws), std::invalid_argument);
  EXPECT_THROW(net.make_workspace(Network::kMaxSmallBatch + 1), std::invalid_argument);
  EXPECT_THROW(net.make_workspace(0), std::invalid_argument);
}

TEST(NN, InputVjpMatchesFiniteDifferences) {
  for (const std::string act : {"relu", "silu", "gelu", "mish"}) {
    Network net = film_net(16, 2, act);
    std::mt19937_64 gen(11);
    const int B = 3;
    RowMatrixXf x = random(B, 4, gen), cond = random(B, 5, gen), g = random(B, 4, gen), grad;
    Eigen::VectorXf t = Eigen::VectorXf::LinSpaced(B, 0.1f, 0.9f);
    net.input_vjp(x, t, cond, g, grad);
    ASSERT_EQ(grad.rows(), B);
    ASSERT_EQ(grad.cols(), 4);
    const float h = 1e-2f;
    for (int r = 0; r < B; ++r)
      for (int k = 0; k < 4; ++k) {
        RowMatrixXf xp = x, xm = x, op, om;
        xp(r, k) += h;
        xm(r, k) -= h;
        net.forward(xp, t, cond, op);
        net.forward(xm, t, cond, om);
        const double fd = ((op - om).row(r).cast<double>().dot(g.row(r).cast<double>())) / (2.0 * h);
        EXPECT_NEAR(grad(r, k), fd, 2e-3 * (1 + std::abs(fd))) << act << " row " << r << " col " << k;
      }
  }
}

TEST(NN, LargeBatchVjpEqualsPerRowVjp) {
  Network net = film_net(24, 2, "mish");
  std::mt19937_64 gen(13);
  const int B = Network::kMaxSmallBatch + 9;  // Eigen GEMM backward path
  RowMatrixXf x = random(B, 4, gen), cond = random(B, 5, gen), g = random(B, 4, gen), grad, one;
  Eigen::VectorXf t = Eigen::VectorXf::LinSpaced(B, 0.0f, 1.0f);
  net.input_vjp(x, t, cond, g, grad);
  for (int r = 0; r < B; ++r) {
    net.input_vjp(x.row(r), t.segment(r, 1), cond.row(r), g.row(r), one);
    EXPECT_LT((one.row(0) - grad.row(r)).cwiseAbs().maxCoeff(), 1e-5f) << r;
  }
}

TEST(NN, VjpThroughEveryLayerTypeAndSharedTensors) {
  // x feeds a time_embedding (via a width-1 linear), concat, add and both FiLM inputs.
  LayerSpec te = L("time_embedding", {"s"}, "te");
  te.dim = 6;
  LayerSpec ln = L("layer_norm", {"c"}, "n", "ln");
  ln.dim = 9;
  LayerSpec film = L("film", {"n", "p"}, "f");
  std::vector<LayerSpec> spec = {input("x", 3), linear("s", "x", 3, 1), te, L("concat", {"x", "te"}, "c"), ln,
                                 linear("p", "c", 9, 18), film, L("gelu", {"f"}, "g"), L("add", {"g", "c"}, "y")};
  std::mt19937_64 gen(5);
  auto w = ea::nn::init_weights(spec, 2);
  w["ln.weight"] += random(1, 9, gen, 0.3f);
  w["ln.bias"] += random(1, 9, gen, 0.3f);
  Network net(spec, w);
  RowMatrixXf x = random(4, 3, gen), g = random(4, 9, gen), grad;
  net.input_vjp(x, kNoTime, RowMatrixXf(4, 0), g, grad);
  const float h = 1e-2f;
  for (int r = 0; r < 4; ++r)
    for (int k = 0; k < 3; ++k) {
      RowMatrixXf xp = x, xm = x, op, om;
      xp(r, k) += h;
      xm(r, k) -= h;
      net.forward(xp, kNoTime, RowMatrixXf(4, 0), op);
      net.forward(xm, kNoTime, RowMatrixXf(4, 0), om);
      const double fd = ((op - om).row(r).cast<double>().dot(g.row(r).cast<double>())) / (2.0 * h);
      EXPECT_NEAR(grad(r, k), fd, 2e-3 * (1 + std::abs(fd))) << "row " << r << " col " << k;
    }
}

// ---------------------------------------------------------------- allocation-free batch-1 path

TEST(NN, ForwardOneDoesNotAllocate) {
  if (!EA_COUNT_ALLOCATIONS) GTEST_SKIP() << "allocation counting replaces malloc: not under a sanitizer";
  // The counter itself works.
  g_allocations = 0;
  g_counting = true;
  RowMatrixXf probe = RowMatrixXf::Random(64, 64);
  g_counting = false;
  ASSERT_GE(g_allocations.load(), 1);
  ASSERT_TRUE(probe.allFinite());

  for (const std::string act : {"relu", "silu", "gelu", "mish"}) {
    Network net = film_net(64, 3, act);
    ea::nn::DenoiserOptions o;
    o.activation = act;
    o.cond_dim = 6;
    Network mlp(ea::nn::denoiser_spec(o), ea::nn::init_weights(ea::nn::denoiser_spec(o), 1));
    for (const Network* n : {&net, &mlp}) {
      auto ws = n->make_workspace();
      std::vector<float> x(n->input_dim(), 0.3f), cond(n->cond_dim(), -0.2f), out(n->output_dim());
      n->forward_one(x.data(), 0.5f, cond.data(), out.data(), ws);  // warm-up
      g_allocations = 0;
      g_counting = true;
      for (int i = 0; i < 10; ++i) n->forward_one(x.data(), 0.1f * i, cond.data(), out.data(), ws);
      g_counting = false;
      EXPECT_EQ(g_allocations.load(), 0) << act;
      for (float v : out) EXPECT_TRUE(std::isfinite(v));
      // Small batches (pair kernel + single-row remainder).
      auto ws3 = n->make_workspace(3);
      std::vector<float> x3(3 * n->input_dim(), 0.1f), t3 = {0.1f, 0.5f, 0.9f}, c3(3 * n->cond_dim(), 0.4f),
          o3(3 * n->output_dim());
      n->forward_rows(x3.data(), t3.data(), c3.data(), 3, o3.data(), ws3);
      g_allocations = 0;
      g_counting = true;
      for (int rows = 1; rows <= 3; ++rows) n->forward_rows(x3.data(), t3.data(), c3.data(), rows, o3.data(), ws3);
      g_counting = false;
      EXPECT_EQ(g_allocations.load(), 0) << act;
    }
  }
}

TEST(NN, SharedNetworkAcrossThreads) {
  Network net = film_net(32, 2, "silu");
  std::mt19937_64 gen(9);
  const int B = 64;
  RowMatrixXf x = random(B, 4, gen), cond = random(B, 5, gen), ref;
  Eigen::VectorXf t = Eigen::VectorXf::LinSpaced(B, 0.0f, 1.0f);
  net.forward(x, t, cond, ref);
  RowMatrixXf got[2] = {RowMatrixXf(B, 4), RowMatrixXf(B, 4)};
  std::vector<std::thread> threads;
  for (int k = 0; k < 2; ++k)
    threads.emplace_back([&, k] {
      auto ws = net.make_workspace();
      for (int rep = 0; rep < 20; ++rep)
        for (int r = 0; r < B; ++r) net.forward_one(x.row(r).data(), t[r], cond.row(r).data(), got[k].row(r).data(), ws);
    });
  for (auto& th : threads) th.join();
  for (int k = 0; k < 2; ++k) EXPECT_LT((got[k] - ref).cwiseAbs().maxCoeff(), 1e-5f);
}

// ---------------------------------------------------------------- validation

TEST(NN, MalformedSpecsThrowPreciseMessages) {
  auto spec = [] { return std::vector<LayerSpec>{input("x", 2), linear("l1", "x", 2, 3), L("relu", {"l1"}, "y")}; };
  auto weights = [] { return WeightMap{{"l1.weight", RowMatrixXf::Ones(3, 2)}, {"l1.bias", RowMatrixXf::Zero(1, 3)}}; };
  EXPECT_NO_THROW(Network(spec(), weights()));
  auto has = [](const std::string& msg, const std::string& part) {
    return msg.find(part) != std::string::npos ? ::testing::AssertionSuccess()
                                               : ::testing::AssertionFailure() << "'" << msg << "' lacks '" << part << "'";
  };
  {  // wrong weight shape
    auto w = weights();
    w["l1.weight"] = RowMatrixXf::Ones(2, 3);
    EXPECT_TRUE(has(message_of([&] { Network(spec(), w); }),
                    "layers[1] 'l1' (linear): weights['l1.weight']: expected shape (3, 2), got (2, 3)"));
    w = weights();
    w["l1.bias"] = RowMatrixXf::Zero(1, 4);
    EXPECT_TRUE(has(message_of([&] { Network(spec(), w); }), "weights['l1.bias']: expected shape (3,), got (4,)"));
  }
  {  // NaN / Inf weights
    auto w = weights();
    w["l1.weight"](1, 0) = std::nanf("");
    EXPECT_TRUE(has(message_of([&] { Network(spec(), w); }), "weights['l1.weight']: expected finite values"));
    EXPECT_TRUE(has(message_of([&] { Network(spec(), w); }), "(1, 0)"));
    w = weights();
    w["l1.bias"](0, 2) = INFINITY;
    EXPECT_TRUE(has(message_of([&] { Network(spec(), w); }), "weights['l1.bias']: expected finite values"));
  }
  {  // missing / unused weights
    auto w = weights();
    w.erase("l1.bias");
    EXPECT_TRUE(has(message_of([&] { Network(spec(), w); }), "layers[1] 'l1' (linear): missing weight 'l1.bias' (expected shape (3,))"));
    w = weights();
    w["l2.weight"] = RowMatrixXf::Ones(1, 1);
    EXPECT_TRUE(has(message_of([&] { Network(spec(), w); }), "weights['l2.weight']: not used by any layer"));
  }
  {  // unknown type, bad wiring, bad fields
    auto s = spec();
    s[2].type = "tanhh";
    EXPECT_TRUE(has(message_of([&] { Network(s, weights()); }), "layers[2] (tanhh): unknown layer type 'tanhh'"));
    s = spec();
    s[2].inputs = {"nope"};
    EXPECT_TRUE(has(message_of([&] { Network(s, weights()); }), "layers[2] (relu): inputs: tensor 'nope' is not defined"));
    s = spec();
    s[1].in_features = 3;
    EXPECT_TRUE(has(message_of([&] { Network(s, weights()); }), "layers[1] 'l1' (linear): in_features: expected 2 (width of input 'x'), got 3"));
    s = spec();
    s[2].output = "x";
    EXPECT_TRUE(has(message_of([&] { Network(s, weights()); }), "layers[2] (relu): output: tensor 'x' is already defined"));
    s = spec();
    s.push_back(L("relu", {"l1"}, "z"));  // 'y' now dead
    EXPECT_TRUE(has(message_of([&] { Network(s, weights()); }), "tensor 'y' is defined but never used"));
    s = spec();
    s[1].name = "bad name";
    EXPECT_TRUE(has(message_of([&] { Network(s, weights()); }), "name: expected an identifier"));
    s = spec();
    s.erase(s.begin());
    EXPECT_TRUE(has(message_of([&] { Network(s, weights()); }), "inputs: tensor 'x' is not defined"));
    EXPECT_TRUE(has(message_of([&] { Network({L("relu", {}, "y")}, {}); }), "inputs: expected 1 tensor(s), got 0"));
    EXPECT_TRUE(has(message_of([&] { Network({input("cond", 2), L("relu", {"cond"}, "y")}, {}); }), "no input layer defines 'x'"));
    EXPECT_TRUE(has(message_of([&] { Network({input("x", 2)}, {}); }), "cannot be an input layer"));
    EXPECT_TRUE(has(message_of([&] { Network({input("y", 2), L("relu", {"y"}, "z")}, {}); }), "an input layer defines 'x', 't' or 'cond'"));
  }
  {  // add / film / time_embedding / layer_norm checks
    std::vector<LayerSpec> s = {input("x", 2), input("cond", 3), L("add", {"x", "cond"}, "y")};
    EXPECT_TRUE(has(message_of([&] { Network(s, {}); }), "layers[2] (add): inputs: expected equal widths"));
    s = {input("x", 2), input("cond", 3), L("film", {"x", "cond"}, "y")};
    EXPECT_TRUE(has(message_of([&] { Network(s, {}); }), "layers[2] (film): inputs: FiLM parameters 'cond' must have width 2*2 = 4"));
    LayerSpec te = L("time_embedding", {"t"}, "y");
    te.dim = 5;
    EXPECT_TRUE(has(message_of([&] { Network({input("x", 1), input("t", 1), te, L("add", {"x", "x"}, "z")}, {}); }),
                    "dim: expected an even number"));
    te.dim = 2;  // h = 1, freq_shift 1 -> h - shift = 0
    EXPECT_TRUE(has(message_of([&] { Network({input("x", 1), input("t", 1), te}, {}); }), "freq_shift: expected dim/2 - freq_shift > 0"));
    te.inputs = {"x"};
    te.freq_shift = 0;
    EXPECT_TRUE(has(message_of([&] { Network({input("x", 2), te}, {}); }), "expected a width-1 tensor"));
    LayerSpec ln = L("layer_norm", {"x"}, "y", "ln");
    ln.dim = 2;
    ln.affine = false;
    ln.eps = -1;
    EXPECT_TRUE(has(message_of([&] { Network({input("x", 2), ln}, {}); }), "eps: expected a finite value > 0"));
    ln.eps = 1e-5f;
    EXPECT_NO_THROW(Network({input("x", 2), ln}, {}));
  }
}

TEST(NN, BadCallArgumentsThrow) {
  Network net = film_net(8, 1, "relu");
  RowMatrixXf out, grad;
  Eigen::VectorXf t = Eigen::VectorXf::Zero(2);
  EXPECT_NE(message_of([&] { net.forward(RowMatrixXf::Zero(2, 3), t, RowMatrixXf::Zero(2, 5), out); })
                .find("x: expected shape (B, 4), got (2, 3)"),
            std::string::npos);
  EXPECT_NE(message_of([&] { net.forward(RowMatrixXf::Zero(2, 4), Eigen::VectorXf::Zero(3), RowMatrixXf::Zero(2, 5), out); })
                .find("t: expected length 2"),
            std::string::npos);
  EXPECT_NE(message_of([&] { net.forward(RowMatrixXf::Zero(2, 4), t, RowMatrixXf::Zero(2, 0), out); }).find("cond: expected shape (2, 5)"),
            std::string::npos);
  RowMatrixXf xn = RowMatrixXf::Zero(2, 4);
  xn(1, 1) = NAN;
  EXPECT_NE(message_of([&] { net.forward(xn, t, RowMatrixXf::Zero(2, 5), out); }).find("x: expected finite"), std::string::npos);
  EXPECT_NE(message_of([&] { net.input_vjp(RowMatrixXf::Zero(2, 4), t, RowMatrixXf::Zero(2, 5), RowMatrixXf::Zero(2, 3), grad); })
                .find("out_grad: expected shape (2, 4)"),
            std::string::npos);
  Network other = film_net(16, 1, "relu");
  auto ws = other.make_workspace();
  float x[4] = {0, 0, 0, 0}, c[5] = {0, 0, 0, 0, 0}, o[4];
  EXPECT_NE(message_of([&] { net.forward_one(x, 0.f, c, o, ws); }).find("ws: workspace holds"), std::string::npos);
  ea::nn::Workspace empty;
  EXPECT_NE(message_of([&] { net.forward_one(x, 0.f, c, o, empty); }).find("ws: workspace holds"), std::string::npos);
  auto ws2 = net.make_workspace();
  EXPECT_NE(message_of([&] { net.forward_one(x, 0.f, nullptr, o, ws2); }).find("cond: null pointer"), std::string::npos);
  x[2] = NAN;
  EXPECT_NE(message_of([&] { net.forward_one(x, 0.f, c, o, ws2); }).find("x: expected finite"), std::string::npos);
  // Unconditional network: cond with 0 columns and any rows, or nullptr.
  Network unc({input("x", 2), L("relu", {"x"}, "y")}, {});
  EXPECT_NO_THROW(unc.forward(RowMatrixXf::Zero(3, 2), Eigen::VectorXf(0), RowMatrixXf(0, 0), out));
  EXPECT_NE(message_of([&] { unc.forward(RowMatrixXf::Zero(3, 2), Eigen::VectorXf(0), RowMatrixXf::Zero(3, 1), out); })
                .find("cond: the network takes no condition"),
            std::string::npos);
  EXPECT_NE(message_of([] { ea::nn::DenoiserOptions o; o.activation = "tanh"; ea::nn::denoiser_spec(o); }).find("activation:"),
            std::string::npos);
}

TEST(NN, DenoiserSpecVariantsBuild) {
  for (bool residual : {false, true})
    for (bool film : {false, true})
      for (int cond_dim : {0, 7})
        for (int ted : {0, 16}) {
          ea::nn::DenoiserOptions o;
          o.input_dim = 10;
          o.cond_dim = cond_dim;
          o.time_embed_dim = ted;
          o.hidden = 32;
          o.depth = 2;
          o.residual = residual;
          o.film = film;
          if (film && cond_dim == 0 && ted == 0) {
            EXPECT_THROW(ea::nn::denoiser_spec(o), std::invalid_argument);
            continue;
          }
          auto spec = ea::nn::denoiser_spec(o);
          Network net(spec, ea::nn::init_weights(spec, 0));
          EXPECT_EQ(net.input_dim(), 10);
          EXPECT_EQ(net.output_dim(), 10);
          EXPECT_EQ(net.cond_dim(), cond_dim);
          EXPECT_EQ(net.uses_time(), ted > 0);
        }
}

// Not a timed assertion: prints µs per batch-1 forward of the 256-wide depth-4 denoisers.
TEST(NN, TimingReport) {
  for (bool film : {false, true}) {
    ea::nn::DenoiserOptions o;
    o.input_dim = 10;
    o.cond_dim = 64;
    o.hidden = 256;
    o.depth = 4;
    o.film = film;
    o.cond_embed_dim = 128;
    auto spec = ea::nn::denoiser_spec(o);
    Network net(spec, ea::nn::init_weights(spec, 0));
    auto ws = net.make_workspace();
    std::vector<float> x(10, 0.1f), c(64, 0.2f), out(10);
    for (int i = 0; i < 200; ++i) net.forward_one(x.data(), 0.5f, c.data(), out.data(), ws);
    const int n = 2000;
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < n; ++i) net.forward_one(x.data(), 0.5f, c.data(), out.data(), ws);
    const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / n;
    auto ws2 = net.make_workspace(2);
    std::vector<float> x2(20, 0.1f), t2 = {0.5f, 0.5f}, c2(128, 0.2f), o2(20);
    net.forward_rows(x2.data(), t2.data(), c2.data(), 2, o2.data(), ws2);
    auto t1 = std::chrono::steady_clock::now();
    for (int i = 0; i < n; ++i) net.forward_rows(x2.data(), t2.data(), c2.data(), 2, o2.data(), ws2);
    const double us2 = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t1).count() / n;
    std::printf("[timing] %s hidden 256 depth 4 (%zu params): %.2f us per batch-1 forward, %.2f us per 2-row "
                "forward_rows\n", film ? "film" : "mlp", net.num_parameters(), us, us2);
    EXPECT_TRUE(std::isfinite(out[0]));
  }
}

// The small-batch path caches the condition part of the first layer (concat [x, temb, cond] ->
// linear) per workspace row; it must follow condition changes and never leak across networks.
TEST(NN, ConditionCacheFollowsConditionChangesAndNetworks) {
  ea::nn::DenoiserOptions o;
  o.input_dim = 10;
  o.cond_dim = 7;
  o.hidden = 40;
  o.depth = 3;
  const auto spec = ea::nn::denoiser_spec(o);
  const Network a(spec, ea::nn::init_weights(spec, 1)), b(spec, ea::nn::init_weights(spec, 2));
  std::mt19937_64 gen(11);
  const RowMatrixXf x = random(2, 10, gen);
  const Eigen::VectorXf t = Eigen::VectorXf::Constant(2, 0.4f);
  auto ws = a.make_workspace(2);
  RowMatrixXf first, got(2, 10), ref;
  for (int trial = 0; trial < 4; ++trial) {
    // Conditions alternate between two values; row 1 is the dropped (zero) condition.
    RowMatrixXf cond = RowMatrixXf::Zero(2, 7);
    std::mt19937_64 cond_gen(trial % 2 == 0 ? 5 : 6);
    cond.row(0) = random(1, 7, cond_gen);
    a.forward(x, t, cond, ref);  // batched path, no cache
    a.forward_rows(x.data(), t.data(), cond.data(), 2, got.data(), ws);
    EXPECT_LT((got - ref).cwiseAbs().maxCoeff(), 1e-5f) << trial;
    if (trial == 0) first = got;
    if (trial == 2) EXPECT_EQ((got - first).cwiseAbs().maxCoeff(), 0.0f);  // cache hit == miss, bit for bit
  }
  // A workspace of another network with the same layout: correct for that network, no stale cache.
  RowMatrixXf cond = random(2, 7, gen), ref_b;
  a.forward_rows(x.data(), t.data(), cond.data(), 2, got.data(), ws);
  b.forward(x, t, cond, ref_b);
  b.forward_rows(x.data(), t.data(), cond.data(), 2, got.data(), ws);
  EXPECT_LT((got - ref_b).cwiseAbs().maxCoeff(), 1e-5f);
}

// ---------------------------------------------------------------- issue 16: packed kernels
// The packed small-batch kernel must give bit-identical results to the reference kernel (the
// same function without packed weights) for every shape: tails of in (in % 8), rows past the
// last block of 4 (out % 4), odd batch rows, strided inputs.
TEST(NetworkKernels, PackedSmallBatchIsBitIdenticalToReference) {
  std::mt19937 gen(16);
  std::normal_distribution<float> normal;
  int shapes = 0;
  for (int in : {1, 3, 7, 8, 9, 15, 16, 17, 42, 52, 64, 106, 255, 256, 257}) {
    for (int out : {1, 2, 3, 4, 5, 8, 10, 20, 33, 256}) {
      ea::RowMatrixXf W(out, in);
      for (Eigen::Index i = 0; i < W.size(); ++i) W.data()[i] = normal(gen);
      ea::nn::detail::PackedLinear packed;
      packed.pack(W);
      EXPECT_EQ(packed.blocks, out / 4);
      const Eigen::Index stride = in + 5;
      for (int B : {1, 2, 3, 6, 16}) {
        ea::AlignedVector<float> a(static_cast<std::size_t>(B * stride));
        for (float& v : a) v = normal(gen);
        ea::AlignedVector<float> ref(static_cast<std::size_t>(B * out)), got(ref.size(), -1.0f);
        ea::nn::detail::linear_small(W, nullptr, a.data(), stride, B, ref.data());
        ea::nn::detail::linear_small(W, &packed, a.data(), stride, B, got.data());
        for (std::size_t k = 0; k < ref.size(); ++k)
          ASSERT_EQ(ref[k], got[k]) << "in " << in << " out " << out << " B " << B << " entry " << k;
        ++shapes;
      }
    }
  }
  EXPECT_EQ(shapes, 15 * 10 * 5);
}

// The batched kernel must give bit-identical results to Eigen's GEMM (plus the bias pass) that it
// replaces, for eligible and ineligible shapes (the latter fall back to Eigen).
TEST(NetworkKernels, BatchedKernelIsBitIdenticalToEigen) {
  std::mt19937 gen(61);
  std::normal_distribution<float> normal;
  int packed_shapes = 0;
  for (int in : {1, 5, 8, 42, 52, 106, 255, 256, 300}) {
    for (int out : {10, 16, 20, 32, 48, 64, 112, 128, 256}) {
      ea::RowMatrixXf W(out, in);
      for (Eigen::Index i = 0; i < W.size(); ++i) W.data()[i] = normal(gen);
      Eigen::VectorXf bias(out);
      for (Eigen::Index i = 0; i < out; ++i) bias[i] = normal(gen);
      ea::nn::detail::PackedGemm packed;
      packed.pack(W);
      packed_shapes += packed.empty() ? 0 : 1;
      for (int B : {17, 18, 23, 24, 29, 64, 256}) {
        ea::RowMatrixXf A(B, in);
        for (Eigen::Index i = 0; i < A.size(); ++i) A.data()[i] = normal(gen);
        if (B == 18) A.row(3).setZero();  // exact zero chains: the sign of zero must match too
        for (bool with_bias : {true, false}) {
          const Eigen::VectorXf b = with_bias ? bias : Eigen::VectorXf();
          ea::RowMatrixXf ref(B, out);
          ref.noalias() = A * W.transpose();
          if (b.size()) ref.rowwise() += b.transpose();
          ea::RowMatrixXf got = ea::RowMatrixXf::Constant(B, out, -1.0f);
          ea::nn::detail::linear_batch(W, &packed, b, A.data(), B, got.data());
          for (Eigen::Index k = 0; k < ref.size(); ++k) {
            ASSERT_EQ(std::signbit(ref.data()[k]), std::signbit(got.data()[k]))
                << "in " << in << " out " << out << " B " << B << " entry " << k;
            ASSERT_EQ(ref.data()[k], got.data()[k]) << "in " << in << " out " << out << " B " << B << " entry " << k;
          }
        }
      }
    }
  }
  EXPECT_EQ(packed_shapes, 9 * 5);  // out 16, 48, 64, 112, 256
}
