#pragma once
/// Unchecked step kernels shared by the step functions and the samplers (internal).
#include <cmath>

#include "denoise/schedule.hpp"

namespace ea::denoise::detail {

inline double ddim_sigma_unchecked(const DiffusionSchedule& schedule, int k, int k_prev, double eta) {
  const double ab = schedule.alpha_bars()[k];
  const double ab_prev = k_prev < 0 ? 1.0 : schedule.alpha_bars()[k_prev];
  const double var = (1.0 - ab_prev) / (1.0 - ab) * (1.0 - ab / ab_prev);
  return eta * std::sqrt(std::max(var, 0.0));
}

inline double ddpm_sigma_unchecked(const DiffusionSchedule& schedule, int k, int k_prev) {
  const double ab = schedule.alpha_bars()[k];
  const double ab_prev = k_prev < 0 ? 1.0 : schedule.alpha_bars()[k_prev];
  const double beta = 1.0 - ab / ab_prev;
  return std::sqrt(std::max((1.0 - ab_prev) / (1.0 - ab) * beta, 0.0));
}

/// out = DDIM update (out may alias x_t; no allocation). noise may be null when sigma = 0.
template <typename Out>
void ddim_update(const DiffusionSchedule& schedule, const Eigen::Ref<const RowMatrixXd>& x_t,
                 const Eigen::Ref<const RowMatrixXd>& eps, int k, int k_prev, double sigma,
                 const Eigen::Ref<const RowMatrixXd>* noise, Out& out) {
  const double ab = schedule.alpha_bars()[k];
  const double ab_prev = k_prev < 0 ? 1.0 : schedule.alpha_bars()[k_prev];
  const double c_x0 = std::sqrt(ab_prev) / std::sqrt(ab);      // x0 = (x_t - sqrt(1-ab) eps)/sqrt(ab)
  const double c_dir = std::sqrt(std::max(1.0 - ab_prev - sigma * sigma, 0.0));
  const double c_eps = c_dir - c_x0 * std::sqrt(1.0 - ab);
  if (noise && sigma > 0.0) {
    out = c_x0 * x_t + c_eps * eps + sigma * (*noise);
  } else {
    out = c_x0 * x_t + c_eps * eps;
  }
}

/// out = DDPM posterior-mean update (+ sigma noise); out may alias x_t; no allocation.
template <typename Out>
void ddpm_update(const DiffusionSchedule& schedule, const Eigen::Ref<const RowMatrixXd>& x_t,
                 const Eigen::Ref<const RowMatrixXd>& eps, int k, int k_prev, double sigma, bool clip_sample,
                 const Eigen::Ref<const RowMatrixXd>* noise, Out& out) {
  const double ab = schedule.alpha_bars()[k];
  const double ab_prev = k_prev < 0 ? 1.0 : schedule.alpha_bars()[k_prev];
  const double alpha = ab / ab_prev;
  const double beta = 1.0 - alpha;
  const double c0 = std::sqrt(ab_prev) * beta / (1.0 - ab);
  const double ct = std::sqrt(alpha) * (1.0 - ab_prev) / (1.0 - ab);
  const double inv_sa = 1.0 / std::sqrt(ab), sn = std::sqrt(1.0 - ab);
  if (clip_sample) {
    // x0 clipped to [-1, 1] elementwise, then the posterior mean.
    out = c0 * ((x_t - sn * eps) * inv_sa).cwiseMax(-1.0).cwiseMin(1.0) + ct * x_t;
  } else {
    out = c0 * ((x_t - sn * eps) * inv_sa) + ct * x_t;
  }
  if (noise && sigma > 0.0) out += sigma * (*noise);
}

}  // namespace ea::denoise::detail
