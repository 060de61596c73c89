// GuidedField: gamma schedule, exact composition at gamma = 0, guidance lowers E_coord.
#include <gtest/gtest.h>

#include <functional>
#include <thread>

#include "denoise/sampler.hpp"
#include "energy/guidance.hpp"
#include "test_energy_fixtures.hpp"

using ea::RowMatrixXd;
using namespace ea::energy;
using ea::energy::testing::Scene;

namespace {

struct Outcome {
  double coord = 0.0;
  Eigen::Matrix<double, 1, 6> terms = Eigen::Matrix<double, 1, 6>::Zero();
};

/// Mean E_coord and terms of the decoded samples of `field` (B noises, 5 Euler steps).
Outcome sample_energy(const Scene& sc, const ea::denoise::Field& field, const RowMatrixXd& cond,
                      const CoordinationEnergy& E, int B) {
  const RowMatrixXd x0 = ea::denoise::standard_normal(B, 20, 17);
  const auto r = ea::denoise::sample_flow(field, x0, cond, 5);
  CoordinationEval ev;
  const RowMatrixXd ctx = sc.context(1);
  E.evaluate(sc.codec.decode(r.samples), ctx.middleCols(4, 48), ctx.middleCols(52, 14), GradientMode::none, ev);
  Outcome o;
  o.coord = ev.energy.mean();
  o.terms = ev.terms.colwise().mean();
  return o;
}

}  // namespace

TEST(EnergyGuidance, GammaSchedule) {
  GammaSchedule g;
  EXPECT_EQ(g(0.0), 0.0);
  EXPECT_DOUBLE_EQ(g(0.5), 0.25);
  EXPECT_DOUBLE_EQ(g(1.0), 1.0);
  EXPECT_EQ(g.max_norm, 1.0);
  GammaSchedule w{2.0, 2.0, 0.2, 0.6};
  EXPECT_EQ(w(0.1), 0.0);
  EXPECT_EQ(w(0.2), 0.0);
  EXPECT_DOUBLE_EQ(w(0.4), 2.0 * 0.25);
  EXPECT_DOUBLE_EQ(w(0.6), 2.0);
  EXPECT_EQ(w(0.7), 0.0);
  GammaSchedule c{3.0, 0.0, 0.0, 1.0};
  EXPECT_EQ(c(0.0), 3.0);
  GammaSchedule bad{1.0, 1.0, 0.5, 0.4};
  try {
    bad.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("s_end:", 0), 0u);
  }
}

TEST(EnergyGuidance, GammaZeroReproducesCompositionBitForBit) {
  const Scene sc({0.5, 0.05, 0.3}, {0.5, -0.05, 0.3}, {0, -0.05, 0}, {0, 0.05, 0});
  auto E = std::make_shared<const CoordinationEnergy>(CoordinationParams(), sc.left, sc.right);
  const int B = 16;
  const RowMatrixXd x0 = ea::denoise::standard_normal(B, 20, 3);
  const auto plain = ea::denoise::sample_flow(*sc.composed, x0, sc.composed_cond(B), 5);
  // gamma_max = 0, and a window that no step of a 5-step grid (s = 0, .2, .4, .6, .8) touches.
  for (const GammaSchedule& g : {GammaSchedule{0.0, 1.0, 0.0, 1.0}, GammaSchedule{10.0, 1.0, 0.9, 1.0}}) {
    const GuidedField guided(sc.composed, E, sc.codec, g);
    const auto r = ea::denoise::sample_flow(guided, x0, sc.context(B), 5);
    ASSERT_EQ(r.samples.rows(), B);
    for (Eigen::Index i = 0; i < r.samples.size(); ++i) ASSERT_EQ(r.samples.data()[i], plain.samples.data()[i]);
  }
}

TEST(EnergyGuidance, VelocityIsCompositionMinusScaledEnergyGradient) {
  const Scene sc({0.5, 0.05, 0.3}, {0.5, -0.05, 0.3}, {0, -0.05, 0}, {0, 0.05, 0});
  auto E = std::make_shared<const CoordinationEnergy>(CoordinationParams(), sc.left, sc.right);
  const GammaSchedule g{4.0, 1.0, 0.0, 1.0, 1e300};
  const GuidedField guided(sc.composed, E, sc.codec, g);
  EXPECT_EQ(guided.cond_dim(), 4 + 62);
  const RowMatrixXd x = ea::denoise::standard_normal(3, 20, 5) * 0.3;
  const double s = 0.6;
  ea::denoise::FieldEval comp, out;
  sc.composed->evaluate(x, s, sc.composed_cond(3), true, comp);
  guided.evaluate(x, s, sc.context(3), true, out);
  CoordinationEval ev;
  const RowMatrixXd ctx = sc.context(1);
  E->evaluate(sc.codec.decode(comp.x1_hat), ctx.middleCols(4, 48), ctx.middleCols(52, 14), GradientMode::total, ev);
  const RowMatrixXd expected_v = comp.v - 4.0 * 0.6 * sc.codec.decode_vjp(comp.x1_hat, ev.grad);
  EXPECT_LT((out.v - expected_v).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_GT((out.v - comp.v).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((out.x1_hat - (x + (1 - s) * out.v)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((out.eps_hat - (x - s * out.v)).cwiseAbs().maxCoeff(), 1e-12);
  // Condition dropped: the composed unconditional output, unchanged.
  ea::denoise::FieldEval u1, u2;
  guided.evaluate(x, s, RowMatrixXd(0, 66), false, u1);
  sc.composed->evaluate(x, s, RowMatrixXd(0, 4), false, u2);
  EXPECT_EQ((u1.v - u2.v).cwiseAbs().maxCoeff(), 0.0);
}

TEST(EnergyGuidance, LowersCoordinationEnergyWhenArmsCollide) {
  // Both arm policies want the TCPs 4 cm apart, arms converging over the history.
  const Scene sc({0.5, 0.02, 0.3}, {0.5, -0.02, 0.3}, {0, -0.05, 0}, {0, 0.05, 0});
  auto E = std::make_shared<const CoordinationEnergy>(CoordinationParams(), sc.left, sc.right);
  const int B = 24;
  const Outcome plain = sample_energy(sc, *sc.composed, sc.composed_cond(B), *E, B);
  const GuidedField guided(sc.composed, E, sc.codec, GammaSchedule());
  const Outcome g = sample_energy(sc, guided, sc.context(B), *E, B);
  EXPECT_GT(plain.terms[kEndEffector], 0.005);
  EXPECT_LT(g.coord, plain.coord);
  EXPECT_LT(g.terms[kEndEffector], 0.1 * plain.terms[kEndEffector]);
}

TEST(EnergyGuidance, ClipBoundsTheGuidanceVelocity) {
  const Scene sc({0.55, 0.25, 0.3}, {0.45, -0.25, 0.3}, {0.05, 0, 0}, {-0.05, 0, 0});
  auto E = std::make_shared<const CoordinationEnergy>(CoordinationParams(), sc.left, sc.right);
  const RowMatrixXd x = ea::denoise::standard_normal(8, 20, 9) * 0.2;
  ea::denoise::FieldEval comp, out;
  sc.composed->evaluate(x, 0.8, sc.composed_cond(8), true, comp);
  const GuidedField clipped(sc.composed, E, sc.codec, GammaSchedule{100.0, 1.0, 0.0, 1.0, 0.5});
  clipped.evaluate(x, 0.8, sc.context(8), true, out);
  const Eigen::VectorXd n = (comp.v - out.v).rowwise().norm();
  EXPECT_LE(n.maxCoeff(), 0.5 + 1e-12);
  EXPECT_GT(n.minCoeff(), 0.5 - 1e-12);  // gamma 100 saturates every row
  // Without the clip the same guidance is far larger (explicit Euler would diverge).
  const GuidedField unclipped(sc.composed, E, sc.codec, GammaSchedule{100.0, 1.0, 0.0, 1.0, 1e300});
  unclipped.evaluate(x, 0.8, sc.context(8), true, out);
  EXPECT_GT((comp.v - out.v).rowwise().norm().minCoeff(), 5.0);
}

TEST(EnergyGuidance, LowersCoordinationEnergyWhenArmsAreUnsynchronised) {
  // Left moves +x, right moves -x (opposite directions, equal speed): E_sync ≈ 4.
  const Scene sc({0.55, 0.25, 0.3}, {0.45, -0.25, 0.3}, {0.05, 0, 0}, {-0.05, 0, 0});
  auto E = std::make_shared<const CoordinationEnergy>(CoordinationParams(), sc.left, sc.right);
  const int B = 24;
  const Outcome plain = sample_energy(sc, *sc.composed, sc.composed_cond(B), *E, B);
  const GuidedField guided(sc.composed, E, sc.codec, GammaSchedule());
  const Outcome g = sample_energy(sc, guided, sc.context(B), *E, B);
  EXPECT_GT(plain.terms[kSync], 1.0);
  EXPECT_LT(g.terms[kSync], plain.terms[kSync]);
  EXPECT_LT(g.coord, plain.coord);
}

TEST(EnergyGuidance, BadArgumentsNamed) {
  const Scene sc({0.5, 0.05, 0.3}, {0.5, -0.05, 0.3}, {0, -0.05, 0}, {0, 0.05, 0});
  auto E = std::make_shared<const CoordinationEnergy>(CoordinationParams(), sc.left, sc.right);
  auto expect_arg = [](auto&& fn, const std::string& name) {
    try {
      fn();
      ADD_FAILURE() << "no throw for " << name;
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind(name + ":", 0), 0u) << e.what();
    }
  };
  expect_arg([&] { GuidedField(nullptr, E, sc.codec, GammaSchedule()); }, "composed");
  expect_arg([&] { GuidedField(sc.field_left, E, sc.codec, GammaSchedule()); }, "composed");
  expect_arg([&] { GuidedField(sc.composed, nullptr, sc.codec, GammaSchedule()); }, "energy");
  expect_arg([&] { GuidedField(sc.composed, E, sc.codec, GammaSchedule{-1.0, 1.0, 0.0, 1.0}); }, "gamma_max");
  const GuidedField guided(sc.composed, E, sc.codec, GammaSchedule());
  ea::denoise::FieldEval out;
  expect_arg([&] { guided.evaluate(RowMatrixXd::Zero(2, 20), 0.5, RowMatrixXd::Zero(2, 4), true, out); }, "cond");
  expect_arg([&] { guided.evaluate(RowMatrixXd::Zero(2, 19), 0.5, sc.context(2), true, out); }, "x");
  expect_arg([&] { guided.evaluate(RowMatrixXd::Zero(2, 20), 1.5, sc.context(2), true, out); }, "s");
}

TEST(EnergyGuidance, FixedWeightsZeroIsThePapersGuidanceBitForBit) {
  const Scene sc({0.5, 0.02, 0.3}, {0.5, -0.02, 0.3}, {0, -0.05, 0}, {0, 0.05, 0});
  CoordinationParams prm;
  prm.ee_mode = EndEffectorTermMode::hand_capsules;
  auto E = std::make_shared<const CoordinationEnergy>(prm, sc.left, sc.right);
  const RowMatrixXd x = ea::denoise::standard_normal(6, 20, 3) * 0.2;
  const GuidedField plain(sc.composed, E, sc.codec, GammaSchedule());
  GammaSchedule zero;
  zero.fixed_weights = {0, 0, 0, 0, 0, 0};
  const GuidedField same(sc.composed, E, sc.codec, zero);
  ea::denoise::FieldEval a, b;
  plain.evaluate(x, 0.7, sc.context(6), true, a);
  same.evaluate(x, 0.7, sc.context(6), true, b);
  EXPECT_TRUE((a.v.array() == b.v.array()).all());
  // A fixed weight on the joint term while that term is inactive changes nothing either
  // (the per-term path sums the same gradients).
  GammaSchedule joint_only;
  joint_only.fixed_weights = {0, 0, 0, 0, 0, 5.0};
  const GuidedField inactive(sc.composed, E, sc.codec, joint_only);
  inactive.evaluate(x, 0.7, sc.context(6), true, b);
  EXPECT_LT((a.v - b.v).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(EnergyGuidance, FixedHandClearanceWeightPushesTheHandsApart) {
  // Both arm policies want the TCPs 4 cm apart: the parallel hands overlap (clearance -0.16 m).
  const Scene sc({0.5, 0.02, 0.3}, {0.5, -0.02, 0.3}, {0, -0.05, 0}, {0, 0.05, 0});
  CoordinationParams prm;
  prm.ee_mode = EndEffectorTermMode::hand_capsules;
  auto E = std::make_shared<const CoordinationEnergy>(prm, sc.left, sc.right);
  const int B = 24;
  GammaSchedule weak{0.03, 2.0, 0.0, 1.0, 1.0};
  GammaSchedule fixed = weak;
  fixed.fixed_weights[kEndEffector] = 1000.0;
  const Outcome learned = sample_energy(sc, GuidedField(sc.composed, E, sc.codec, weak), sc.context(B), *E, B);
  const Outcome steered = sample_energy(sc, GuidedField(sc.composed, E, sc.codec, fixed), sc.context(B), *E, B);
  EXPECT_GT(learned.terms[kEndEffector], 0.005);  // the hands overlap without the fixed weight
  EXPECT_LT(steered.terms[kEndEffector], 0.5 * learned.terms[kEndEffector]) << steered.terms[kEndEffector];
  GammaSchedule bad;
  bad.fixed_weights[kSync] = -1.0;
  try {
    bad.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("fixed_weights:", 0), 0u) << e.what();
  }
}

namespace {

/// Forwards to a wrapped field; fork_join runs side() on a thread of its own and counts the calls.
class ForkJoinProbe : public ea::denoise::Field {
 public:
  explicit ForkJoinProbe(ea::denoise::FieldPtr inner) : inner_(std::move(inner)) {}
  int dim() const override { return inner_->dim(); }
  int cond_dim() const override { return inner_->cond_dim(); }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, ea::denoise::FieldEval& out) const override {
    inner_->evaluate(x, s, cond, use_condition, out);
  }
  void fork_join(const std::function<void()>& main, const std::function<void()>& side) const override {
    ++calls;
    std::thread t(side);
    main();
    t.join();
  }
  mutable int calls = 0;

 private:
  ea::denoise::FieldPtr inner_;
};

}  // namespace

TEST(EnergyGuidance, IkSolvesSplitOverTheComposedFieldsForkJoinBitIdentically) {
  const Scene sc({0.5, 0.05, 0.3}, {0.5, -0.05, 0.3}, {0, -0.05, 0}, {0, 0.05, 0});
  CoordinationParams p;
  p.d_joint = 2.0;  // the joint term (gradient through the IK) is active
  auto E = std::make_shared<const CoordinationEnergy>(p, sc.left, sc.right);
  // The energy alone: the same result with the second half of the solves on another thread.
  const CoordinationEnergy::ForkJoin threaded = [](const std::function<void()>& main, const std::function<void()>& side) {
    std::thread t(side);
    main();
    t.join();
  };
  for (int B : {1, 2, 7}) {
    const RowMatrixXd x = ea::denoise::standard_normal(B, 20, 3 + B) * 0.3;
    const RowMatrixXd a = sc.codec.decode(x), ctx = sc.context(B);
    CoordinationEval seq, par;
    E->evaluate(a, ctx.middleCols(4, 48), ctx.middleCols(52, 14), GradientMode::per_term, seq);
    E->evaluate(a, ctx.middleCols(4, 48), ctx.middleCols(52, 14), GradientMode::per_term, par, threaded);
    EXPECT_EQ(seq.energy, par.energy);
    EXPECT_EQ(seq.terms, par.terms);
    EXPECT_EQ(seq.grad, par.grad);
    EXPECT_EQ(seq.term_grads, par.term_grads);
    EXPECT_EQ(seq.joints, par.joints);
    EXPECT_TRUE((seq.ik_converged == par.ik_converged).all());
    EXPECT_EQ(seq.ik_error, par.ik_error);
  }
  // GuidedField hands the split to its composed field's fork_join, once per guided evaluation.
  auto probe = std::make_shared<const ForkJoinProbe>(sc.composed);
  const GuidedField plain(sc.composed, E, sc.codec, GammaSchedule());
  const GuidedField probed(probe, E, sc.codec, GammaSchedule());
  const int B = 6;
  const RowMatrixXd x0 = ea::denoise::standard_normal(B, 20, 5);
  const auto r_plain = ea::denoise::sample_flow(plain, x0, sc.context(B), 5);
  const auto r_probed = ea::denoise::sample_flow(probed, x0, sc.context(B), 5);
  EXPECT_EQ(r_plain.samples, r_probed.samples);
  EXPECT_EQ(probe->calls, 4);  // 5 Euler steps, gamma(0) = 0 at the first
  int forwarded = 0;
  probed.fork_join([&] { ++forwarded; }, [&] { ++forwarded; });
  EXPECT_EQ(forwarded, 2);
  EXPECT_EQ(probe->calls, 5);  // GuidedField::fork_join forwards to the composed field
}
