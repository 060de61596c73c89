#pragma once
/// VP (DDPM/DDIM) noise schedules and the continuous common-frame mapping of docs/design.md §2.
#include <string>
#include <vector>

#include "common/types.hpp"

namespace ea::denoise {

/// Beta schedule family.
enum class BetaSchedule {
  Linear,           ///< beta_k = linspace(beta_start, beta_end, K) (Ho et al. 2020)
  SquaredCosCapV2,  ///< improved DDPM (Nichol & Dhariwal 2021) / diffusers "squaredcos_cap_v2"
};

/// Parses "linear" | "squaredcos_cap_v2"; throws std::invalid_argument naming `beta_schedule`.
BetaSchedule parse_beta_schedule(const std::string& beta_schedule);
std::string to_string(BetaSchedule schedule);

/// Where an FM time s lands on a VP schedule (see DiffusionSchedule::level_for_time).
struct LevelQuery {
  double level = 0.0;       ///< continuous train level in [0, K-1]
  double alpha_bar = 1.0;   ///< alpha_bar at that level (sigmoid of the interpolated log-SNR)
  bool clamped = false;     ///< s lay outside the schedule's SNR range and was clamped to an end level
};

/// Discrete VP schedule over K train levels k = 0..K-1 (k = 0 least noise).
/// x_k = sqrt(alpha_bar_k) x0 + sqrt(1 - alpha_bar_k) eps, alpha_bar_k = prod_{j<=k} (1 - beta_j).
///
/// Common frame (docs/design.md §2): FM time s and VP level k describe the same noisy point when their
/// signal-to-noise ratios agree, sqrt(ab)/sqrt(1-ab) = s/(1-s), i.e. log-SNR
/// lambda = log(ab/(1-ab)) = 2 log(s/(1-s)); then x_k = x_s * sqrt(ab)/s = x_s * sqrt(1-ab)/(1-s).
/// Between integer levels the continuous level interpolates lambda linearly, so at a continuous
/// level alpha_bar = sigmoid(lambda) exactly matches s. Times outside the schedule's SNR range
/// [lambda_{K-1}, lambda_0] (s < time_for_level(K-1) or s > time_for_level(0), in particular
/// s = 0 and s = 1) clamp to level K-1 resp. 0 with that level's alpha_bar (`clamped` = true).
class DiffusionSchedule {
 public:
  /// num_train_steps K ≥ 2; linear: 0 < beta_start ≤ beta_end < 1. squaredcos_cap_v2 ignores
  /// beta_start/beta_end: beta_k = min(1 - f((k+1)/K)/f(k/K), 0.999),
  /// f(t) = cos^2((t + 0.008)/1.008 * pi/2).
  DiffusionSchedule(int num_train_steps, BetaSchedule beta_schedule = BetaSchedule::Linear,
                    double beta_start = 1e-4, double beta_end = 0.02);
  /// Same, with the schedule named ("linear" | "squaredcos_cap_v2").
  DiffusionSchedule(int num_train_steps, const std::string& beta_schedule, double beta_start = 1e-4,
                    double beta_end = 0.02);

  int num_train_steps() const { return static_cast<int>(betas_.size()); }
  BetaSchedule beta_schedule() const { return beta_schedule_; }
  double beta_start() const { return beta_start_; }
  double beta_end() const { return beta_end_; }
  const std::vector<double>& betas() const { return betas_; }
  const std::vector<double>& alphas() const { return alphas_; }          ///< 1 - beta_k
  const std::vector<double>& alpha_bars() const { return alpha_bars_; }  ///< cumulative products
  const std::vector<double>& log_snr() const { return log_snr_; }        ///< log(ab/(1-ab)), decreasing

  /// alpha_bar at integer level k ∈ [-1, K-1]; k = -1 is the clean end, alpha_bar = 1.
  double alpha_bar(int k) const;
  /// Throws std::invalid_argument "<argument>: ..." unless lo ≤ k ≤ K-1.
  void check_level(int k, const std::string& argument, int lo = 0) const;

  /// Continuous level matching FM time s ∈ [0, 1] (clamped outside the SNR range, see above).
  LevelQuery level_for_time(double s) const;
  /// FM time whose SNR equals the continuous level's: s = sqrt(ab)/(sqrt(ab) + sqrt(1-ab)),
  /// level ∈ [0, K-1] (interpolated log-SNR). Inverse of level_for_time inside the range.
  double time_for_level(double level) const;
  /// alpha_bar at a continuous level ∈ [0, K-1] (sigmoid of the interpolated log-SNR).
  double alpha_bar_at(double level) const;

 private:
  BetaSchedule beta_schedule_;
  double beta_start_, beta_end_;
  std::vector<double> betas_, alphas_, alpha_bars_, log_snr_;
};

}  // namespace ea::denoise
