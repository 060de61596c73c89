#include "denoise/sampler.hpp"

#include <chrono>
#include <cmath>

#include "denoise/steps_detail.hpp"

namespace ea::denoise {

namespace {
using Clock = std::chrono::steady_clock;
double elapsed_us(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}
void check_num_steps(int num_steps, int lo) {
  require(num_steps >= lo, "num_steps", "expected at least " + std::to_string(lo) + " step(s), got " + std::to_string(num_steps));
}
}  // namespace

TimestepSpacing parse_timestep_spacing(const std::string& timestep_spacing) {
  if (timestep_spacing == "trailing") return TimestepSpacing::Trailing;
  if (timestep_spacing == "leading") return TimestepSpacing::Leading;
  throw std::invalid_argument("timestep_spacing: expected 'trailing' or 'leading', got '" + timestep_spacing + "'");
}

std::string to_string(TimestepSpacing spacing) { return spacing == TimestepSpacing::Trailing ? "trailing" : "leading"; }

std::vector<int> vp_timesteps(int num_train_steps, int num_steps, TimestepSpacing spacing) {
  require(num_train_steps >= 2, "num_train_steps", "expected at least 2, got " + std::to_string(num_train_steps));
  require(num_steps >= 1 && num_steps <= num_train_steps, "num_steps",
          "expected 1 <= num_steps <= num_train_steps (" + std::to_string(num_train_steps) + "), got " +
              std::to_string(num_steps));
  std::vector<int> ts(num_steps);
  const double ratio = double(num_train_steps) / num_steps;
  const int int_ratio = num_train_steps / num_steps;
  for (int i = 0; i < num_steps; ++i) {
    ts[i] = spacing == TimestepSpacing::Trailing ? static_cast<int>(std::nearbyint(num_train_steps - i * ratio)) - 1
                                                 : (num_steps - 1 - i) * int_ratio;
  }
  return ts;
}

std::uint64_t step_noise_seed(std::uint64_t seed) {
  std::uint64_t z = (seed ^ 0x5851f42d4c957f2dULL) + 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

void fill_standard_normal(std::mt19937_64& rng, RowMatrixXd& out) {
  std::normal_distribution<double> normal(0.0, 1.0);
  double* p = out.data();
  for (Eigen::Index i = 0; i < out.size(); ++i) p[i] = normal(rng);
}

RowMatrixXd standard_normal(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
  require(rows >= 0, "rows", "expected >= 0, got " + std::to_string(rows));
  require(cols >= 0, "cols", "expected >= 0, got " + std::to_string(cols));
  std::mt19937_64 rng(seed);
  RowMatrixXd out(rows, cols);
  fill_standard_normal(rng, out);
  return out;
}

void check_sampler_inputs(const Field& field, const Eigen::Ref<const RowMatrixXd>& x0,
                          const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition) {
  require_shape(x0, -1, field.dim(), "x0");
  require(x0.rows() >= 1, "x0", "expected at least one row");
  require_finite(x0, "x0");
  if (use_condition) {
    check_condition(field, x0.rows(), cond);
    require_finite(cond, "cond");
  }
}

double evaluate_at_level(const Field& field, const DiffusionSchedule& schedule, int k,
                         const Eigen::Ref<const RowMatrixXd>& x_k, const Eigen::Ref<const RowMatrixXd>& cond,
                         bool use_condition, RowMatrixXd& x_s, FieldEval& out) {
  schedule.check_level(k, "k");
  const double ab = schedule.alpha_bars()[k];
  const double s = schedule.time_for_level(k);
  // Same scale either way inside the SNR range; pick the better-conditioned expression.
  const double scale = s >= 0.5 ? s / std::sqrt(ab) : (1.0 - s) / std::sqrt(1.0 - ab);
  x_s = x_k * scale;
  field.evaluate(x_s, s, cond, use_condition, out);
  return s;
}

namespace {
/// Velocity of `field` at (x, s) into ev.v, with the output shape checked.
void flow_velocity(const Field& field, const RowMatrixXd& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                   bool use_condition, FieldEval& ev) {
  field.evaluate(x, s, cond, use_condition, ev);
  if (ev.v.rows() != x.rows() || ev.v.cols() != x.cols()) require_shape(ev.v, x.rows(), x.cols(), "field output v");
}

/// Shared loop of the flow samplers: N uniform steps s_i = i/N; `advance(x, s_i, h)` moves x to
/// s_i + h and returns the field evaluations it made.
template <typename Advance>
SampleResult run_flow(const Field& field, const Eigen::Ref<const RowMatrixXd>& x0,
                      const Eigen::Ref<const RowMatrixXd>& cond, int num_steps, bool use_condition,
                      bool return_trajectory, Advance&& advance) {
  const auto t0 = Clock::now();
  check_sampler_inputs(field, x0, cond, use_condition);
  check_num_steps(num_steps, 1);
  SampleResult r;
  r.samples = x0;
  RowMatrixXd& x = r.samples;
  const double h = 1.0 / num_steps;
  int evaluations = 0;
  for (int i = 0; i < num_steps; ++i) {
    const double s = double(i) / num_steps;
    if (return_trajectory) {
      r.trajectory.push_back(x);
      r.trajectory_times.push_back(s);
    }
    evaluations += advance(x, s, h);
  }
  if (return_trajectory) {
    r.trajectory.push_back(x);
    r.trajectory_times.push_back(1.0);
  }
  r.stats.steps = num_steps;
  r.stats.field_evaluations = evaluations;
  r.stats.wall_time_us = elapsed_us(t0);
  return r;
}
}  // namespace

SampleResult sample_flow(const Field& field, const Eigen::Ref<const RowMatrixXd>& x0,
                         const Eigen::Ref<const RowMatrixXd>& cond, int num_steps, bool use_condition,
                         bool return_trajectory) {
  FieldEval ev;
  return run_flow(field, x0, cond, num_steps, use_condition, return_trajectory,
                  [&](RowMatrixXd& x, double s, double h) {
                    flow_velocity(field, x, s, cond, use_condition, ev);
                    x += h * ev.v;
                    return 1;
                  });
}

SampleResult sample_flow_midpoint(const Field& field, const Eigen::Ref<const RowMatrixXd>& x0,
                                  const Eigen::Ref<const RowMatrixXd>& cond, int num_steps, bool use_condition,
                                  bool return_trajectory) {
  FieldEval ev;
  RowMatrixXd x_mid;
  return run_flow(field, x0, cond, num_steps, use_condition, return_trajectory,
                  [&](RowMatrixXd& x, double s, double h) {
                    flow_velocity(field, x, s, cond, use_condition, ev);
                    x_mid = x + (0.5 * h) * ev.v;
                    flow_velocity(field, x_mid, s + 0.5 * h, cond, use_condition, ev);
                    x += h * ev.v;
                    return 2;
                  });
}

namespace {
/// Shared loop of the VP samplers: `update(i, k, k_prev, eps, x)` advances x from k to k_prev.
template <typename Update>
SampleResult run_vp(const Field& field, const DiffusionSchedule& schedule, const Eigen::Ref<const RowMatrixXd>& x0,
                    const Eigen::Ref<const RowMatrixXd>& cond, const std::vector<int>& ts, bool use_condition,
                    bool return_trajectory, Clock::time_point t0, Update&& update) {
  SampleResult r;
  r.samples = x0;
  RowMatrixXd& x = r.samples;
  RowMatrixXd x_s;
  FieldEval ev;
  const int n = static_cast<int>(ts.size());
  for (int i = 0; i < n; ++i) {
    const int k = ts[i], k_prev = i + 1 < n ? ts[i + 1] : -1;
    const double s = evaluate_at_level(field, schedule, k, x, cond, use_condition, x_s, ev);
    if (ev.eps_hat.rows() != x.rows() || ev.eps_hat.cols() != x.cols()) require_shape(ev.eps_hat, x.rows(), x.cols(), "field output eps_hat");
    if (return_trajectory) {
      r.trajectory.push_back(x_s);
      r.trajectory_times.push_back(s);
    }
    update(k, k_prev, ev.eps_hat, x);
  }
  if (return_trajectory) {
    r.trajectory.push_back(x);
    r.trajectory_times.push_back(1.0);
  }
  r.stats.steps = n;
  r.stats.field_evaluations = n;
  r.stats.wall_time_us = elapsed_us(t0);
  return r;
}
}  // namespace

SampleResult sample_ddim(const Field& field, const DiffusionSchedule& schedule, const Eigen::Ref<const RowMatrixXd>& x0,
                         const Eigen::Ref<const RowMatrixXd>& cond, int num_steps, double eta,
                         TimestepSpacing timestep_spacing, std::uint64_t seed, bool use_condition,
                         bool return_trajectory) {
  const auto t0 = Clock::now();
  check_sampler_inputs(field, x0, cond, use_condition);
  check_num_steps(num_steps, 1);
  require(std::isfinite(eta) && eta >= 0.0 && eta <= 1.0, "eta", "expected 0 <= eta <= 1, got " + std::to_string(eta));
  const std::vector<int> ts = vp_timesteps(schedule.num_train_steps(), num_steps, timestep_spacing);
  std::mt19937_64 rng(step_noise_seed(seed));
  RowMatrixXd noise(x0.rows(), x0.cols());
  return run_vp(field, schedule, x0, cond, ts, use_condition, return_trajectory, t0,
                [&](int k, int k_prev, const RowMatrixXd& eps, RowMatrixXd& x) {
                  const double sigma = detail::ddim_sigma_unchecked(schedule, k, k_prev, eta);
                  if (sigma > 0.0) fill_standard_normal(rng, noise);
                  const Eigen::Ref<const RowMatrixXd> noise_ref(noise);
                  detail::ddim_update(schedule, x, eps, k, k_prev, sigma, sigma > 0.0 ? &noise_ref : nullptr, x);
                });
}

SampleResult sample_ddpm(const Field& field, const DiffusionSchedule& schedule, const Eigen::Ref<const RowMatrixXd>& x0,
                         const Eigen::Ref<const RowMatrixXd>& cond, int num_steps, TimestepSpacing timestep_spacing,
                         std::uint64_t seed, bool clip_sample, bool use_condition, bool return_trajectory) {
  const auto t0 = Clock::now();
  check_sampler_inputs(field, x0, cond, use_condition);
  const int K = schedule.num_train_steps();
  require(num_steps >= 0 && num_steps <= K, "num_steps",
          "expected 0 (all train steps) or 1 <= num_steps <= " + std::to_string(K) + ", got " + std::to_string(num_steps));
  const std::vector<int> ts = vp_timesteps(K, num_steps == 0 ? K : num_steps, timestep_spacing);
  std::mt19937_64 rng(step_noise_seed(seed));
  RowMatrixXd noise(x0.rows(), x0.cols());
  return run_vp(field, schedule, x0, cond, ts, use_condition, return_trajectory, t0,
                [&](int k, int k_prev, const RowMatrixXd& eps, RowMatrixXd& x) {
                  const double sigma = detail::ddpm_sigma_unchecked(schedule, k, k_prev);
                  if (sigma > 0.0) fill_standard_normal(rng, noise);
                  const Eigen::Ref<const RowMatrixXd> noise_ref(noise);
                  detail::ddpm_update(schedule, x, eps, k, k_prev, sigma, clip_sample,
                                      sigma > 0.0 ? &noise_ref : nullptr, x);
                });
}

}  // namespace ea::denoise
