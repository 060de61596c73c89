// Schedules, common-frame mapping, step kernels, analytic fields and samplers (ea::denoise).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>

#include "denoise/analytic.hpp"
#include "denoise/sampler.hpp"
#include "denoise/schedule.hpp"
#include "denoise/steps.hpp"

using namespace ea;
using namespace ea::denoise;

namespace {
RowMatrixXd cov2(double a, double b, double c) {
  RowMatrixXd m(2, 2);
  m << a, c, c, b;
  return m;
}
Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd out(v.size());
  int i = 0;
  for (double x : v) out[i++] = x;
  return out;
}
Eigen::VectorXd sample_mean(const RowMatrixXd& x) { return x.colwise().mean().transpose(); }
Eigen::MatrixXd sample_cov(const RowMatrixXd& x) {
  const RowMatrixXd c = x.rowwise() - x.colwise().mean();
  return (c.transpose() * c) / double(x.rows() - 1);
}
}  // namespace

TEST(Schedule, LinearBetasAndCumulativeProducts) {
  DiffusionSchedule sch(1000);
  ASSERT_EQ(sch.num_train_steps(), 1000);
  EXPECT_DOUBLE_EQ(sch.betas().front(), 1e-4);
  EXPECT_NEAR(sch.betas().back(), 0.02, 1e-15);
  EXPECT_NEAR(sch.betas()[500], 1e-4 + (0.02 - 1e-4) * 500.0 / 999.0, 1e-15);
  double prod = 1.0;
  for (int k = 0; k < 1000; ++k) {
    prod *= 1.0 - sch.betas()[k];
    EXPECT_NEAR(sch.alpha_bars()[k], prod, 1e-15);
    EXPECT_DOUBLE_EQ(sch.alphas()[k], 1.0 - sch.betas()[k]);
  }
  EXPECT_DOUBLE_EQ(sch.alpha_bar(-1), 1.0);
}

TEST(Schedule, SquaredCosCapV2MatchesImprovedDdpm) {
  DiffusionSchedule sch(100, "squaredcos_cap_v2");
  auto f = [](double t) { return std::pow(std::cos((t + 0.008) / 1.008 * M_PI / 2), 2); };
  for (int k = 0; k < 100; ++k) {
    EXPECT_NEAR(sch.betas()[k], std::min(1 - f((k + 1) / 100.0) / f(k / 100.0), 0.999), 1e-15);
  }
  EXPECT_DOUBLE_EQ(sch.betas().back(), 0.999);  // clipped
  for (int k = 1; k < 100; ++k) EXPECT_LT(sch.alpha_bars()[k], sch.alpha_bars()[k - 1]);
}

TEST(Schedule, BadArgumentsNameTheArgument) {
  auto msg = [](auto&& fn) {
    try {
      fn();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(msg([] { DiffusionSchedule(1); }).rfind("num_train_steps:", 0), 0u);
  EXPECT_EQ(msg([] { DiffusionSchedule(10, "cosine"); }).rfind("beta_schedule:", 0), 0u);
  EXPECT_EQ(msg([] { DiffusionSchedule(10, "linear", -1.0); }).rfind("beta_start:", 0), 0u);
  EXPECT_EQ(msg([] { DiffusionSchedule(10, "linear", 0.1, 0.01); }).rfind("beta_end:", 0), 0u);
  DiffusionSchedule sch(10);
  EXPECT_EQ(msg([&] { sch.alpha_bar(10); }).rfind("k:", 0), 0u);
  EXPECT_EQ(msg([&] { sch.level_for_time(1.5); }).rfind("s:", 0), 0u);
  EXPECT_EQ(msg([&] { sch.level_for_time(std::nan("")); }).rfind("s:", 0), 0u);
}

TEST(Schedule, CommonFrameLevelMatchesSnrAndRoundTrips) {
  for (const char* name : {"linear", "squaredcos_cap_v2"}) {
    DiffusionSchedule sch(1000, name);
    for (int k = 0; k < 1000; k += 37) {
      const double s = sch.time_for_level(k);
      const double ab = sch.alpha_bars()[k];
      EXPECT_NEAR(s / (1 - s), std::sqrt(ab / (1 - ab)), 1e-9 * s / (1 - s)) << name << " k=" << k;
      const LevelQuery q = sch.level_for_time(s);
      EXPECT_FALSE(q.clamped);
      EXPECT_NEAR(q.level, k, 1e-7) << name;
      EXPECT_NEAR(q.alpha_bar, ab, 1e-12);
    }
    // Continuous level between integers: log-SNR interpolates linearly, SNR matches s exactly.
    const double level = 412.25;
    const double s = sch.time_for_level(level);
    const LevelQuery q = sch.level_for_time(s);
    EXPECT_NEAR(q.level, level, 1e-7);
    EXPECT_NEAR(std::sqrt(q.alpha_bar / (1 - q.alpha_bar)), s / (1 - s), 1e-9 * s / (1 - s));
    const double lam = 0.75 * sch.log_snr()[412] + 0.25 * sch.log_snr()[413];
    EXPECT_NEAR(std::log(q.alpha_bar / (1 - q.alpha_bar)), lam, 1e-9);
    EXPECT_NEAR(sch.alpha_bar_at(level), q.alpha_bar, 1e-14);
  }
}

TEST(Schedule, TimesOutsideTheSnrRangeClampToEndLevels) {
  DiffusionSchedule sch(1000);
  const double s_min = sch.time_for_level(999), s_max = sch.time_for_level(0);
  EXPECT_GT(s_min, 0.0);
  EXPECT_LT(s_max, 1.0);
  for (double s : {0.0, 0.5 * s_min}) {
    const LevelQuery q = sch.level_for_time(s);
    EXPECT_TRUE(q.clamped);
    EXPECT_EQ(q.level, 999.0);
    EXPECT_EQ(q.alpha_bar, sch.alpha_bars()[999]);
  }
  for (double s : {1.0, 0.5 * (1 + s_max)}) {
    const LevelQuery q = sch.level_for_time(s);
    EXPECT_TRUE(q.clamped);
    EXPECT_EQ(q.level, 0.0);
    EXPECT_EQ(q.alpha_bar, sch.alpha_bars()[0]);
  }
}

TEST(Steps, DdimAndDdpmKernels) {
  DiffusionSchedule sch(50);
  const RowMatrixXd x = standard_normal(3, 4, 1), eps = standard_normal(3, 4, 2), z = standard_normal(3, 4, 3);
  const int k = 30, kp = 20;
  const double ab = sch.alpha_bars()[k], abp = sch.alpha_bars()[kp], eta = 0.7;
  const double sigma = eta * std::sqrt((1 - abp) / (1 - ab) * (1 - ab / abp));
  const RowMatrixXd x0 = (x - std::sqrt(1 - ab) * eps) / std::sqrt(ab);
  const RowMatrixXd ref = std::sqrt(abp) * x0 + std::sqrt(1 - abp - sigma * sigma) * eps + sigma * z;
  EXPECT_LT((ddim_step(sch, x, eps, k, kp, eta, z) - ref).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((ddim_step(sch, x, eps, k, -1, 0.0, RowMatrixXd()) - x0).cwiseAbs().maxCoeff(), 1e-12);
  // DDPM, Ho et al. eq. 11 form for consecutive levels (equals the posterior mean).
  const double beta = sch.betas()[k], alpha = 1 - beta;
  const double var = (1 - sch.alpha_bars()[k - 1]) / (1 - ab) * beta;
  const RowMatrixXd ho = (x - beta / std::sqrt(1 - ab) * eps) / std::sqrt(alpha) + std::sqrt(var) * z;
  EXPECT_LT((ddpm_step(sch, x, eps, k, z) - ho).cwiseAbs().maxCoeff(), 1e-12);
  // No noise at k = 0 (empty noise accepted), and noise is required where the step adds some.
  EXPECT_NO_THROW(ddpm_step(sch, x, eps, 0, RowMatrixXd()));
  EXPECT_THROW(ddpm_step(sch, x, eps, 5, RowMatrixXd()), std::invalid_argument);
  EXPECT_THROW(ddim_step(sch, x, eps, 5, 5, 0.0, z), std::invalid_argument);
  EXPECT_THROW(ddim_step(sch, x, eps, 5, 3, -0.1, z), std::invalid_argument);
}

TEST(AnalyticFields, GaussianFieldIsTheExactFlowMatchingField) {
  // Check against the closed form in a different parameterisation: v = m + (s Sigma - (1-s) I) S^{-1}(x - s m).
  const Eigen::VectorXd m = vec({0.5, -1.0});
  const RowMatrixXd cov = cov2(0.4, 0.9, 0.3);
  GaussianField g(m, cov);
  const RowMatrixXd x = standard_normal(5, 2, 7);
  FieldEval ev;
  for (double s : {0.0, 0.2, 0.7, 1.0}) {
    g.evaluate(x, s, RowMatrixXd(), false, ev);
    const Eigen::MatrixXd S = s * s * Eigen::MatrixXd(cov) + (1 - s) * (1 - s) * Eigen::MatrixXd::Identity(2, 2);
    const Eigen::MatrixXd A = (s * Eigen::MatrixXd(cov) - (1 - s) * Eigen::MatrixXd::Identity(2, 2)) * S.inverse();
    for (int b = 0; b < 5; ++b) {
      const Eigen::VectorXd v = m + A * (x.row(b).transpose() - s * m);
      EXPECT_LT((ev.v.row(b).transpose() - v).norm(), 1e-12);
    }
    EXPECT_LT((ev.x1_hat - (x + (1 - s) * ev.v)).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((ev.eps_hat - (x - s * ev.v)).cwiseAbs().maxCoeff(), 1e-12);
  }
  EXPECT_THROW(GaussianField(m, cov2(1, -1, 0)), std::invalid_argument);
  EXPECT_THROW(g.evaluate(standard_normal(2, 3, 0), 0.5, RowMatrixXd(), false, ev), std::invalid_argument);
}

TEST(AnalyticFields, EpsilonFieldInCommonFrameEqualsFlowField) {
  const Eigen::VectorXd m = vec({0.3, 0.8});
  const RowMatrixXd cov = cov2(0.5, 0.2, -0.1);
  GaussianField flow(m, cov);
  for (const char* name : {"linear", "squaredcos_cap_v2"}) {
    DiffusionSchedule sch(1000, name);
    GaussianEpsilonField diff(m, cov, sch);
    const RowMatrixXd x = standard_normal(6, 2, 3);
    FieldEval a, b;
    for (double s : {0.02, 0.3, 0.5, 0.8, 0.98}) {
      flow.evaluate(x, s, RowMatrixXd(), true, a);
      diff.evaluate(x, s, RowMatrixXd(), true, b);
      EXPECT_LT((a.v - b.v).cwiseAbs().maxCoeff(), 1e-8) << name << " s=" << s;
      EXPECT_LT((a.eps_hat - b.eps_hat).cwiseAbs().maxCoeff(), 1e-8);
      EXPECT_LT((a.x1_hat - b.x1_hat).cwiseAbs().maxCoeff(), 1e-8);
    }
    // Ends of the FM interval clamp to the end levels: finite and FM-consistent, with the model
    // queried at level K-1 on x_s sqrt(1-ab) (s = 0) resp. at level 0 on x_s sqrt(ab) (s = 1).
    const Eigen::MatrixXd eye = Eigen::MatrixXd::Identity(2, 2);
    auto exact_eps = [&](const RowMatrixXd& xk, double ab) {
      const Eigen::MatrixXd P = (ab * Eigen::MatrixXd(cov) + (1 - ab) * eye).inverse();
      return RowMatrixXd(std::sqrt(1 - ab) * (xk.rowwise() - std::sqrt(ab) * m.transpose()) * P);
    };
    for (double s : {0.0, 1.0}) {
      diff.evaluate(x, s, RowMatrixXd(), true, b);
      ASSERT_TRUE(b.v.allFinite() && b.x1_hat.allFinite() && b.eps_hat.allFinite());
      EXPECT_LT((b.x1_hat - (x + (1 - s) * b.v)).cwiseAbs().maxCoeff(), 1e-12);
      EXPECT_LT((b.eps_hat - (x - s * b.v)).cwiseAbs().maxCoeff(), 1e-12);
    }
    const double ab_end = sch.alpha_bars().back(), ab0 = sch.alpha_bars().front();
    diff.evaluate(x, 0.0, RowMatrixXd(), true, b);
    const RowMatrixXd xk_end = x * std::sqrt(1 - ab_end);
    const RowMatrixXd x1_end = (xk_end - std::sqrt(1 - ab_end) * exact_eps(xk_end, ab_end)) / std::sqrt(ab_end);
    EXPECT_LT((b.x1_hat - x1_end).cwiseAbs().maxCoeff(), 1e-9) << name;
    EXPECT_LT((b.eps_hat - x).cwiseAbs().maxCoeff(), 1e-12) << name;
    diff.evaluate(x, 1.0, RowMatrixXd(), true, b);
    EXPECT_LT((b.v - (x - exact_eps(x * std::sqrt(ab0), ab0))).cwiseAbs().maxCoeff(), 1e-12) << name;
    EXPECT_LT((b.x1_hat - x).cwiseAbs().maxCoeff(), 1e-15) << name;
  }
}

TEST(AnalyticFields, MixtureWithOneComponentEqualsGaussian) {
  const Eigen::VectorXd m = vec({0.3, -0.8});
  const RowMatrixXd cov = cov2(0.5, 0.2, 0.05);
  GaussianField g(m, cov);
  GaussianMixtureField mix(vec({2.0}), m.transpose(), {cov});
  const RowMatrixXd x = standard_normal(4, 2, 5);
  FieldEval a, b;
  for (double s : {0.0, 0.4, 1.0}) {
    g.evaluate(x, s, RowMatrixXd(), false, a);
    mix.evaluate(x, s, RowMatrixXd(), false, b);
    EXPECT_LT((a.v - b.v).cwiseAbs().maxCoeff(), 1e-10);
  }
}

TEST(Samplers, TimestepSpacingMatchesDiffusers) {
  EXPECT_EQ(vp_timesteps(1000, 10, TimestepSpacing::Trailing),
            (std::vector<int>{999, 899, 799, 699, 599, 499, 399, 299, 199, 99}));
  EXPECT_EQ(vp_timesteps(1000, 10, TimestepSpacing::Leading),
            (std::vector<int>{900, 800, 700, 600, 500, 400, 300, 200, 100, 0}));
  EXPECT_EQ(vp_timesteps(10, 3, TimestepSpacing::Trailing), (std::vector<int>{9, 6, 2}));
  EXPECT_EQ(vp_timesteps(10, 3, TimestepSpacing::Leading), (std::vector<int>{6, 3, 0}));
  EXPECT_THROW(vp_timesteps(10, 0, TimestepSpacing::Leading), std::invalid_argument);
  EXPECT_THROW(vp_timesteps(10, 11, TimestepSpacing::Leading), std::invalid_argument);
}

// Gaussian data with its exact field: sample mean/cov within 5 standard errors (N = 20000) plus a
// discretisation allowance (0.005 mean, 0.01 cov). The step counts keep the samplers' deterministic
// bias below it (propagating the affine Gaussian maps exactly: flow Euler 200 steps 0.007, DDIM 300
// steps 0.007 on the covariance, < 0.002 on the mean).
TEST(Samplers, RecoverGaussianMeanAndCovariance) {
  const Eigen::VectorXd m = vec({0.6, -0.4});
  const RowMatrixXd cov = cov2(0.3, 0.5, 0.2);
  auto flow = std::make_shared<GaussianField>(m, cov);
  DiffusionSchedule sch(1000);
  const int n = 20000;
  const RowMatrixXd x0 = standard_normal(n, 2, 11);
  const RowMatrixXd none;
  auto check = [&](const SampleResult& r, const char* what) {
    const Eigen::VectorXd mu = sample_mean(r.samples);
    const Eigen::MatrixXd c = sample_cov(r.samples);
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(mu[i], m[i], 5 * std::sqrt(cov(i, i) / n) + 0.005) << what;
      for (int j = 0; j < 2; ++j) {
        const double se = std::sqrt((cov(i, i) * cov(j, j) + cov(i, j) * cov(i, j)) / n);
        EXPECT_NEAR(c(i, j), cov(i, j), 5 * se + 0.01) << what << " cov " << i << j;
      }
    }
  };
  const SampleResult rf = sample_flow(*flow, x0, none, 200, false);
  EXPECT_EQ(rf.stats.steps, 200);
  EXPECT_EQ(rf.stats.field_evaluations, 200);
  EXPECT_GT(rf.stats.wall_time_us, 0.0);
  check(rf, "flow euler 200");
  check(sample_ddim(*flow, sch, x0, none, 300, 0.0, TimestepSpacing::Trailing, 0, false), "ddim 300 (flow field)");
  GaussianEpsilonField eps_field(m, cov, sch);
  check(sample_ddim(eps_field, sch, x0, none, 300, 0.0, TimestepSpacing::Trailing, 0, false), "ddim 300 (eps field)");
  check(sample_flow(eps_field, x0, none, 200, false), "flow euler 200 (eps field)");
  check(sample_ddpm(eps_field, sch, x0, none, 0, TimestepSpacing::Trailing, 4, false, false), "ddpm 1000");
}

TEST(Samplers, MidpointRecoversGaussianWithFewSteps) {
  // On an exact Gaussian field the midpoint rule's deterministic bias at 20 steps is below
  // Euler's at 200; 2 evaluations per step; it never evaluates at s = 1.
  const Eigen::VectorXd m = vec({0.6, -0.4});
  const RowMatrixXd cov = cov2(0.3, 0.5, 0.2);
  GaussianField flow(m, cov);
  const RowMatrixXd x0 = standard_normal(4000, 2, 5), none;
  const SampleResult ref = sample_flow(flow, x0, none, 4000, false);
  const SampleResult mid = sample_flow_midpoint(flow, x0, none, 20, false, true);
  const SampleResult eul = sample_flow(flow, x0, none, 200, false);
  EXPECT_EQ(mid.stats.steps, 20);
  EXPECT_EQ(mid.stats.field_evaluations, 40);
  EXPECT_LT((mid.samples - ref.samples).cwiseAbs().maxCoeff(), (eul.samples - ref.samples).cwiseAbs().maxCoeff());
  ASSERT_EQ(mid.trajectory.size(), 21u);
  EXPECT_EQ(mid.trajectory.back(), mid.samples);
  EXPECT_THROW(sample_flow_midpoint(flow, x0, none, 0, false), std::invalid_argument);
}

TEST(Samplers, DeterministicAndTrajectory) {
  const Eigen::VectorXd m = vec({0.1, 0.2});
  GaussianEpsilonField f(m, cov2(0.2, 0.3, 0.0), DiffusionSchedule(100));
  const RowMatrixXd x0 = standard_normal(8, 2, 3), none;
  const auto a = sample_ddim(f, f.schedule(), x0, none, 10, 1.0, TimestepSpacing::Trailing, 9, false, true);
  const auto b = sample_ddim(f, f.schedule(), x0, none, 10, 1.0, TimestepSpacing::Trailing, 9, false, true);
  const auto c = sample_ddim(f, f.schedule(), x0, none, 10, 1.0, TimestepSpacing::Trailing, 10, false, true);
  EXPECT_EQ(a.samples, b.samples);
  EXPECT_GT((a.samples - c.samples).cwiseAbs().maxCoeff(), 1e-6);
  ASSERT_EQ(a.trajectory.size(), 11u);
  ASSERT_EQ(a.trajectory_times.size(), 11u);
  EXPECT_EQ(a.trajectory.back(), a.samples);
  EXPECT_NEAR(a.trajectory_times.front(), f.schedule().time_for_level(99), 1e-15);
  for (std::size_t i = 1; i < a.trajectory_times.size(); ++i) EXPECT_GT(a.trajectory_times[i], a.trajectory_times[i - 1]);
  const auto fl = sample_flow(f, x0, none, 4, false, true);
  ASSERT_EQ(fl.trajectory.size(), 5u);
  EXPECT_EQ(fl.trajectory.front(), x0);
  EXPECT_DOUBLE_EQ(fl.trajectory_times[2], 0.5);
  EXPECT_THROW(sample_flow(f, x0, none, 0, false), std::invalid_argument);
  EXPECT_THROW(sample_flow(f, standard_normal(8, 3, 0), none, 4, false), std::invalid_argument);
  EXPECT_THROW(sample_ddpm(f, f.schedule(), x0, none, -1, TimestepSpacing::Trailing, 0, false, false),
               std::invalid_argument);
}
