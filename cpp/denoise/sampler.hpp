#pragma once
/// Batched, seeded samplers over any Field (flow Euler, DDIM, DDPM ancestral).
///
/// Every sampler starts from x0 (B×D initial noise; use standard_normal() for a seeded draw) and
/// returns the samples in the data frame (s = 1). VP samplers (DDIM, DDPM) run on the level
/// grid of a DiffusionSchedule and query the field in the common frame: at level k the field is
/// evaluated at s_k = schedule.time_for_level(k) on x_s = x_k (1-s_k)/sqrt(1-ab_k), and its
/// eps_hat drives the native update, so flow fields run in DDIM/DDPM samplers and diffusion
/// fields (whose native level round-trips exactly) in the flow sampler.
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "denoise/field.hpp"
#include "denoise/schedule.hpp"

namespace ea::denoise {

/// Counters of one sampler run.
struct SampleStats {
  int steps = 0;              ///< integration / denoising steps taken
  int field_evaluations = 0;  ///< calls of the top-level Field::evaluate
  double wall_time_us = 0.0;  ///< wall time of the run (steady clock), microseconds
};

/// Result of a sampler run.
struct SampleResult {
  RowMatrixXd samples;                  ///< B×D, data frame (s = 1)
  SampleStats stats;
  /// When recorded: the state in the common frame (x_s, B×D) before every step and after the
  /// last one (steps + 1 entries), and the FM time of each entry.
  std::vector<RowMatrixXd> trajectory;
  std::vector<double> trajectory_times;
};

/// Timestep spacing of strided VP samplers (as in diffusers).
enum class TimestepSpacing {
  Trailing,  ///< k_i = round(K - i K/N) - 1: starts at the noisiest level K-1 (default)
  Leading,   ///< k_i = (N-1-i) * floor(K/N): starts at (N-1) floor(K/N), ends at 0
};
/// Parses "trailing" | "leading"; throws std::invalid_argument naming `timestep_spacing`.
TimestepSpacing parse_timestep_spacing(const std::string& timestep_spacing);
std::string to_string(TimestepSpacing spacing);

/// Decreasing level sequence of N steps on K train levels (1 ≤ N ≤ K). Step i goes from k_i to
/// k_{i+1} (the next entry; -1, i.e. alpha_bar = 1, after the last).
std::vector<int> vp_timesteps(int num_train_steps, int num_steps, TimestepSpacing spacing);

/// Seed of the per-step noise stream of the VP samplers: splitmix64(seed ^ 0x5851f42d4c957f2d), so
/// that it is independent of standard_normal(.., seed) used for x0 with the same seed.
std::uint64_t step_noise_seed(std::uint64_t seed);

/// rows×cols i.i.d. N(0,1) from std::mt19937_64(seed) + std::normal_distribution (row-major order).
RowMatrixXd standard_normal(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed);
/// Fill `out` (already sized) with N(0,1) draws from `rng`.
void fill_standard_normal(std::mt19937_64& rng, RowMatrixXd& out);

/// Flow-matching Euler: N uniform steps s_i = i/N, x ← x + (1/N) v(x, s_i). x0: B×dim noise;
/// cond: B×cond_dim (may have 0 rows when !use_condition). N field evaluations.
SampleResult sample_flow(const Field& field, const Eigen::Ref<const RowMatrixXd>& x0,
                         const Eigen::Ref<const RowMatrixXd>& cond, int num_steps, bool use_condition = true,
                         bool return_trajectory = false);

/// Flow-matching explicit midpoint (second order): N uniform steps of size h = 1/N,
/// x ← x + h v(x + (h/2) v(x, s_i), s_i + h/2). Never evaluates at s = 1. 2N field evaluations;
/// trajectory as sample_flow (the states at s_i).
SampleResult sample_flow_midpoint(const Field& field, const Eigen::Ref<const RowMatrixXd>& x0,
                                  const Eigen::Ref<const RowMatrixXd>& cond, int num_steps, bool use_condition = true,
                                  bool return_trajectory = false);

/// DDIM (Song et al. 2021) with N steps on vp_timesteps(K, N, timestep_spacing); eta ≥ 0
/// (0 deterministic, 1 DDPM-like); the final step goes to alpha_bar = 1 (returns x0_hat).
/// Per-step noise (eta > 0) comes from std::mt19937_64(step_noise_seed(seed)). N field evaluations.
SampleResult sample_ddim(const Field& field, const DiffusionSchedule& schedule, const Eigen::Ref<const RowMatrixXd>& x0,
                         const Eigen::Ref<const RowMatrixXd>& cond, int num_steps, double eta = 0.0,
                         TimestepSpacing timestep_spacing = TimestepSpacing::Trailing, std::uint64_t seed = 0,
                         bool use_condition = true, bool return_trajectory = false);

/// DDPM ancestral (Ho et al. 2020, "fixed_small" variance): num_steps = 0 or K runs every train
/// level K-1..0; 1 ≤ num_steps < K runs the strided subset vp_timesteps(K, N, timestep_spacing)
/// with the posterior between consecutive levels. No noise at the final step. Per-step noise
/// from std::mt19937_64(step_noise_seed(seed)). One field evaluation per step.
SampleResult sample_ddpm(const Field& field, const DiffusionSchedule& schedule, const Eigen::Ref<const RowMatrixXd>& x0,
                         const Eigen::Ref<const RowMatrixXd>& cond, int num_steps = 0,
                         TimestepSpacing timestep_spacing = TimestepSpacing::Trailing, std::uint64_t seed = 0,
                         bool clip_sample = false, bool use_condition = true, bool return_trajectory = false);

/// Checks x0 (B×dim, finite) and cond (B×cond_dim when use_condition) for `field`; throws
/// std::invalid_argument naming "x0" / "cond". Reusable by other samplers.
void check_sampler_inputs(const Field& field, const Eigen::Ref<const RowMatrixXd>& x0,
                          const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition);

/// Evaluate `field` at VP level k (common frame): s_k = time_for_level(k), x_s = x_k (1-s_k)/sqrt(1-ab_k).
/// `x_s` is scratch (resized); out holds the common-frame outputs (eps_hat is the VP noise
/// estimate). Returns s_k.
double evaluate_at_level(const Field& field, const DiffusionSchedule& schedule, int k,
                       const Eigen::Ref<const RowMatrixXd>& x_k, const Eigen::Ref<const RowMatrixXd>& cond,
                       bool use_condition, RowMatrixXd& x_s, FieldEval& out);

}  // namespace ea::denoise
