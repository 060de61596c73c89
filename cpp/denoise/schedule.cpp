#include "denoise/schedule.hpp"

#include <algorithm>
#include <cmath>

namespace ea::denoise {

namespace {
double sigmoid(double z) { return z >= 0 ? 1.0 / (1.0 + std::exp(-z)) : std::exp(z) / (1.0 + std::exp(z)); }
double cos_alpha_bar(double t) {
  const double c = std::cos((t + 0.008) / 1.008 * M_PI / 2.0);
  return c * c;
}
}  // namespace

BetaSchedule parse_beta_schedule(const std::string& beta_schedule) {
  if (beta_schedule == "linear") return BetaSchedule::Linear;
  if (beta_schedule == "squaredcos_cap_v2") return BetaSchedule::SquaredCosCapV2;
  throw std::invalid_argument("beta_schedule: expected 'linear' or 'squaredcos_cap_v2', got '" + beta_schedule + "'");
}

std::string to_string(BetaSchedule schedule) {
  return schedule == BetaSchedule::Linear ? "linear" : "squaredcos_cap_v2";
}

DiffusionSchedule::DiffusionSchedule(int num_train_steps, const std::string& beta_schedule, double beta_start,
                                     double beta_end)
    : DiffusionSchedule(num_train_steps, parse_beta_schedule(beta_schedule), beta_start, beta_end) {}

DiffusionSchedule::DiffusionSchedule(int num_train_steps, BetaSchedule beta_schedule, double beta_start,
                                     double beta_end)
    : beta_schedule_(beta_schedule), beta_start_(beta_start), beta_end_(beta_end) {
  require(num_train_steps >= 2, "num_train_steps", "expected at least 2 train steps, got " + std::to_string(num_train_steps));
  const int K = num_train_steps;
  betas_.resize(K);
  if (beta_schedule == BetaSchedule::Linear) {
    require(std::isfinite(beta_start) && beta_start > 0.0 && beta_start < 1.0, "beta_start",
            "expected 0 < beta_start < 1, got " + std::to_string(beta_start));
    require(std::isfinite(beta_end) && beta_end >= beta_start && beta_end < 1.0, "beta_end",
            "expected beta_start <= beta_end < 1, got " + std::to_string(beta_end));
    for (int k = 0; k < K; ++k) betas_[k] = beta_start + (beta_end - beta_start) * k / (K - 1);
  } else {
    for (int k = 0; k < K; ++k) {
      betas_[k] = std::min(1.0 - cos_alpha_bar(double(k + 1) / K) / cos_alpha_bar(double(k) / K), 0.999);
    }
  }
  alphas_.resize(K);
  alpha_bars_.resize(K);
  log_snr_.resize(K);
  double prod = 1.0;
  for (int k = 0; k < K; ++k) {
    alphas_[k] = 1.0 - betas_[k];
    prod *= alphas_[k];
    alpha_bars_[k] = prod;
    log_snr_[k] = std::log(prod) - std::log1p(-prod);
  }
  for (int k = 1; k < K; ++k) {
    require(log_snr_[k] < log_snr_[k - 1], "num_train_steps",
            "schedule is not strictly decreasing in SNR at level " + std::to_string(k));
  }
}

double DiffusionSchedule::alpha_bar(int k) const {
  check_level(k, "k", -1);
  return k < 0 ? 1.0 : alpha_bars_[k];
}

void DiffusionSchedule::check_level(int k, const std::string& argument, int lo) const {
  if (k < lo || k >= num_train_steps()) {
    throw std::invalid_argument(argument + ": expected a level in [" + std::to_string(lo) + ", " +
                                std::to_string(num_train_steps() - 1) + "], got " + std::to_string(k));
  }
}

LevelQuery DiffusionSchedule::level_for_time(double s) const {
  if (!(s >= 0.0 && s <= 1.0)) require(false, "s", "expected a finite FM time in [0, 1], got " + std::to_string(s));
  const int K = num_train_steps();
  LevelQuery q;
  if (s <= 0.0) return {double(K - 1), alpha_bars_[K - 1], true};
  if (s >= 1.0) return {0.0, alpha_bars_[0], true};
  const double lambda = 2.0 * (std::log(s) - std::log1p(-s));
  // Rounding tolerance so that level_for_time(time_for_level(end level)) is not reported as clamped.
  const double tol = 1e-10 * (1.0 + std::abs(lambda));
  if (lambda >= log_snr_[0]) return {0.0, alpha_bars_[0], lambda > log_snr_[0] + tol};
  if (lambda <= log_snr_[K - 1]) return {double(K - 1), alpha_bars_[K - 1], lambda < log_snr_[K - 1] - tol};
  // log_snr_ decreases: first index whose log-SNR is < lambda, so log_snr_[k] >= lambda > log_snr_[k+1].
  const auto it = std::upper_bound(log_snr_.begin(), log_snr_.end(), lambda, std::greater<double>());
  const int k1 = static_cast<int>(it - log_snr_.begin());
  const int k0 = k1 - 1;
  q.level = k0 + (log_snr_[k0] - lambda) / (log_snr_[k0] - log_snr_[k1]);
  q.alpha_bar = sigmoid(lambda);
  q.clamped = false;
  return q;
}

namespace {
double interpolated_log_snr(const std::vector<double>& log_snr, double level) {
  const int K = static_cast<int>(log_snr.size());
  if (!(level >= 0.0 && level <= K - 1)) {
    require(false, "level", "expected a level in [0, " + std::to_string(K - 1) + "], got " + std::to_string(level));
  }
  const int k0 = std::min(static_cast<int>(std::floor(level)), K - 2);
  const double f = level - k0;
  return (1.0 - f) * log_snr[k0] + f * log_snr[k0 + 1];
}
}  // namespace

double DiffusionSchedule::time_for_level(double level) const {
  return sigmoid(0.5 * interpolated_log_snr(log_snr_, level));
}

double DiffusionSchedule::alpha_bar_at(double level) const {
  return sigmoid(interpolated_log_snr(log_snr_, level));
}

}  // namespace ea::denoise
