#pragma once
/// Energy landscapes: E_total, E_comp, E_coord and each coordination term over a 2-D grid of two
/// external action coordinates (0..15 of [a_L; a_R]), the others fixed.
#include <vector>

#include "energy/compositional.hpp"

namespace ea::energy {

/// All arrays have shape (len(values1), len(values0)): entry (i, j) is at
/// action[axis0] = values0[j], action[axis1] = values1[i] (numpy meshgrid "xy" / matplotlib order).
struct Landscape {
  RowMatrixXd total, comp, coord;
  std::vector<RowMatrixXd> terms;  ///< 6 arrays in term order
};

/// action: 16 base candidate (external; quaternions renormalised by encoding); cond: 1×cond_dim()
/// of `energy`; axis0 != axis1 in [0, 16); values finite, non-empty. Evaluated in chunks of
/// `chunk` rows (>= 1).
Landscape landscape(const TotalEnergy& energy, const Eigen::Ref<const Eigen::VectorXd>& action,
                    const Eigen::Ref<const RowMatrixXd>& cond, int axis0, const Eigen::Ref<const Eigen::VectorXd>& values0,
                    int axis1, const Eigen::Ref<const Eigen::VectorXd>& values1, int chunk = 4096);

}  // namespace ea::energy
