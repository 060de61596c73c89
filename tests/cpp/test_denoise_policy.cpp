// FlowPolicy / DiffusionPolicy over ea::nn networks, evaluate_pair, allocation-free batch-1 composition.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>

#include "compose/composed_field.hpp"
#include "denoise/policy.hpp"
#include "denoise/sampler.hpp"
#include "denoise/steps.hpp"

// Global allocation counter (this test executable only).
static std::atomic<long> g_allocations{0};
void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace ea;
using namespace ea::denoise;

namespace {
std::shared_ptr<const nn::Network> make_net(int dim, int cond_dim, std::uint64_t seed, int hidden = 32) {
  nn::DenoiserOptions o;
  o.input_dim = dim;
  o.cond_dim = cond_dim;
  o.hidden = hidden;
  o.depth = 3;
  o.time_embed_dim = 8;
  auto spec = nn::denoiser_spec(o);
  return std::make_shared<nn::Network>(spec, nn::init_weights(spec, seed));
}
RowMatrixXd forward(const nn::Network& net, const RowMatrixXd& x, double t, const RowMatrixXd& cond) {
  RowMatrixXf out;
  net.forward(x.cast<float>(), Eigen::VectorXf::Constant(x.rows(), float(t)), cond.cast<float>(), out);
  return out.cast<double>();
}
}  // namespace

TEST(FlowPolicy, VelocityIsTheNetworkOutputWithTimeS) {
  auto net = make_net(4, 3, 1);
  FlowPolicy p(net);
  EXPECT_EQ(p.dim(), 4);
  EXPECT_EQ(p.cond_dim(), 3);
  for (int B : {1, 5}) {
    const RowMatrixXd x = standard_normal(B, 4, 2), cond = standard_normal(B, 3, 3);
    FieldEval ev, c, u;
    p.evaluate(x, 0.3, cond, true, ev);
    EXPECT_LT((ev.v - forward(*net, x, 0.3, cond)).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_LT((ev.x1_hat - (x + 0.7 * ev.v)).cwiseAbs().maxCoeff(), 1e-12);
    p.evaluate(x, 0.3, RowMatrixXd(), false, ev);  // condition dropped = zero condition
    EXPECT_LT((ev.v - forward(*net, x, 0.3, RowMatrixXd::Zero(B, 3))).cwiseAbs().maxCoeff(), 1e-6);
    p.evaluate_pair(x, 0.8, cond, c, u);
    EXPECT_LT((c.v - forward(*net, x, 0.8, cond)).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_LT((u.v - forward(*net, x, 0.8, RowMatrixXd::Zero(B, 3))).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_LT((u.eps_hat - (x - 0.8 * u.v)).cwiseAbs().maxCoeff(), 1e-12);
  }
  // Non-denoiser network (input_dim != output_dim) is rejected.
  nn::DenoiserOptions o;
  o.input_dim = 4;
  o.output_dim = 2;
  o.hidden = 8;
  auto spec = nn::denoiser_spec(o);
  EXPECT_THROW(FlowPolicy(std::make_shared<nn::Network>(spec, nn::init_weights(spec, 0))), std::invalid_argument);
  FieldEval ev;
  EXPECT_THROW(p.evaluate(standard_normal(2, 4, 0), 0.5, standard_normal(2, 2, 0), true, ev), std::invalid_argument);
  EXPECT_THROW(p.evaluate(standard_normal(2, 4, 0), 1.5, standard_normal(2, 3, 0), true, ev), std::invalid_argument);
}

TEST(DiffusionPolicy, CommonFrameQueryOfTheEpsilonNetwork) {
  auto net = make_net(3, 2, 4);
  DiffusionSchedule sch(1000);
  DiffusionPolicy p(net, sch);
  const RowMatrixXd x = standard_normal(4, 3, 5), cond = standard_normal(4, 2, 6);
  for (double s : {0.2, 0.5, 0.9}) {
    const LevelQuery q = sch.level_for_time(s);
    ASSERT_FALSE(q.clamped);
    const RowMatrixXd eps = forward(*net, x * (std::sqrt(q.alpha_bar) / s), q.level, cond);
    FieldEval ev, c, u;
    p.evaluate(x, s, cond, true, ev);
    EXPECT_LT((ev.eps_hat - eps).cwiseAbs().maxCoeff(), 1e-5) << s;
    EXPECT_LT((ev.v - (x - eps) / s).cwiseAbs().maxCoeff(), 1e-4) << s;
    EXPECT_LT((ev.x1_hat - (x - (1 - s) * eps) / s).cwiseAbs().maxCoeff(), 1e-4) << s;
    p.evaluate_pair(x, s, cond, c, u);
    EXPECT_LT((c.v - ev.v).cwiseAbs().maxCoeff(), 1e-4);  // float32 batched paths round differently
    const RowMatrixXd eps_u = forward(*net, x * (std::sqrt(q.alpha_bar) / s), q.level, RowMatrixXd::Zero(4, 2));
    EXPECT_LT((u.eps_hat - eps_u).cwiseAbs().maxCoeff(), 1e-5);
  }
  FieldEval ev;
  for (double s : {0.0, 1.0}) {
    p.evaluate(x, s, cond, true, ev);
    EXPECT_TRUE(ev.v.allFinite() && ev.x1_hat.allFinite() && ev.eps_hat.allFinite()) << s;
  }
}

TEST(DiffusionPolicy, DdimSamplerReproducesTheNativeLoop) {
  // Through the common frame the DDIM sampler queries the network exactly at its integer levels.
  auto net = make_net(3, 2, 7);
  DiffusionSchedule sch(50, "squaredcos_cap_v2");
  DiffusionPolicy p(net, sch);
  const RowMatrixXd x0 = standard_normal(6, 3, 8), cond = standard_normal(6, 2, 9);
  const auto r = sample_ddim(p, sch, x0, cond, 10, 0.0);
  RowMatrixXd x = x0;
  const auto ts = vp_timesteps(50, 10, TimestepSpacing::Trailing);
  for (std::size_t i = 0; i < ts.size(); ++i) {
    const int k = ts[i], kp = i + 1 < ts.size() ? ts[i + 1] : -1;
    x = ddim_step(sch, x, forward(*net, x, k, cond), k, kp, 0.0, RowMatrixXd());
  }
  EXPECT_LT((r.samples - x).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(ComposedPolicies, BatchOneEvaluationDoesNotAllocate) {
  auto left = std::make_shared<FlowPolicy>(make_net(10, 6, 1, 64));
  auto right = std::make_shared<DiffusionPolicy>(make_net(10, 5, 2, 64), DiffusionSchedule(100));
  auto prior = std::make_shared<FlowPolicy>(make_net(20, 0, 3, 64));
  compose::ComposedField c(left, right, prior, 1.0, 0.7);
  const RowMatrixXd x = standard_normal(1, 20, 1), cond = standard_normal(1, 11, 2);
  FieldEval out;
  c.evaluate(x, 0.1, cond, true, out);  // sizes the scratch
  c.evaluate(x, 0.7, cond, true, out);
  const long before = g_allocations.load();
  for (double s : {0.0, 0.2, 0.4, 0.6, 0.8}) c.evaluate(x, s, cond, true, out);
  EXPECT_EQ(g_allocations.load() - before, 0);
  // Same values as the batched path.
  const RowMatrixXd x3 = x.replicate(3, 1), c3 = cond.replicate(3, 1);
  FieldEval out3;
  c.evaluate(x3, 0.8, c3, true, out3);
  EXPECT_LT((out3.v.row(2) - out.v.row(0)).cwiseAbs().maxCoeff(), 1e-5);
  // Whole batch-1 sampler run: only the result and trajectory-free scratch allocate (bounded, not per step).
  const long b0 = g_allocations.load();
  sample_flow(c, x, cond, 5);
  const long a5 = g_allocations.load() - b0;
  const long b1 = g_allocations.load();
  sample_flow(c, x, cond, 50);
  EXPECT_EQ(g_allocations.load() - b1, a5);
}
