#include "energy/landscape.hpp"

#include <algorithm>

namespace ea::energy {

Landscape landscape(const TotalEnergy& energy, const Eigen::Ref<const Eigen::VectorXd>& action,
                    const Eigen::Ref<const RowMatrixXd>& cond, int axis0, const Eigen::Ref<const Eigen::VectorXd>& values0,
                    int axis1, const Eigen::Ref<const Eigen::VectorXd>& values1, int chunk) {
  require(action.size() == kBimanualActionDim, "action", "expected length 16, got " + std::to_string(action.size()));
  require_finite(action, "action");
  require_shape(cond, 1, energy.cond_dim(), "cond");
  require(axis0 >= 0 && axis0 < kBimanualActionDim, "axis0", "expected an index in [0, 16), got " + std::to_string(axis0));
  require(axis1 >= 0 && axis1 < kBimanualActionDim, "axis1", "expected an index in [0, 16), got " + std::to_string(axis1));
  require(axis0 != axis1, "axis1", "expected an axis different from axis0 (" + std::to_string(axis0) + ")");
  require(values0.size() >= 1, "values0", "expected at least one value");
  require(values1.size() >= 1, "values1", "expected at least one value");
  require_finite(values0, "values0");
  require_finite(values1, "values1");
  require(chunk >= 1, "chunk", "expected >= 1, got " + std::to_string(chunk));

  const Eigen::Index n0 = values0.size(), n1 = values1.size(), N = n0 * n1;
  Landscape out;
  out.total.resize(n1, n0);
  out.comp.resize(n1, n0);
  out.coord.resize(n1, n0);
  out.terms.assign(kNumTerms, RowMatrixXd(n1, n0));
  TotalEval ev;
  for (Eigen::Index start = 0; start < N; start += chunk) {
    const Eigen::Index rows = std::min<Eigen::Index>(chunk, N - start);
    RowMatrixXd a = action.transpose().replicate(rows, 1);
    for (Eigen::Index r = 0; r < rows; ++r) {
      const Eigen::Index flat = start + r, i = flat / n0, j = flat % n0;
      a(r, axis0) = values0[j];
      a(r, axis1) = values1[i];
    }
    const RowMatrixXd x1 = energy.codec().encode(a);
    energy.evaluate(x1, cond, ev);
    for (Eigen::Index r = 0; r < rows; ++r) {
      const Eigen::Index flat = start + r, i = flat / n0, j = flat % n0;
      out.total(i, j) = ev.total[r];
      out.comp(i, j) = ev.comp[r];
      out.coord(i, j) = ev.coord[r];
      for (int k = 0; k < kNumTerms; ++k) out.terms[k](i, j) = ev.terms(r, k);
    }
  }
  return out;
}

}  // namespace ea::energy
