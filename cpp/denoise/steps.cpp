#include "denoise/steps.hpp"

#include <cmath>

#include "denoise/field.hpp"
#include "denoise/steps_detail.hpp"

namespace ea::denoise {

namespace {
void check_pair(const Eigen::Ref<const RowMatrixXd>& x, const Eigen::Ref<const RowMatrixXd>& other,
                const char* x_name, const char* other_name) {
  require_finite(x, x_name);
  require_shape(other, x.rows(), x.cols(), other_name);
  require_finite(other, other_name);
}

void check_noise(const Eigen::Ref<const RowMatrixXd>& x, const Eigen::Ref<const RowMatrixXd>& noise, double sigma) {
  if (sigma == 0.0 && noise.size() == 0) return;
  if (noise.size() == 0) {
    require(false, "noise", "required (shape (" + std::to_string(x.rows()) + ", " + std::to_string(x.cols()) +
                                ")) for a stochastic step, got an empty array");
  }
  require_shape(noise, x.rows(), x.cols(), "noise");
  require_finite(noise, "noise");
}
}  // namespace

RowMatrixXd flow_euler_step(const Eigen::Ref<const RowMatrixXd>& x, const Eigen::Ref<const RowMatrixXd>& v,
                            double s, double ds) {
  check_pair(x, v, "x", "v");
  require_time(s);
  require(std::isfinite(ds) && ds >= -s && s + ds <= 1.0 + 1e-12, "ds",
          "expected s + ds in [0, 1], got s = " + std::to_string(s) + ", ds = " + std::to_string(ds));
  return x + ds * v;
}

double ddim_sigma(const DiffusionSchedule& schedule, int k, int k_prev, double eta) {
  schedule.check_level(k, "k");
  schedule.check_level(k_prev, "k_prev", -1);
  require(k_prev < k, "k_prev", "expected k_prev < k, got k_prev = " + std::to_string(k_prev) + ", k = " + std::to_string(k));
  require(std::isfinite(eta) && eta >= 0.0, "eta", "expected eta >= 0, got " + std::to_string(eta));
  const double sigma = detail::ddim_sigma_unchecked(schedule, k, k_prev, eta);
  const double ab_prev = schedule.alpha_bar(k_prev);
  require(sigma * sigma <= (1.0 - ab_prev) * (1.0 + 1e-12), "eta",
          "too large for the step " + std::to_string(k) + " -> " + std::to_string(k_prev) +
              " (sigma^2 > 1 - alpha_bar_prev); eta <= 1 is always valid");
  return sigma;
}

RowMatrixXd ddim_step(const DiffusionSchedule& schedule, const Eigen::Ref<const RowMatrixXd>& x_t,
                      const Eigen::Ref<const RowMatrixXd>& eps, int k, int k_prev, double eta,
                      const Eigen::Ref<const RowMatrixXd>& noise) {
  check_pair(x_t, eps, "x_t", "eps");
  const double sigma = ddim_sigma(schedule, k, k_prev, eta);
  check_noise(x_t, noise, sigma);
  RowMatrixXd out(x_t.rows(), x_t.cols());
  detail::ddim_update(schedule, x_t, eps, k, k_prev, sigma, sigma > 0.0 ? &noise : nullptr, out);
  return out;
}

double ddpm_sigma(const DiffusionSchedule& schedule, int k, int k_prev) {
  schedule.check_level(k, "k");
  schedule.check_level(k_prev, "k_prev", -1);
  require(k_prev < k, "k_prev", "expected k_prev < k, got k_prev = " + std::to_string(k_prev) + ", k = " + std::to_string(k));
  return detail::ddpm_sigma_unchecked(schedule, k, k_prev);
}

RowMatrixXd ddpm_step(const DiffusionSchedule& schedule, const Eigen::Ref<const RowMatrixXd>& x_t,
                      const Eigen::Ref<const RowMatrixXd>& eps, int k, const Eigen::Ref<const RowMatrixXd>& noise,
                      bool clip_sample, std::optional<int> k_prev) {
  check_pair(x_t, eps, "x_t", "eps");
  schedule.check_level(k, "k");
  const int kp = k_prev.value_or(k - 1);
  const double sigma = ddpm_sigma(schedule, k, kp);
  check_noise(x_t, noise, sigma);
  RowMatrixXd out(x_t.rows(), x_t.cols());
  detail::ddpm_update(schedule, x_t, eps, k, kp, sigma, clip_sample, sigma > 0.0 ? &noise : nullptr, out);
  return out;
}

}  // namespace ea::denoise
