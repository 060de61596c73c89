// Position-only coordination terms: closed-form values, gradients vs central differences, finiteness.
#include <gtest/gtest.h>

#include <random>

#include "energy/coordination.hpp"

using ea::energy::CoordinationParams;
using ea::energy::position_terms;
using P = Eigen::Matrix<double, 2, 3>;
using H = std::array<P, 3>;

namespace {

Eigen::Matrix<double, 5, 1> values_of(const P& p, const H& h, const CoordinationParams& prm) {
  Eigen::Matrix<double, 5, 1> v;
  position_terms(p, h, prm, v, nullptr);
  return v;
}

/// Max relative error of the analytic gradient vs central differences over all 6 coordinates.
double gradient_error(const P& p, const H& h, const CoordinationParams& prm, double step) {
  Eigen::Matrix<double, 5, 1> v;
  Eigen::Matrix<double, 5, 6> g;
  position_terms(p, h, prm, v, &g);
  double worst = 0.0;
  for (int c = 0; c < 6; ++c) {
    P pp = p, pm = p;
    pp(c / 3, c % 3) += step;
    pm(c / 3, c % 3) -= step;
    const Eigen::Matrix<double, 5, 1> fd = (values_of(pp, h, prm) - values_of(pm, h, prm)) / (2 * step);
    for (int k = 0; k < 5; ++k)
      worst = std::max(worst, std::abs(fd[k] - g(k, c)) / (1.0 + std::abs(g(k, c))));
  }
  return worst;
}

P random_p(std::mt19937_64& rng, double scale) {
  std::normal_distribution<double> N(0.0, scale);
  P p;
  for (int i = 0; i < 6; ++i) p(i / 3, i % 3) = N(rng);
  return p;
}

}  // namespace

TEST(EnergyTerms, ClosedFormValues) {
  CoordinationParams prm;
  P p;
  p << 0.5, 0.3, 0.2, 0.5, -0.3, 0.2;
  H h;
  h[0] << 0.2, 0.3, 0.2, 0.2, -0.3, 0.2;
  h[1] << 0.3, 0.3, 0.2, 0.3, -0.3, 0.2;
  h[2] << 0.4, 0.3, 0.2, 0.4, -0.3, 0.2;  // both arms move +0.1 x per step: constant velocity
  const auto v = values_of(p, h, prm);
  EXPECT_NEAR(v[0], 2 * 0.01, 1e-12);
  EXPECT_NEAR(v[1], 0.0, 1e-12);
  EXPECT_NEAR(v[2], 0.0, 1e-12);
  EXPECT_NEAR(v[3], 0.0, 1e-12);  // identical velocities
  EXPECT_NEAR(v[4], 0.0, 1e-12);  // 0.6 m apart > d_ee
  // Opposite directions: direction term |u_L - u_R|² ≈ 4 (smooth norm: n = sqrt(0.01 + eps²)).
  P q = p;
  q(1, 0) = 0.3;
  const double n = std::sqrt(0.01 + prm.sync_eps * prm.sync_eps);
  EXPECT_NEAR(values_of(q, h, prm)[3], 4 * 0.01 / (n * n), 1e-12);
  // Arms 0.05 m apart: (0.15 - 0.05)².
  P c = p;
  c(1, 1) = 0.25;
  EXPECT_NEAR(values_of(c, h, prm)[4], 0.01, 1e-9);
}

TEST(EnergyTerms, GradientsMatchCentralDifferences) {
  std::mt19937_64 rng(1);
  CoordinationParams prm;
  for (int trial = 0; trial < 300; ++trial) {
    // Scales chosen so the ee hinge is active in a good share of trials.
    H h = {random_p(rng, 0.1), random_p(rng, 0.1), random_p(rng, 0.1)};
    P p = random_p(rng, 0.1);
    EXPECT_LT(gradient_error(p, h, prm, 1e-6), 1e-6) << "trial " << trial;
  }
}

TEST(EnergyTerms, SyncGradientAtAndNearZeroVelocity) {
  std::mt19937_64 rng(2);
  CoordinationParams prm;
  H h = {random_p(rng, 0.2), random_p(rng, 0.2), random_p(rng, 0.2)};
  for (double scale : {0.0, 1e-9, 1e-5, 1e-3, 1e-2}) {
    for (int trial = 0; trial < 20; ++trial) {
      const P p = h[2] + random_p(rng, scale);  // |v| ~ scale
      Eigen::Matrix<double, 5, 1> v;
      Eigen::Matrix<double, 5, 6> g;
      position_terms(p, h, prm, v, &g);
      ASSERT_TRUE(v.allFinite());
      ASSERT_TRUE(g.allFinite());
      // Step well below sync_eps resolves the smooth norm's curvature.
      EXPECT_LT(gradient_error(p, h, prm, 1e-7), 1e-5) << "scale " << scale;
    }
  }
  // Exactly zero velocity for both arms: zero energy, zero gradient.
  Eigen::Matrix<double, 5, 1> v;
  Eigen::Matrix<double, 5, 6> g;
  position_terms(h[2], h, prm, v, &g);
  EXPECT_EQ(v[3], 0.0);
  EXPECT_EQ(g.row(3).norm(), 0.0);
  // One arm still: magnitude mismatch only, finite gradient pulling the moving arm back.
  P p = h[2];
  p(0, 0) += 0.1;
  position_terms(p, h, prm, v, &g);
  EXPECT_GT(v[3], 0.0);
  EXPECT_GT(g(3, 0), 0.0);
}

TEST(EnergyTerms, FiniteForAdversarialInputs) {
  CoordinationParams prm;
  Eigen::Matrix<double, 5, 1> v;
  Eigen::Matrix<double, 5, 6> g;
  // Coincident arms, identical history, zero velocity.
  P same = P::Constant(0.3);
  H h = {same, same, same};
  position_terms(same, h, prm, v, &g);
  EXPECT_TRUE(v.allFinite() && g.allFinite());
  EXPECT_NEAR(v[4], prm.d_ee * prm.d_ee, 1e-8);  // smooth norm: d = distance_eps
  // Huge and tiny magnitudes.
  std::mt19937_64 rng(3);
  for (double scale : {1e-300, 1e-12, 1.0, 1e6, 1e100}) {
    for (int trial = 0; trial < 50; ++trial) {
      H hh = {random_p(rng, scale), random_p(rng, scale), random_p(rng, scale)};
      P p = random_p(rng, scale);
      if (trial % 5 == 0) p.row(1) = p.row(0);  // coincident arms
      if (trial % 7 == 0) p = hh[2];            // zero velocity
      position_terms(p, hh, prm, v, &g);
      EXPECT_TRUE(v.allFinite()) << scale;
      EXPECT_TRUE(g.allFinite()) << scale;
    }
  }
}

TEST(EnergyTerms, ParamsValidateNamesField) {
  CoordinationParams prm;
  EXPECT_NO_THROW(prm.validate());
  prm.sync_eps = 0.0;
  try {
    prm.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("sync_eps:", 0), 0u);
  }
  prm = CoordinationParams();
  prm.temperature = -1;
  EXPECT_THROW(prm.validate(), std::invalid_argument);
  EXPECT_EQ(ea::energy::term_names()[5], "joint");
}
