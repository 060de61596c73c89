#pragma once
/// Shared Eigen aliases and argument checking for the energyaction core.
#include <Eigen/Core>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace ea {

/// Batch of row vectors, B×D, double precision (denoising, composition, energies).
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// Batch of row vectors, B×D, single precision (MLP runtime).
using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// std::vector on Eigen's aligned allocator (EIGEN_MAX_ALIGN_BYTES). Use it for every buffer
/// that Eigen maps and reduces over (dot, sum, norm): vectorised reductions on a Map peel a
/// scalar head up to the first aligned element, so with malloc's 16-byte alignment the summation
/// order, and the last bits of the result, would vary from process to process.
template <typename T>
using AlignedVector = std::vector<T, Eigen::aligned_allocator<T>>;

/// Throws std::invalid_argument (Python: ValueError) naming the argument when `ok` is false.
inline void require(bool ok, const std::string& argument, const std::string& expected) {
  if (!ok) throw std::invalid_argument(argument + ": " + expected);
}

/// Throws std::invalid_argument unless every entry of `m` is finite.
template <typename Derived>
inline void require_finite(const Eigen::DenseBase<Derived>& m, const std::string& argument) {
  if (!m.allFinite()) throw std::invalid_argument(argument + ": expected finite values (found NaN or Inf)");
}

/// Throws std::invalid_argument unless `m` is rows×cols (-1 = any).
template <typename Derived>
inline void require_shape(const Eigen::DenseBase<Derived>& m, Eigen::Index rows, Eigen::Index cols,
                          const std::string& argument) {
  if ((rows >= 0 && m.rows() != rows) || (cols >= 0 && m.cols() != cols)) {
    std::ostringstream os;
    os << argument << ": expected shape (" << (rows >= 0 ? std::to_string(rows) : std::string("B")) << ", "
       << (cols >= 0 ? std::to_string(cols) : std::string("D")) << "), got (" << m.rows() << ", " << m.cols() << ")";
    throw std::invalid_argument(os.str());
  }
}

}  // namespace ea
