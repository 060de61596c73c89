#pragma once
/// Single denoising steps with the random noise passed in (docs/design.md §2), batched B×D.
#include <optional>

#include "denoise/schedule.hpp"

namespace ea::denoise {

/// Flow-matching Euler step: x + ds * v. x, v: B×D; returns B×D.
RowMatrixXd flow_euler_step(const Eigen::Ref<const RowMatrixXd>& x, const Eigen::Ref<const RowMatrixXd>& v,
                            double s, double ds);

/// Standard deviation of the DDIM step k → k_prev (Song et al. 2021 eq. 16):
/// sigma = eta * sqrt((1-ab_prev)/(1-ab_k)) * sqrt(1 - ab_k/ab_prev); k_prev = -1 uses ab_prev = 1.
double ddim_sigma(const DiffusionSchedule& schedule, int k, int k_prev, double eta);

/// DDIM step (Song et al. 2021 eq. 12) from level k to k_prev < k (k_prev = -1: final step to
/// alpha_bar = 1): x0 = (x_t - sqrt(1-ab_k) eps)/sqrt(ab_k),
/// x_prev = sqrt(ab_prev) x0 + sqrt(1 - ab_prev - sigma^2) eps + sigma * noise, sigma = ddim_sigma().
/// x_t, eps, noise: B×D (noise may be 0×0 when sigma = 0); eta ≥ 0.
RowMatrixXd ddim_step(const DiffusionSchedule& schedule, const Eigen::Ref<const RowMatrixXd>& x_t,
                      const Eigen::Ref<const RowMatrixXd>& eps, int k, int k_prev, double eta,
                      const Eigen::Ref<const RowMatrixXd>& noise);

/// Standard deviation of the DDPM step k → k_prev ("fixed_small" = posterior variance):
/// sqrt((1-ab_prev)/(1-ab_k) * beta), beta = 1 - ab_k/ab_prev (= beta_k when k_prev = k-1).
double ddpm_sigma(const DiffusionSchedule& schedule, int k, int k_prev);

/// DDPM ancestral step (Ho et al. 2020): posterior mean of q(x_prev | x_t, x0_hat)
///   mu = sqrt(ab_prev) beta/(1-ab_k) x0 + sqrt(alpha)(1-ab_prev)/(1-ab_k) x_t,
///   alpha = ab_k/ab_prev, beta = 1 - alpha, x0 = (x_t - sqrt(1-ab_k) eps)/sqrt(ab_k)
///   (clipped to [-1, 1] when clip_sample), plus ddpm_sigma() * noise.
/// k_prev defaults to k-1 (all train steps); a strided sampler passes its previous level; -1 is
/// the clean end (alpha_bar = 1, no noise, so no noise is added at k = 0).
/// x_t, eps, noise: B×D (noise may be 0×0 when the step adds none).
RowMatrixXd ddpm_step(const DiffusionSchedule& schedule, const Eigen::Ref<const RowMatrixXd>& x_t,
                      const Eigen::Ref<const RowMatrixXd>& eps, int k,
                      const Eigen::Ref<const RowMatrixXd>& noise, bool clip_sample = false,
                      std::optional<int> k_prev = std::nullopt);

}  // namespace ea::denoise
