#pragma once
/// Energy-aware denoising (docs/design.md §5, paper §3.5) with flow-Euler steps on any Field.
///
/// Algorithm 1 (adaptive): one field evaluation at s = 0 gives x1_hat_0 and E_0 = E_total(x1_hat_0);
///   K = adaptive_step_count(E_0) in [K_min, K_max]; then K uniform Euler steps (ds = 1/K) from the
///   same x_0, the first reusing that evaluation: K field evaluations, 1 energy evaluation.
/// Algorithm 2 (early stop): uniform grid s_k = k/K_max. At each k: evaluate the field at (x_k, s_k),
///   x1_hat_k = x_k + (1 - s_k) v_k, E_k = E_total(x1_hat_k); if (E_k < tau_low and k + 1 >= K_min)
///   or k = K_max - 1, return x1_hat_k (the final step of size 1 - s_k); else x_{k+1} = x_k + v_k / K_max.
/// K_min = 1 is the paper's algorithms; a larger K_min is the floor that a field needing several
/// steps to integrate accurately (a composed field, docs/design.md §5) can be given.
///   Stopping after evaluation k costs k + 1 field and k + 1 energy evaluations (<= K_max): O(K).
/// Steps are counted as Euler updates including the final one, so steps == field evaluations.
/// Rows of a batch are independent; rows that share s are evaluated together.
#include <cstdint>
#include <vector>

#include "denoise/field.hpp"
#include "energy/compositional.hpp"

namespace ea::energy {

struct EnergyAwareParams {
  double tau_low = 4.0;   ///< paper's scale; calibrate with calibrate_thresholds
  double tau_high = 10.0;
  int k_max = 5;
  int k_min = 1;  ///< fewest steps (Alg. 1: the count below tau_low; Alg. 2: earliest stop); 1 = paper
  /// Throws std::invalid_argument naming the offending field (tau finite, tau_low <= tau_high,
  /// k_max >= 1, 1 <= k_min <= k_max).
  void validate() const;
};

/// Algorithm 1's step count: k_min if E < tau_low; k_max if E > tau_high or E is not finite; otherwise
/// floor(k_min + (k_max - k_min) (E - tau_low) / (tau_high - tau_low) + 0.5) (round half up), clamped
/// to [k_min, k_max]; when tau_low == tau_high and E == tau_low, k_max.
int adaptive_step_count(double energy, const EnergyAwareParams& params);

/// Result of an energy-aware sampler, B rows.
struct EnergyAwareResult {
  RowMatrixXd x;                         ///< B×D final samples (internal)
  Eigen::VectorXi steps;                 ///< B, Euler updates taken (== field evaluations)
  Eigen::VectorXi field_evaluations;     ///< B
  Eigen::VectorXi energy_evaluations;    ///< B
  std::vector<std::vector<double>> energy_trace;  ///< per row, E_total at each energy evaluation
  /// Per row, n×9, one row per energy evaluation: [E_total, E_comp, E_coord, E_vel, E_acc, E_jerk,
  /// E_sync, E_ee, E_joint] (raw terms, before weighting).
  std::vector<RowMatrixXd> term_trace;
  /// Per row, (steps + 1)×D: x_0, the intermediate x_k, and the returned sample.
  std::vector<RowMatrixXd> trajectory;
  /// Per row, n×D: x1_hat of every field evaluation.
  std::vector<RowMatrixXd> x1_hat_trace;
  double wall_time_us = 0.0;             ///< wall time of the run (steady clock), microseconds
  int batched_field_calls = 0;           ///< Field::evaluate calls (each on a subset of rows)
};

/// Algorithm 1. x0: B×D (D = field.dim() = 20); cond: B×field.cond_dim(); energy_cond:
/// B×energy.cond_dim() (1 row broadcasts).
EnergyAwareResult sample_adaptive(const denoise::Field& field, const TotalEnergy& energy,
                                  const Eigen::Ref<const RowMatrixXd>& x0, const Eigen::Ref<const RowMatrixXd>& cond,
                                  const Eigen::Ref<const RowMatrixXd>& energy_cond, const EnergyAwareParams& params);

/// Algorithm 2 (arguments as sample_adaptive; tau_high unused).
EnergyAwareResult sample_early_stop(const denoise::Field& field, const TotalEnergy& energy,
                                    const Eigen::Ref<const RowMatrixXd>& x0, const Eigen::Ref<const RowMatrixXd>& cond,
                                    const Eigen::Ref<const RowMatrixXd>& energy_cond, const EnergyAwareParams& params);

/// Calibration output: thresholds and the initial-step energies they came from.
struct Calibration {
  double tau_low = 0.0, tau_high = 0.0;
  Eigen::VectorXd energies;  ///< N·samples_per_observation initial-step energies E_total(x1_hat(x_0, s=0))
};

/// Quantile with linear interpolation between order statistics (numpy's default "linear").
double quantile(Eigen::VectorXd values, double q);

/// Initial-step energies over N observations (cond: N×field.cond_dim(), energy_cond:
/// N×energy.cond_dim()), samples_per_observation noises each from std::mt19937_64(seed);
/// tau_low / tau_high = quantile(q_low), quantile(q_high) (defaults 0.5, 0.9).
Calibration calibrate_thresholds(const denoise::Field& field, const TotalEnergy& energy,
                                 const Eigen::Ref<const RowMatrixXd>& cond, const Eigen::Ref<const RowMatrixXd>& energy_cond,
                                 int samples_per_observation = 1, std::uint64_t seed = 0, double q_low = 0.5,
                                 double q_high = 0.9);

}  // namespace ea::energy
