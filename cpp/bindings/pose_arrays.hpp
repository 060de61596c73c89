#pragma once
/// numpy <-> Eigen pose conversions shared by the bindings.
#include <pybind11/numpy.h>

#include <Eigen/Geometry>
#include <vector>

#include "common/types.hpp"

namespace ea::bindings {

/// A finite homogeneous 4×4 transform (last row [0, 0, 0, 1]) as an Isometry3d; throws
/// std::invalid_argument naming `argument` otherwise.
inline Eigen::Isometry3d to_isometry(const Eigen::Matrix4d& m, const char* argument) {
  ea::require_finite(m, argument);
  const Eigen::RowVector4d last = m.row(3);
  ea::require((last - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() < 1e-9, argument,
              "expected a homogeneous transform with last row [0, 0, 0, 1]");
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.matrix() = m;
  return t;
}

/// Poses stacked into an (N, 4, 4) float64 array.
inline pybind11::array_t<double> stack_poses(const std::vector<Eigen::Isometry3d>& poses) {
  pybind11::array_t<double> out({static_cast<pybind11::ssize_t>(poses.size()), pybind11::ssize_t(4), pybind11::ssize_t(4)});
  auto r = out.mutable_unchecked<3>();
  for (size_t i = 0; i < poses.size(); ++i)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) r(i, a, b) = poses[i].matrix()(a, b);
  return out;
}

}  // namespace ea::bindings
