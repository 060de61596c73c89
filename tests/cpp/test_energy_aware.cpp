// Energy-aware denoising: Algorithm 1 step counts, Algorithm 2 early stop, calibration quantiles.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>

#include "energy/energy_aware.hpp"
#include "denoise/sampler.hpp"
#include "test_energy_fixtures.hpp"

using ea::RowMatrixXd;
using namespace ea::denoise;
using namespace ea::energy;
using ea::energy::testing::Scene;

namespace {

struct EnergySetup {
  Scene sc{{0.5, 0.1, 0.3}, {0.5, -0.1, 0.3}, {0, -0.03, 0}, {0, 0.03, 0}};
  std::shared_ptr<const ea::energy::CompositionalEnergy> comp =
      std::make_shared<const ea::energy::CompositionalEnergy>(sc.field_left, sc.field_right);
  std::shared_ptr<const ea::energy::CoordinationEnergy> coord =
      std::make_shared<const ea::energy::CoordinationEnergy>(ea::energy::CoordinationParams(), sc.left, sc.right);
  ea::energy::TotalEnergy total{comp, coord, sc.codec, 4};
};

/// Energies E_total(x1_hat(x0, s=0)) computed independently of the samplers.
Eigen::VectorXd initial_energies(const EnergySetup& st, const RowMatrixXd& x0, const RowMatrixXd& cond,
                                 const RowMatrixXd& energy_cond) {
  FieldEval ev;
  st.sc.composed->evaluate(x0, 0.0, cond, true, ev);
  ea::energy::TotalEval te;
  st.total.evaluate(ev.x1_hat, energy_cond, te);
  return te.total;
}

/// Per-row observations: random composed conditions (they shift the arm fields' means), with the
/// scene's history and joints.
void random_observations(const EnergySetup& st, int B, std::uint64_t seed, RowMatrixXd& cond, RowMatrixXd& energy_cond) {
  cond = standard_normal(B, 4, seed) * 0.5;
  energy_cond.resize(B, 66);
  for (int b = 0; b < B; ++b) energy_cond.row(b) << cond.row(b), st.sc.context(1).rightCols(62);
}

}  // namespace

TEST(EnergyAware, AdaptiveStepCountTable) {
  const EnergyAwareParams p{2.0, 6.0, 5};
  const double inf = std::numeric_limits<double>::infinity();
  const struct {
    double energy;
    int steps;
  } table[] = {
      {-1e9, 1}, {0.0, 1}, {1.999, 1},           // below tau_low
      {2.0, 1},                                  // u = 0: 1 + 0 = 1
      {2.4999, 1}, {2.5, 2},                      // 1 + 4u = 1.5 rounds half up to 2
      {3.0, 2}, {3.4999, 2}, {3.5, 3},            // 2.5 -> 3
      {4.0, 3}, {5.0, 4}, {5.5, 5}, {5.9, 5},     // 4.5 -> 5
      {6.0, 5}, {6.0001, 5}, {1e9, 5},            // above tau_high
      {inf, 5}, {std::nan(""), 5}, {-inf, 5},     // non-finite: k_max
  };
  for (const auto& row : table) EXPECT_EQ(adaptive_step_count(row.energy, p), row.steps) << "E = " << row.energy;
  const EnergyAwareParams eq{3.0, 3.0, 4};
  EXPECT_EQ(adaptive_step_count(2.9, eq), 1);
  EXPECT_EQ(adaptive_step_count(3.0, eq), 4);
  const EnergyAwareParams ten{4.0, 10.0, 10};  // the paper's numbers
  EXPECT_EQ(adaptive_step_count(7.0, ten), 6);  // 1 + 9 * 0.5 = 5.5 -> 6
  EXPECT_EQ(adaptive_step_count(4.3, ten), 1);  // 1.45 -> 1
  EXPECT_EQ(adaptive_step_count(4.4, ten), 2);  // 1.6 -> 2
  try {
    EnergyAwareParams{3.0, 2.0, 5}.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("tau_high:", 0), 0u);
  }
  // k_min: the count below tau_low, and the bottom of the linear ramp.
  const EnergyAwareParams floor3{2.0, 6.0, 11, 3};
  EXPECT_EQ(adaptive_step_count(-1.0, floor3), 3);
  EXPECT_EQ(adaptive_step_count(2.0, floor3), 3);   // 3 + 8 * 0
  EXPECT_EQ(adaptive_step_count(4.0, floor3), 7);   // 3 + 8 * 0.5
  EXPECT_EQ(adaptive_step_count(5.9, floor3), 11);  // 3 + 8 * 0.975 = 10.8 -> 11
  EXPECT_EQ(adaptive_step_count(7.0, floor3), 11);
  EXPECT_EQ(adaptive_step_count(std::nan(""), floor3), 11);
  for (const int bad : {0, 12}) {
    try {
      EnergyAwareParams{2.0, 6.0, 11, bad}.validate();
      ADD_FAILURE() << "k_min " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind("k_min:", 0), 0u) << e.what();
    }
  }
  EXPECT_THROW((EnergyAwareParams{1.0, 2.0, 0}.validate()), std::invalid_argument);
}

TEST(EnergyAware, AdaptiveUsesMappedStepsAndReusesFirstEvaluation) {
  const EnergySetup st;
  const int B = 40;
  const RowMatrixXd x0 = standard_normal(B, 20, 21);
  // With an exact field x1_hat(x0, s = 0) is the conditional mean whatever x0: the initial energy
  // measures the observation. Random conditions give a spread of energies.
  RowMatrixXd cond, ecd;
  random_observations(st, B, 22, cond, ecd);
  const Eigen::VectorXd e0 = initial_energies(st, x0, cond, ecd);
  // Thresholds inside the observed range so that several step counts occur.
  const EnergyAwareParams p{quantile(e0, 0.25), quantile(e0, 0.75), 5};
  const EnergyAwareResult r = sample_adaptive(*st.sc.composed, st.total, x0, cond, ecd, p);
  std::set<int> seen;
  int distinct_k_above_one = 0;
  for (int b = 0; b < B; ++b) {
    const int K = adaptive_step_count(e0[b], p);
    seen.insert(K);
    EXPECT_EQ(r.steps[b], K);
    EXPECT_EQ(r.field_evaluations[b], K);
    EXPECT_EQ(r.energy_evaluations[b], 1);
    ASSERT_EQ(r.energy_trace[b].size(), 1u);
    EXPECT_NEAR(r.energy_trace[b][0], e0[b], 1e-12);
    EXPECT_EQ(r.term_trace[b].rows(), 1);
    EXPECT_EQ(r.term_trace[b].cols(), 9);
    EXPECT_EQ(r.trajectory[b].rows(), K + 1);
    EXPECT_EQ(r.x1_hat_trace[b].rows(), K);
    // Same result as K uniform Euler steps from the same x0.
    const auto plain = sample_flow(*st.sc.composed, x0.row(b), cond.row(b), K);
    EXPECT_LT((r.x.row(b) - plain.samples.row(0)).cwiseAbs().maxCoeff(), 1e-12) << "row " << b;
    EXPECT_LT((r.trajectory[b].bottomRows(1) - r.x.row(b)).norm(), 1e-15);
  }
  for (int K : seen) distinct_k_above_one += K > 1;
  EXPECT_GE(seen.size(), 3u);
  EXPECT_TRUE(seen.count(1) && seen.count(5));
  // Rows sharing K are batched: 1 call at s = 0 plus (K - 1) per distinct K > 1.
  int expected_calls = 1;
  for (int K : seen)
    if (K > 1) expected_calls += K - 1;
  EXPECT_EQ(r.batched_field_calls, expected_calls);
  // K = 1 rows return exactly the first evaluation's x1_hat.
  for (int b = 0; b < B; ++b)
    if (r.steps[b] == 1) EXPECT_EQ((r.x.row(b) - r.x1_hat_trace[b].row(0)).cwiseAbs().maxCoeff(), 0.0);
  // A floor k_min: the easy rows take k_min steps, the same as k_min plain Euler steps.
  const EnergyAwareParams floored{p.tau_low, p.tau_high, 5, 3};
  const EnergyAwareResult rf = sample_adaptive(*st.sc.composed, st.total, x0, cond, ecd, floored);
  EXPECT_EQ(rf.steps.minCoeff(), 3);
  for (int b = 0; b < B; ++b) {
    EXPECT_EQ(rf.steps[b], adaptive_step_count(e0[b], floored));
    const auto plain = sample_flow(*st.sc.composed, x0.row(b), cond.row(b), rf.steps[b]);
    EXPECT_LT((rf.x.row(b) - plain.samples.row(0)).cwiseAbs().maxCoeff(), 1e-12) << "row " << b;
  }
}

TEST(EnergyAware, EarlyStopBoundsStepsAndStopsEarlyOnEasyCases) {
  const EnergySetup st;
  const int B = 30;
  const RowMatrixXd x0 = standard_normal(B, 20, 5);
  RowMatrixXd cond, ecd;
  random_observations(st, B, 6, cond, ecd);
  // Easy: every candidate is below tau_low at the first check -> one evaluation each.
  const EnergyAwareParams easy{1e12, 1e12, 5};
  const EnergyAwareResult re = sample_early_stop(*st.sc.composed, st.total, x0, st.sc.composed_cond(B), st.sc.context(1), easy);
  EXPECT_EQ(re.steps.maxCoeff(), 1);
  EXPECT_EQ(re.batched_field_calls, 1);
  const Eigen::VectorXd e0 = initial_energies(st, x0, cond, ecd);
  const EnergyAwareResult re2 = sample_early_stop(*st.sc.composed, st.total, x0, cond, ecd, easy);
  for (int b = 0; b < B; ++b) EXPECT_NEAR(re2.energy_trace[b][0], e0[b], 1e-12);
  // Never below: K_max steps, identical to plain 5-step Euler up to the last update's rounding.
  const EnergyAwareParams hard{-1e300, -1e300, 5};
  const EnergyAwareResult rh = sample_early_stop(*st.sc.composed, st.total, x0, cond, ecd, hard);
  EXPECT_EQ(rh.steps.minCoeff(), 5);
  EXPECT_EQ(rh.steps.maxCoeff(), 5);
  const auto plain = sample_flow(*st.sc.composed, x0, cond, 5);
  EXPECT_LT((rh.x - plain.samples).cwiseAbs().maxCoeff(), 1e-12);
  // Mixed: thresholds from the energy distribution; evaluation counts linear in steps.
  std::vector<double> all;
  for (int b = 0; b < B; ++b) all.insert(all.end(), rh.energy_trace[b].begin(), rh.energy_trace[b].end());
  const Eigen::VectorXd allv = Eigen::Map<const Eigen::VectorXd>(all.data(), static_cast<Eigen::Index>(all.size()));
  for (int k_max : {1, 3, 5, 8}) {
    const EnergyAwareParams mid{quantile(allv, 0.4), quantile(allv, 0.9), k_max};
    const EnergyAwareResult r = sample_early_stop(*st.sc.composed, st.total, x0, cond, ecd, mid);
    EXPECT_LE(r.steps.maxCoeff(), k_max);
    EXPECT_GE(r.steps.minCoeff(), 1);
    EXPECT_LE(r.batched_field_calls, k_max);
    for (int b = 0; b < B; ++b) {
      const int n = r.steps[b];
      EXPECT_EQ(r.field_evaluations[b], n);
      EXPECT_EQ(r.energy_evaluations[b], n);
      ASSERT_EQ(static_cast<int>(r.energy_trace[b].size()), n);
      EXPECT_EQ(r.trajectory[b].rows(), n + 1);
      // Stopped before k_max only because the last energy was below tau_low; all earlier ones were not.
      if (n < k_max) EXPECT_LT(r.energy_trace[b].back(), mid.tau_low);
      for (int k = 0; k + 1 < n; ++k) EXPECT_GE(r.energy_trace[b][k], mid.tau_low);
      EXPECT_EQ((r.x.row(b) - r.x1_hat_trace[b].bottomRows(1)).cwiseAbs().maxCoeff(), 0.0);
    }
    if (k_max == 5) EXPECT_LT(r.steps.cast<double>().mean(), 5.0);  // some rows stop early
  }
  // k_min: no stop before k_min evaluations, whatever the energy; the same path up to there.
  const EnergyAwareParams always_low{1e300, 1e300, 8, 1}, floor4{1e300, 1e300, 8, 4};
  const EnergyAwareResult r1 = sample_early_stop(*st.sc.composed, st.total, x0, cond, ecd, always_low);
  const EnergyAwareResult r4 = sample_early_stop(*st.sc.composed, st.total, x0, cond, ecd, floor4);
  EXPECT_EQ(r1.steps.maxCoeff(), 1);
  EXPECT_EQ(r4.steps.minCoeff(), 4);
  EXPECT_EQ(r4.steps.maxCoeff(), 4);
  for (int b = 0; b < B; ++b) {
    EXPECT_EQ(r4.trajectory[b].rows(), 5);
    EXPECT_LT((r4.trajectory[b].row(1) - r1.trajectory[b].row(0) - (1.0 / 8) * (r1.x1_hat_trace[b].row(0) - r1.trajectory[b].row(0))).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(EnergyAware, EarlyStopIsOrderOfKEvaluations) {
  // Total field evaluations equal the sum of steps (no restart from noise per k).
  const EnergySetup st;
  const int B = 12;
  const RowMatrixXd x0 = standard_normal(B, 20, 8);
  const EnergyAwareParams p{-1e300, -1e300, 10};
  const EnergyAwareResult r = sample_early_stop(*st.sc.composed, st.total, x0, st.sc.composed_cond(B), st.sc.context(1), p);
  EXPECT_EQ(r.field_evaluations.sum(), 10 * B);
  EXPECT_EQ(r.batched_field_calls, 10);
}

TEST(EnergyAware, CalibrateThresholdsReturnsQuantiles) {
  const EnergySetup st;
  const int N = 25;
  RowMatrixXd cond, ecd;
  random_observations(st, N, 4, cond, ecd);
  const Calibration c = calibrate_thresholds(*st.sc.composed, st.total, cond, ecd, 3, 77);
  ASSERT_EQ(c.energies.size(), 3 * N);
  // Energies are E_total(x1_hat(x0, 0)) for x0 = standard_normal(75, 20, seed), rows n*3 + j.
  const RowMatrixXd x0 = standard_normal(3 * N, 20, 77);
  RowMatrixXd crep(3 * N, 4), erep(3 * N, 66);
  for (int i = 0; i < 3 * N; ++i) {
    crep.row(i) = cond.row(i / 3);
    erep.row(i) = ecd.row(i / 3);
  }
  FieldEval ev;
  st.sc.composed->evaluate(x0, 0.0, crep, true, ev);
  ea::energy::TotalEval te;
  st.total.evaluate(ev.x1_hat, erep, te);
  EXPECT_LT((c.energies - te.total).cwiseAbs().maxCoeff(), 1e-12);
  // Quantiles (linear interpolation, numpy default), computed here from the sorted values.
  std::vector<double> v(c.energies.data(), c.energies.data() + c.energies.size());
  std::sort(v.begin(), v.end());
  auto q = [&](double p) {
    const double pos = p * (v.size() - 1);
    const size_t lo = static_cast<size_t>(std::floor(pos));
    const size_t hi = std::min(lo + 1, v.size() - 1);
    return v[lo] + (pos - lo) * (v[hi] - v[lo]);
  };
  EXPECT_DOUBLE_EQ(c.tau_low, q(0.5));
  EXPECT_DOUBLE_EQ(c.tau_high, q(0.9));
  EXPECT_DOUBLE_EQ(c.tau_low, v[37]);  // 75 values: median is the 38th
  const Calibration c2 = calibrate_thresholds(*st.sc.composed, st.total, cond, ecd, 3, 77, 0.1, 0.99);
  EXPECT_DOUBLE_EQ(c2.tau_low, q(0.1));
  EXPECT_DOUBLE_EQ(c2.tau_high, q(0.99));
  EXPECT_LE(c.tau_low, c.tau_high);
  // Small exact cases of the quantile helper.
  Eigen::VectorXd w(4);
  w << 4, 1, 3, 2;
  EXPECT_DOUBLE_EQ(quantile(w, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(quantile(w, 0.9), 3.7);
  EXPECT_DOUBLE_EQ(quantile(w, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(quantile(w, 1.0), 4.0);
  EXPECT_THROW(quantile(w, 1.5), std::invalid_argument);
  try {
    calibrate_thresholds(*st.sc.composed, st.total, cond, ecd, 0);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("samples_per_observation:", 0), 0u);
  }
}

TEST(EnergyAware, BadInputNamesArgument) {
  const EnergySetup st;
  const RowMatrixXd x0 = standard_normal(4, 20, 1);
  const EnergyAwareParams p;
  auto expect_arg = [](auto&& fn, const std::string& name) {
    try {
      fn();
      ADD_FAILURE() << "no throw for " << name;
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind(name + ":", 0), 0u) << e.what();
    }
  };
  expect_arg([&] { sample_adaptive(*st.sc.composed, st.total, x0.leftCols(19), st.sc.composed_cond(4), st.sc.context(1), p); }, "x0");
  expect_arg([&] { sample_adaptive(*st.sc.composed, st.total, x0, st.sc.composed_cond(3), st.sc.context(1), p); }, "cond");
  expect_arg([&] { sample_early_stop(*st.sc.composed, st.total, x0, st.sc.composed_cond(4), st.sc.context(2), p); }, "energy_cond");
  expect_arg([&] { sample_early_stop(*st.sc.field_left, st.total, x0, st.sc.composed_cond(4), st.sc.context(1), p); }, "field");
  expect_arg([&] { sample_early_stop(*st.sc.composed, st.total, x0, st.sc.composed_cond(4), st.sc.context(1), EnergyAwareParams{1, 2, 0}); }, "k_max");
}
