// E_comp (flow-matching-loss energy), E_total, and energy landscapes.
#include <gtest/gtest.h>

#include "denoise/sampler.hpp"
#include "energy/landscape.hpp"
#include "test_energy_fixtures.hpp"

using ea::RowMatrixXd;
using namespace ea::energy;
using ea::energy::testing::Scene;

namespace {
Scene make_scene() { return Scene({0.5, 0.1, 0.3}, {0.5, -0.1, 0.3}, {0, -0.03, 0}, {0, 0.03, 0}); }
}  // namespace

TEST(EnergyCompositional, MatchesFlowMatchingLossFormula) {
  const Scene sc = make_scene();
  const CompositionalEnergy Ec(sc.field_left, sc.field_right, {0.3, 0.7}, 5);
  ASSERT_EQ(Ec.probe_noise().rows(), 2);
  ASSERT_EQ(Ec.cond_dim(), 4);
  const RowMatrixXd x1 = ea::denoise::standard_normal(6, 20, 1) * 0.3;
  RowMatrixXd cond = ea::denoise::standard_normal(6, 4, 2);
  const RowMatrixXd per_arm = Ec.evaluate_per_arm(x1, cond);
  for (int b = 0; b < 6; ++b)
    for (int arm = 0; arm < 2; ++arm) {
      const auto& field = arm == 0 ? *sc.field_left : *sc.field_right;
      double e = 0;
      for (int m = 0; m < 2; ++m) {
        const double s = m == 0 ? 0.3 : 0.7;
        const Eigen::RowVectorXd eps = Ec.probe_noise().row(m).segment(10 * arm, 10);
        const Eigen::RowVectorXd x1a = x1.row(b).segment(10 * arm, 10);
        RowMatrixXd xm = (1 - s) * eps + s * x1a;
        ea::denoise::FieldEval ev;
        field.evaluate(xm, s, cond.row(b).segment(2 * arm, 2), true, ev);
        e += 0.5 * (ev.v.row(0) - (x1a - eps)).squaredNorm();
      }
      EXPECT_NEAR(per_arm(b, arm), e, 1e-12);
    }
  EXPECT_LT((Ec.evaluate(x1, cond) - per_arm.rowwise().sum()).norm(), 1e-15);
}

TEST(EnergyCompositional, DeterministicAndLowestNearTheConditionalMean) {
  const Scene sc = make_scene();
  const CompositionalEnergy a(sc.field_left, sc.field_right), b(sc.field_left, sc.field_right);
  const CompositionalEnergy c(sc.field_left, sc.field_right, {0.3, 0.7}, 99);
  const RowMatrixXd mean = sc.codec.encode(sc.target);
  RowMatrixXd x1(3, 20);
  x1 << mean, mean.array() + 0.3, mean.array() - 1.0;
  const RowMatrixXd cond = RowMatrixXd::Zero(3, 4);
  const Eigen::VectorXd ea_ = a.evaluate(x1, cond);
  EXPECT_EQ((ea_ - b.evaluate(x1, cond)).norm(), 0.0);
  EXPECT_GT((ea_ - c.evaluate(x1, cond)).norm(), 0.0);  // other probes
  EXPECT_LT(ea_[0], ea_[1]);
  EXPECT_LT(ea_[1], ea_[2]);
  // A different condition moves the conditional mean: the same candidate costs more.
  RowMatrixXd shifted = cond;
  shifted(0, 0) = 2.0;
  EXPECT_GT(a.evaluate(x1.topRows(1), shifted.topRows(1))[0], ea_[0]);
}

TEST(EnergyCompositional, BadArgumentsNamed) {
  const Scene sc = make_scene();
  auto expect_arg = [](auto&& fn, const std::string& name) {
    try {
      fn();
      ADD_FAILURE() << "no throw for " << name;
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind(name + ":", 0), 0u) << e.what();
    }
  };
  expect_arg([&] { CompositionalEnergy(sc.field_left, sc.field_right, {}); }, "probe_times");
  expect_arg([&] { CompositionalEnergy(sc.field_left, sc.field_right, {0.0, 0.5}); }, "probe_times");
  expect_arg([&] { CompositionalEnergy(nullptr, sc.field_right); }, "left");
  expect_arg([&] { CompositionalEnergy(sc.field_left, sc.composed); }, "right");
  const CompositionalEnergy Ec(sc.field_left, sc.field_right);
  expect_arg([&] { Ec.evaluate(RowMatrixXd::Zero(2, 20), RowMatrixXd::Zero(2, 3)); }, "cond");
  expect_arg([&] { Ec.evaluate(RowMatrixXd::Zero(2, 18), RowMatrixXd::Zero(2, 4)); }, "x1");
  expect_arg([&] { TotalEnergy(std::make_shared<CompositionalEnergy>(Ec), nullptr, sc.codec, 5); }, "composed_cond_dim");
}

TEST(EnergyTotal, SumOfParts) {
  const Scene sc = make_scene();
  auto comp = std::make_shared<const CompositionalEnergy>(sc.field_left, sc.field_right);
  auto coord = std::make_shared<const CoordinationEnergy>(CoordinationParams(), sc.left, sc.right);
  const TotalEnergy total(comp, coord, sc.codec, 4), only_comp(comp, nullptr, sc.codec, 4),
      only_coord(nullptr, coord, sc.codec, 4);
  EXPECT_EQ(total.cond_dim(), 4 + 62);
  const RowMatrixXd x1 = sc.codec.encode(sc.target.replicate(4, 1)) + ea::denoise::standard_normal(4, 20, 3) * 0.05;
  TotalEval t, c1, c2;
  total.evaluate(x1, sc.context(1), t);  // broadcast context row
  only_comp.evaluate(x1, sc.context(4), c1);
  only_coord.evaluate(x1, sc.context(4), c2);
  EXPECT_LT((t.total - t.comp - t.coord).norm(), 1e-15);
  EXPECT_LT((t.comp - comp->evaluate(x1, sc.composed_cond(4))).norm(), 1e-15);
  EXPECT_LT((t.comp - c1.total).norm(), 1e-15);
  EXPECT_LT((t.coord - c2.total).norm(), 1e-15);
  EXPECT_EQ(c1.coord.norm(), 0.0);
  EXPECT_EQ(c2.comp.norm(), 0.0);
  EXPECT_GT(t.coord.minCoeff(), 0.0);
  EXPECT_EQ(t.action.cols(), 16);
}

TEST(EnergyLandscape, ShapeAndPointwiseValues) {
  const Scene sc = make_scene();
  auto comp = std::make_shared<const CompositionalEnergy>(sc.field_left, sc.field_right);
  auto coord = std::make_shared<const CoordinationEnergy>(CoordinationParams(), sc.left, sc.right);
  const TotalEnergy total(comp, coord, sc.codec, 4);
  const Eigen::VectorXd a = sc.target.transpose();
  const Eigen::VectorXd v0 = Eigen::VectorXd::LinSpaced(7, -0.1, 0.2);   // left y
  const Eigen::VectorXd v1 = Eigen::VectorXd::LinSpaced(5, -0.2, 0.05);  // right y
  const Landscape L = landscape(total, a, sc.context(1), 1, v0, 9, v1, 4);  // chunk 4: several chunks
  ASSERT_EQ(L.total.rows(), 5);
  ASSERT_EQ(L.total.cols(), 7);
  ASSERT_EQ(L.terms.size(), 6u);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 7; ++j) {
      RowMatrixXd ab = a.transpose();
      ab(0, 1) = v0[j];
      ab(0, 9) = v1[i];
      TotalEval ev;
      total.evaluate(sc.codec.encode(ab), sc.context(1), ev);
      EXPECT_NEAR(L.total(i, j), ev.total[0], 1e-12);
      EXPECT_NEAR(L.comp(i, j), ev.comp[0], 1e-12);
      EXPECT_NEAR(L.coord(i, j), ev.coord[0], 1e-12);
      for (int k = 0; k < 6; ++k) EXPECT_NEAR(L.terms[k](i, j), ev.terms(0, k), 1e-12);
    }
  // The ee term is largest where the two y's coincide.
  EXPECT_GT(L.terms[kEndEffector](4, 2), 0.0);  // y_L = 0.0, y_R = 0.05: 5 cm apart
  EXPECT_EQ(L.terms[kEndEffector](0, 6), 0.0);  // y_L = 0.2, y_R = -0.2
  try {
    landscape(total, a, sc.context(1), 3, v0, 3, v1);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("axis1:", 0), 0u);
  }
  EXPECT_THROW(landscape(total, a, sc.context(2), 0, v0, 1, v1), std::invalid_argument);
}
