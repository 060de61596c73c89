// ComposedField (docs/design.md §3): algebra, evaluation sharing, and sampling of the exact product.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "compose/composed_field.hpp"
#include "denoise/analytic.hpp"
#include "denoise/policy.hpp"
#include "denoise/sampler.hpp"
#include "nn/network.hpp"

using namespace ea;
using namespace ea::denoise;
using ea::compose::ComposedField;

namespace {
/// Wraps a field, counts calls, and records the condition flags it saw.
class CountingField : public Field {
 public:
  explicit CountingField(FieldPtr inner, int cond_dim = 0) : inner_(std::move(inner)), cond_dim_(cond_dim) {}
  int dim() const override { return inner_->dim(); }
  int cond_dim() const override { return cond_dim_; }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, FieldEval& out) const override {
    check_evaluate_args(*this, x, s, cond, use_condition);
    ++(use_condition ? conditioned : unconditioned);
    if (use_condition && cond_dim_ > 0) last_cond = cond;
    inner_->evaluate(x, s, RowMatrixXd(), false, out);
  }
  mutable int conditioned = 0, unconditioned = 0;
  mutable RowMatrixXd last_cond;

 private:
  FieldPtr inner_;
  int cond_dim_;
};

/// A conditional arm: N(m_c, cov_c) when conditioned, N(m_u, cov_u) with the condition dropped.
class TwoGaussianArm : public Field {
 public:
  TwoGaussianArm(FieldPtr cond, FieldPtr uncond) : c_(std::move(cond)), u_(std::move(uncond)) {}
  int dim() const override { return c_->dim(); }
  int cond_dim() const override { return 1; }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, FieldEval& out) const override {
    check_evaluate_args(*this, x, s, cond, use_condition);
    (use_condition ? c_ : u_)->evaluate(x, s, RowMatrixXd(), false, out);
  }

 private:
  FieldPtr c_, u_;
};

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd out(v.size());
  int i = 0;
  for (double x : v) out[i++] = x;
  return out;
}
RowMatrixXd diag2(double a, double b) {
  RowMatrixXd m = RowMatrixXd::Zero(2, 2);
  m(0, 0) = a;
  m(1, 1) = b;
  return m;
}
Eigen::VectorXd sample_mean(const RowMatrixXd& x) { return x.colwise().mean().transpose(); }
Eigen::MatrixXd sample_cov(const RowMatrixXd& x) {
  const RowMatrixXd c = x.rowwise() - x.colwise().mean();
  return (c.transpose() * c) / double(x.rows() - 1);
}
void expect_gaussian(const RowMatrixXd& x, const Eigen::VectorXd& m, const Eigen::MatrixXd& cov, const std::string& what) {
  const double n = x.rows();
  const Eigen::VectorXd mu = sample_mean(x);
  const Eigen::MatrixXd c = sample_cov(x);
  for (int i = 0; i < m.size(); ++i) {
    EXPECT_NEAR(mu[i], m[i], 5 * std::sqrt(cov(i, i) / n) + 0.005) << what << " mean " << i;
    for (int j = 0; j < m.size(); ++j) {
      const double se = std::sqrt((cov(i, i) * cov(j, j) + cov(i, j) * cov(i, j)) / n);
      EXPECT_NEAR(c(i, j), cov(i, j), 5 * se + 0.01) << what << " cov " << i << j;
    }
  }
}
}  // namespace

TEST(ComposedField, AlgebraAndEvaluationSharing) {
  auto gl = std::make_shared<GaussianField>(vec({0.2, -0.1}), diag2(0.3, 0.4));
  auto gr = std::make_shared<GaussianField>(vec({-0.5, 0.6, 0.1}), RowMatrixXd(RowMatrixXd::Identity(3, 3) * 0.5));
  auto gp = std::make_shared<GaussianField>(Eigen::VectorXd::Zero(5), RowMatrixXd(RowMatrixXd::Identity(5, 5)));
  auto left = std::make_shared<CountingField>(gl, 2);
  auto right = std::make_shared<CountingField>(gr, 1);
  auto prior = std::make_shared<CountingField>(gp, 0);
  const RowMatrixXd x = standard_normal(4, 5, 1);
  RowMatrixXd cond = standard_normal(4, 3, 2);

  ComposedField c(left, right, prior, 0.5, 2.0);
  EXPECT_EQ(c.dim(), 5);
  EXPECT_EQ(c.cond_dim(), 3);
  FieldEval out, p;
  c.evaluate(x, 0.3, cond, true, out);
  EXPECT_EQ(left->conditioned, 1);
  EXPECT_EQ(left->unconditioned, 1);
  EXPECT_EQ(prior->unconditioned, 1);
  EXPECT_EQ(prior->conditioned, 0);
  EXPECT_EQ(left->last_cond, cond.leftCols(2));   // [c_L, c_R] split
  EXPECT_EQ(right->last_cond, cond.rightCols(1));
  // Counting arms ignore the condition, so the differences vanish and the result is the prior.
  gp->evaluate(x, 0.3, RowMatrixXd(), false, p);
  EXPECT_LT((out.v - p.v).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LT((out.x1_hat - (x + 0.7 * out.v)).cwiseAbs().maxCoeff(), 1e-14);

  // Default prior, unit weights: [v_L(c_L); v_R(c_R)] with no unconditional evaluation.
  ComposedField d(left, right);
  left->conditioned = left->unconditioned = 0;
  d.evaluate(x, 0.6, cond, true, out);
  EXPECT_EQ(left->conditioned, 1);
  EXPECT_EQ(left->unconditioned, 0);
  FieldEval el, er;
  gl->evaluate(x.leftCols(2), 0.6, RowMatrixXd(), false, el);
  gr->evaluate(x.rightCols(3), 0.6, RowMatrixXd(), false, er);
  EXPECT_LT((out.v.leftCols(2) - el.v).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LT((out.v.rightCols(3) - er.v).cwiseAbs().maxCoeff(), 1e-15);
  // Condition dropped: the prior alone.
  prior->unconditioned = 0;
  c.evaluate(x, 0.6, RowMatrixXd(), false, out);
  EXPECT_EQ(prior->unconditioned, 1);
  gp->evaluate(x, 0.6, RowMatrixXd(), false, p);
  EXPECT_LT((out.v - p.v).cwiseAbs().maxCoeff(), 1e-15);

  EXPECT_THROW(ComposedField(left, right, gl), std::invalid_argument);  // prior dim 2 != 5
  EXPECT_THROW(ComposedField(nullptr, right), std::invalid_argument);
  EXPECT_THROW(c.evaluate(x, 0.5, standard_normal(4, 2, 0), true, out), std::invalid_argument);
  EXPECT_THROW(c.set_weights(std::nan(""), 1.0), std::invalid_argument);
}

TEST(ComposedField, WeightedDifferences) {
  auto lc = std::make_shared<GaussianField>(vec({1.0, 0.0}), diag2(0.2, 0.3));
  auto lu = std::make_shared<GaussianField>(vec({0.0, 0.5}), diag2(0.6, 0.3));
  auto rc = std::make_shared<GaussianField>(vec({-1.0, 0.3}), diag2(0.4, 0.1));
  auto ru = std::make_shared<GaussianField>(vec({0.2, 0.2}), diag2(0.4, 0.5));
  auto pr = std::make_shared<GaussianField>(vec({0.1, 0.1, 0.1, 0.1}), RowMatrixXd(RowMatrixXd::Identity(4, 4) * 0.7));
  auto left = std::make_shared<TwoGaussianArm>(lc, lu);
  auto right = std::make_shared<TwoGaussianArm>(rc, ru);
  const RowMatrixXd x = standard_normal(3, 4, 5), cond = RowMatrixXd::Zero(3, 2);
  FieldEval out, a, b, p;
  for (const bool with_prior : {false, true}) {
    ComposedField c(left, right, with_prior ? FieldPtr(pr) : nullptr, 1.7, -0.4);
    c.evaluate(x, 0.45, cond, true, out);
    RowMatrixXd expected(3, 4);
    lc->evaluate(x.leftCols(2), 0.45, cond, false, a);
    lu->evaluate(x.leftCols(2), 0.45, cond, false, b);
    expected.leftCols(2) = 1.7 * (a.v - b.v) + (with_prior ? RowMatrixXd::Zero(3, 2) : b.v);
    rc->evaluate(x.rightCols(2), 0.45, cond, false, a);
    ru->evaluate(x.rightCols(2), 0.45, cond, false, b);
    expected.rightCols(2) = -0.4 * (a.v - b.v) + (with_prior ? RowMatrixXd::Zero(3, 2) : b.v);
    if (with_prior) {
      pr->evaluate(x, 0.45, cond, false, p);
      expected += p.v;
    }
    EXPECT_LT((out.v - expected).cwiseAbs().maxCoeff(), 1e-14) << with_prior;
  }
}

// Exact product. Prior N(m_bi, S_bi) couples the arms' second coordinates; each arm's conditional
// and unconditional share the covariance S_i = diag(lam, a_i) and differ in the mean along the
// first coordinate (delta_i = m_ic - m_iu = (d_i, 0)). The prior's first coordinates are
// independent with variance lam. Then delta = [w_L delta_L; w_R delta_R] is an eigenvector, with
// eigenvalue lam, of S_bi and of blockdiag(S_L, S_R), so for every s
//   (s^2 S_bi + (1-s)^2 I)^{-1} delta = blockdiag(s^2 S_i + (1-s)^2 I)^{-1} delta,
// and the composed velocity (v = x/s + (1-s)/s * score of the time-s marginal, affine in the score)
// is exactly the field of N(m_bi + delta, S_bi) = p_bi * prod_i (p_ic/p_iu)^{w_i} (normalised).
TEST(ComposedField, SamplesTheExactProductFlowDdimAndMixed) {
  const double lam = 0.3;
  RowMatrixXd s_bi = RowMatrixXd::Zero(4, 4);  // order [L1, L2, R1, R2]
  s_bi(0, 0) = lam;
  s_bi(2, 2) = lam;
  s_bi(1, 1) = 0.5;
  s_bi(3, 3) = 0.6;
  s_bi(1, 3) = s_bi(3, 1) = 0.35;
  const Eigen::VectorXd m_bi = vec({0.2, 0.1, -0.1, 0.3});
  const RowMatrixXd s_l = diag2(lam, 0.4), s_r = diag2(lam, 0.7);
  const Eigen::VectorXd m_lu = vec({0.1, -0.2}), m_lc = vec({0.9, -0.2});
  const Eigen::VectorXd m_ru = vec({-0.3, 0.5}), m_rc = vec({-1.0, 0.5});
  const double w_l = 1.5, w_r = 0.5;
  Eigen::VectorXd target_mean = m_bi;
  target_mean.head(2) += w_l * (m_lc - m_lu);
  target_mean.tail(2) += w_r * (m_rc - m_ru);

  DiffusionSchedule sch(1000, "squaredcos_cap_v2");
  auto flow_arm = [](const Eigen::VectorXd& mc, const Eigen::VectorXd& mu, const RowMatrixXd& cov) {
    return std::make_shared<TwoGaussianArm>(std::make_shared<GaussianField>(mc, cov),
                                            std::make_shared<GaussianField>(mu, cov));
  };
  auto diffusion_arm = [&](const Eigen::VectorXd& mc, const Eigen::VectorXd& mu, const RowMatrixXd& cov) {
    return std::make_shared<TwoGaussianArm>(std::make_shared<GaussianEpsilonField>(mc, cov, sch),
                                            std::make_shared<GaussianEpsilonField>(mu, cov, sch));
  };
  auto prior = std::make_shared<GaussianField>(m_bi, s_bi);
  ComposedField flow_pair(flow_arm(m_lc, m_lu, s_l), flow_arm(m_rc, m_ru, s_r), prior, w_l, w_r);
  ComposedField mixed_pair(flow_arm(m_lc, m_lu, s_l), diffusion_arm(m_rc, m_ru, s_r), prior, w_l, w_r);

  const int n = 20000;
  const RowMatrixXd x0 = standard_normal(n, 4, 21), cond = RowMatrixXd::Zero(n, 2);
  expect_gaussian(sample_flow(flow_pair, x0, cond, 200).samples, target_mean, s_bi, "flow");
  expect_gaussian(sample_ddim(flow_pair, sch, x0, cond, 300).samples, target_mean, s_bi, "ddim");
  expect_gaussian(sample_flow(mixed_pair, x0, cond, 200).samples, target_mean, s_bi, "mixed flow");
  expect_gaussian(sample_ddim(mixed_pair, sch, x0, cond, 300).samples, target_mean, s_bi, "mixed ddim");
  // Without the prior (default prior), the same arms give the independent conditionals.
  ComposedField independent(flow_arm(m_lc, m_lu, s_l), diffusion_arm(m_rc, m_ru, s_r));
  Eigen::MatrixXd s_ind = Eigen::MatrixXd::Zero(4, 4);
  s_ind.topLeftCorner(2, 2) = s_l;
  s_ind.bottomRightCorner(2, 2) = s_r;
  Eigen::VectorXd m_ind(4);
  m_ind << m_lc, m_rc;
  expect_gaussian(sample_flow(independent, x0, cond, 200).samples, m_ind, s_ind, "default prior");
}

namespace {
std::shared_ptr<nn::Network> small_net(int dim, int cond_dim, std::uint64_t seed) {
  nn::DenoiserOptions o;
  o.input_dim = dim;
  o.cond_dim = cond_dim;
  o.hidden = 48;
  o.depth = 3;
  o.time_embed_dim = 8;
  const auto spec = nn::denoiser_spec(o);
  return std::make_shared<nn::Network>(spec, nn::init_weights(spec, seed));
}

/// Shared by a left and a right RendezvousField: the left one blocks (up to 10 s) until the right
/// one has started, which proves they ran concurrently on two threads.
struct Rendezvous {
  std::mutex mutex;
  std::condition_variable cv;
  bool right_started = false;
  std::thread::id left_thread, right_thread;
};

class RendezvousField : public Field {
 public:
  RendezvousField(FieldPtr inner, std::shared_ptr<Rendezvous> meet, bool is_right, bool throws)
      : inner_(std::move(inner)), meet_(std::move(meet)), is_right_(is_right), throws_(throws) {}
  int dim() const override { return inner_->dim(); }
  int cond_dim() const override { return inner_->cond_dim(); }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, FieldEval& out) const override {
    {
      std::unique_lock<std::mutex> lock(meet_->mutex);
      if (is_right_) {
        meet_->right_thread = std::this_thread::get_id();
        meet_->right_started = true;
        meet_->cv.notify_all();
      } else {
        meet_->left_thread = std::this_thread::get_id();
        meet_->cv.wait_for(lock, std::chrono::seconds(10), [&] { return meet_->right_started; });
      }
    }
    if (throws_) throw std::runtime_error(is_right_ ? "right arm failed" : "left arm failed");
    inner_->evaluate(x, s, cond, use_condition, out);
  }

 private:
  FieldPtr inner_;
  std::shared_ptr<Rendezvous> meet_;
  bool is_right_, throws_;
};
}  // namespace

TEST(ComposedField, PriorIntervalSwitchesToTheArmsAboveIt) {
  // prior_until = 0.5: the prior composition for s <= 0.5, the independent arms above (bit for
  // bit, sequential and parallel, staged FlowPolicy prior included); 1.0 (default) is always the prior.
  auto left = std::make_shared<FlowPolicy>(small_net(10, 6, 1));
  auto right = std::make_shared<FlowPolicy>(small_net(10, 5, 2));
  auto prior = std::make_shared<FlowPolicy>(small_net(20, 0, 3));
  const RowMatrixXd x = standard_normal(3, 20, 5), cond = standard_normal(3, 11, 6);
  for (bool parallel : {false, true}) {
    ComposedField with(left, right, prior, 1.0, 1.0, parallel), without(left, right, nullptr, 1.0, 1.0, parallel);
    ComposedField interval(left, right, prior, 1.0, 1.0, parallel);
    EXPECT_EQ(interval.prior_until(), 1.0);
    interval.set_prior_until(0.5);
    EXPECT_EQ(interval.prior_until(), 0.5);
    for (double s : {0.0, 0.3, 0.5, 0.51, 0.9}) {
      FieldEval a, b;
      interval.evaluate(x, s, cond, true, a);
      (s <= 0.5 ? with : without).evaluate(x, s, cond, true, b);
      EXPECT_EQ(a.v, b.v) << "s " << s << " parallel " << parallel;
      EXPECT_EQ(a.x1_hat, b.x1_hat) << "s " << s;
      interval.evaluate(x, s, cond, false, a);
      (s <= 0.5 ? with : without).evaluate(x, s, cond, false, b);
      EXPECT_EQ(a.v, b.v) << "unconditional, s " << s;
    }
    // Sampling: 4 Euler steps at s = 0, .25, .5, .75 use the prior in the first three only.
    ComposedField zero(left, right, prior, 1.0, 1.0, parallel);
    zero.set_prior_until(0.0);
    FieldEval e0, ew;
    zero.evaluate(x, 0.0, cond, true, e0);
    with.evaluate(x, 0.0, cond, true, ew);
    EXPECT_EQ(e0.v, ew.v);
    EXPECT_NE(sample_flow(interval, x, cond, 4).samples, sample_flow(with, x, cond, 4).samples);
  }
  ComposedField c(left, right, prior);
  for (double bad : {-0.1, 1.5, std::nan("")}) {
    try {
      c.set_prior_until(bad);
      ADD_FAILURE() << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind("prior_until:", 0), 0u) << e.what();
    }
  }
}

TEST(ComposedFieldParallel, BitIdenticalToSequential) {
  auto left = std::make_shared<FlowPolicy>(small_net(10, 6, 1));
  auto right = std::make_shared<DiffusionPolicy>(small_net(10, 5, 2), DiffusionSchedule(100));
  auto prior = std::make_shared<FlowPolicy>(small_net(20, 0, 3));
  for (bool with_prior : {true, false}) {
    for (double w_right : {1.0, 0.7}) {
      for (Eigen::Index B : {1, 3, 40}) {
        ComposedField seq(left, right, with_prior ? FieldPtr(prior) : nullptr, 1.0, w_right, false);
        ComposedField par(left, right, with_prior ? FieldPtr(prior) : nullptr, 1.0, w_right, true);
        EXPECT_FALSE(seq.parallel());
        EXPECT_TRUE(par.parallel());
        const RowMatrixXd x0 = standard_normal(B, 20, 7), cond = standard_normal(B, 11, 8);
        for (bool use_condition : {true, false}) {
          const RowMatrixXd a = sample_flow(seq, x0, cond, 6, use_condition).samples;
          const RowMatrixXd b = sample_flow(par, x0, cond, 6, use_condition).samples;
          EXPECT_EQ(a, b) << "prior " << with_prior << " w_right " << w_right << " B " << B << " cond "
                          << use_condition;
          FieldEval ea, eb;
          seq.evaluate(x0, 0.3, cond, use_condition, ea);
          par.evaluate(x0, 0.3, cond, use_condition, eb);
          EXPECT_EQ(ea.v, eb.v);
          EXPECT_EQ(ea.x1_hat, eb.x1_hat);
          EXPECT_EQ(ea.eps_hat, eb.eps_hat);
        }
        EXPECT_EQ(seq.helper_evaluations(), 0);
      }
    }
  }
}

TEST(ComposedFieldParallel, RightArmRunsConcurrentlyOnTheHelper) {
  auto meet = std::make_shared<Rendezvous>();
  auto g = std::make_shared<GaussianField>(vec({0.1, -0.2}), diag2(0.5, 0.8));
  auto left = std::make_shared<RendezvousField>(g, meet, false, false);
  auto right = std::make_shared<RendezvousField>(g, meet, true, false);
  ComposedField c(left, right, nullptr, 1.0, 1.0, true);
  const RowMatrixXd x = standard_normal(4, 4, 1);
  FieldEval out;
  const auto t0 = std::chrono::steady_clock::now();
  c.evaluate(x, 0.5, RowMatrixXd::Zero(4, 0), true, out);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));  // left did not time out
  EXPECT_TRUE(meet->right_started);
  EXPECT_EQ(meet->left_thread, std::this_thread::get_id());
  EXPECT_NE(meet->right_thread, std::this_thread::get_id());
  EXPECT_EQ(c.helper_evaluations(), 1);
  FieldEval ref;
  ComposedField(g, g, nullptr, 1.0, 1.0, false).evaluate(x, 0.5, RowMatrixXd::Zero(4, 0), true, ref);
  EXPECT_EQ(out.v, ref.v);
}

TEST(ComposedFieldParallel, HelperExceptionsReachTheCaller) {
  auto g = std::make_shared<GaussianField>(vec({0.1, -0.2}), diag2(0.5, 0.8));
  auto g4 = std::make_shared<GaussianField>(vec({0.1, -0.2, 0.3, 0.0}), RowMatrixXd::Identity(4, 4));
  const RowMatrixXd x = standard_normal(2, 4, 1), cond = RowMatrixXd::Zero(2, 0);
  FieldEval out;
  for (bool left_throws : {false, true}) {
    auto meet = std::make_shared<Rendezvous>();
    ComposedField c(std::make_shared<RendezvousField>(g, meet, false, left_throws),
                    std::make_shared<RendezvousField>(g, meet, true, true), g4, 1.0, 1.0, true);
    try {
      c.evaluate(x, 0.5, cond, true, out);
      ADD_FAILURE() << "expected an exception";
    } catch (const std::runtime_error& e) {
      // Both sides ran to completion; the caller's own exception wins when both threw.
      EXPECT_STREQ(e.what(), left_throws ? "left arm failed" : "right arm failed");
    }
    EXPECT_NE(meet->right_thread, std::this_thread::get_id());
    EXPECT_EQ(c.helper_evaluations(), 1);
  }
  // The helper survives an exception and keeps serving the next evaluations.
  auto meet = std::make_shared<Rendezvous>();
  auto flaky_right = std::make_shared<RendezvousField>(g, meet, true, true);
  ComposedField c(g, flaky_right, nullptr, 1.0, 1.0, true);
  EXPECT_THROW(c.evaluate(x, 0.5, cond, true, out), std::runtime_error);
  EXPECT_THROW(sample_flow(c, x, cond, 4), std::runtime_error);
  c.set_parallel(false);
  EXPECT_THROW(c.evaluate(x, 0.5, cond, true, out), std::runtime_error);
}

TEST(ComposedFieldParallel, SameObjectForBothArmsAndToggling) {
  auto arm = std::make_shared<FlowPolicy>(small_net(10, 6, 1));
  auto twin = std::make_shared<FlowPolicy>(arm->network_ptr());  // same weights, distinct object
  auto prior = std::make_shared<FlowPolicy>(small_net(20, 0, 3));
  const RowMatrixXd x0 = standard_normal(1, 20, 3), cond = standard_normal(1, 12, 4);
  ComposedField same(arm, arm, prior, 0.8, 1.3, true);
  ComposedField distinct(arm, twin, prior, 0.8, 1.3, true);
  ComposedField sequential(arm, twin, prior, 0.8, 1.3, false);
  const RowMatrixXd a = sample_flow(sequential, x0, cond, 5).samples;
  EXPECT_EQ(a, sample_flow(distinct, x0, cond, 5).samples);
  // Same object for both arms: runs sequentially (no helper), same values up to float32 rounding
  // (the twin's scratch buffers have other addresses, which may change the summation order).
  const RowMatrixXd b = sample_flow(same, x0, cond, 5).samples;
  EXPECT_EQ(same.helper_evaluations(), 0);
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-6);
  for (bool on : {false, true, false, true}) {
    distinct.set_parallel(on);
    EXPECT_EQ(distinct.parallel(), on);
    EXPECT_EQ(a, sample_flow(distinct, x0, cond, 5).samples);
  }
  EXPECT_EQ(ComposedField::default_parallel(), std::thread::hardware_concurrency() > 1);
}

TEST(ComposedFieldParallel, ConcurrentCallersShareOneField) {
  auto left = std::make_shared<FlowPolicy>(small_net(10, 6, 1));
  auto right = std::make_shared<FlowPolicy>(small_net(10, 6, 2));
  auto prior = std::make_shared<FlowPolicy>(small_net(20, 0, 3));
  ComposedField c(left, right, prior, 1.0, 1.0, true);
  const RowMatrixXd x0 = standard_normal(2, 20, 5), cond = standard_normal(2, 12, 6);
  const RowMatrixXd ref = sample_flow(ComposedField(left, right, prior, 1.0, 1.0, false), x0, cond, 5).samples;
  std::atomic<int> mismatches{0};
  std::vector<std::thread> callers;
  for (int t = 0; t < 3; ++t)
    callers.emplace_back([&] {
      for (int i = 0; i < 20; ++i)
        if (sample_flow(c, x0, cond, 5).samples != ref) ++mismatches;
    });
  for (auto& th : callers) th.join();
  EXPECT_EQ(mismatches.load(), 0);
}
