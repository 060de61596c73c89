#include "energy/energy_aware.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

#include "denoise/sampler.hpp"

namespace ea::energy {

using denoise::Field;
using denoise::FieldEval;

namespace {

using Clock = std::chrono::steady_clock;
constexpr int kTraceCols = 3 + kNumTerms;

void check_inputs(const Field& field, const TotalEnergy& energy, const Eigen::Ref<const RowMatrixXd>& x0,
                  const Eigen::Ref<const RowMatrixXd>& cond, const Eigen::Ref<const RowMatrixXd>& energy_cond) {
  require(field.dim() == 2 * energy::kInternalDim, "field",
          "expected a 20-D bimanual field, got dim " + std::to_string(field.dim()));
  denoise::check_sampler_inputs(field, x0, cond, true);
  require(energy_cond.rows() == 1 || energy_cond.rows() == x0.rows(), "energy_cond",
          "expected 1 or " + std::to_string(x0.rows()) + " rows, got " + std::to_string(energy_cond.rows()));
  require_shape(energy_cond, energy_cond.rows(), energy.cond_dim(), "energy_cond");
  require_finite(energy_cond, "energy_cond");
}

RowMatrixXd gather_rows(const Eigen::Ref<const RowMatrixXd>& m, const std::vector<Eigen::Index>& rows) {
  RowMatrixXd out(static_cast<Eigen::Index>(rows.size()), m.cols());
  for (std::size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = m.row(rows[i]);
  return out;
}

/// energy_cond rows of `rows` (or the broadcast single row).
RowMatrixXd gather_energy_cond(const Eigen::Ref<const RowMatrixXd>& energy_cond, const std::vector<Eigen::Index>& rows) {
  if (energy_cond.rows() == 1) return energy_cond;
  return gather_rows(energy_cond, rows);
}

Eigen::Matrix<double, 1, kTraceCols> trace_row(const energy::TotalEval& te, Eigen::Index r) {
  Eigen::Matrix<double, 1, kTraceCols> row;
  row << te.total[r], te.comp[r], te.coord[r], te.terms.row(r);
  return row;
}

void append_row(RowMatrixXd& m, const Eigen::Ref<const Eigen::RowVectorXd>& row) {
  m.conservativeResize(m.rows() + 1, row.size());
  m.row(m.rows() - 1) = row;
}

EnergyAwareResult init_result(Eigen::Index B, Eigen::Index D) {
  EnergyAwareResult r;
  r.x.resize(B, D);
  r.steps = Eigen::VectorXi::Zero(B);
  r.field_evaluations = Eigen::VectorXi::Zero(B);
  r.energy_evaluations = Eigen::VectorXi::Zero(B);
  r.energy_trace.assign(B, {});
  r.term_trace.assign(B, RowMatrixXd(0, kTraceCols));
  r.trajectory.assign(B, RowMatrixXd(0, D));
  r.x1_hat_trace.assign(B, RowMatrixXd(0, D));
  return r;
}

}  // namespace

void EnergyAwareParams::validate() const {
  require(std::isfinite(tau_low), "tau_low", "expected a finite value, got " + std::to_string(tau_low));
  require(std::isfinite(tau_high), "tau_high", "expected a finite value, got " + std::to_string(tau_high));
  require(tau_low <= tau_high, "tau_high",
          "expected tau_high >= tau_low (" + std::to_string(tau_low) + "), got " + std::to_string(tau_high));
  require(k_max >= 1, "k_max", "expected >= 1, got " + std::to_string(k_max));
  require(k_min >= 1 && k_min <= k_max, "k_min",
          "expected 1 <= k_min <= k_max (" + std::to_string(k_max) + "), got " + std::to_string(k_min));
}

int adaptive_step_count(double energy, const EnergyAwareParams& params) {
  if (!std::isfinite(energy)) return params.k_max;
  if (energy < params.tau_low) return params.k_min;
  if (energy > params.tau_high || params.tau_high == params.tau_low) return params.k_max;
  const double u = (energy - params.tau_low) / (params.tau_high - params.tau_low);
  const int k = static_cast<int>(std::floor(params.k_min + (params.k_max - params.k_min) * u + 0.5));
  return std::clamp(k, params.k_min, params.k_max);
}

EnergyAwareResult sample_adaptive(const Field& field, const TotalEnergy& energy,
                                  const Eigen::Ref<const RowMatrixXd>& x0, const Eigen::Ref<const RowMatrixXd>& cond,
                                  const Eigen::Ref<const RowMatrixXd>& energy_cond, const EnergyAwareParams& params) {
  params.validate();
  check_inputs(field, energy, x0, cond, energy_cond);
  const auto t_start = Clock::now();
  const Eigen::Index B = x0.rows(), D = x0.cols();
  EnergyAwareResult r = init_result(B, D);

  FieldEval ev;
  field.evaluate(x0, 0.0, cond, true, ev);
  r.batched_field_calls = 1;
  energy::TotalEval te;
  energy.evaluate(ev.x1_hat, energy_cond, te);

  std::map<int, std::vector<Eigen::Index>> groups;  // K -> rows
  for (Eigen::Index b = 0; b < B; ++b) {
    const int K = adaptive_step_count(te.total[b], params);
    r.steps[b] = K;
    r.field_evaluations[b] = K;
    r.energy_evaluations[b] = 1;
    r.energy_trace[b].push_back(te.total[b]);
    append_row(r.term_trace[b], trace_row(te, b));
    append_row(r.x1_hat_trace[b], ev.x1_hat.row(b));
    append_row(r.trajectory[b], x0.row(b));
    // First Euler step reuses the s = 0 evaluation.
    r.x.row(b) = x0.row(b) + (1.0 / K) * ev.v.row(b);
    append_row(r.trajectory[b], r.x.row(b));
    if (K > 1) groups[K].push_back(b);
  }
  for (const auto& [K, rows] : groups) {
    RowMatrixXd x = gather_rows(r.x, rows);
    const RowMatrixXd c = gather_rows(cond, rows);
    const double ds = 1.0 / K;
    for (int k = 1; k < K; ++k) {
      field.evaluate(x, static_cast<double>(k) / K, c, true, ev);
      ++r.batched_field_calls;
      x += ds * ev.v;
      for (std::size_t i = 0; i < rows.size(); ++i) {
        const Eigen::Index b = rows[i], ii = static_cast<Eigen::Index>(i);
        append_row(r.x1_hat_trace[b], ev.x1_hat.row(ii));
        append_row(r.trajectory[b], x.row(ii));
      }
    }
    for (std::size_t i = 0; i < rows.size(); ++i) r.x.row(rows[i]) = x.row(static_cast<Eigen::Index>(i));
  }
  r.wall_time_us = std::chrono::duration<double, std::micro>(Clock::now() - t_start).count();
  return r;
}

EnergyAwareResult sample_early_stop(const Field& field, const TotalEnergy& energy,
                                    const Eigen::Ref<const RowMatrixXd>& x0, const Eigen::Ref<const RowMatrixXd>& cond,
                                    const Eigen::Ref<const RowMatrixXd>& energy_cond, const EnergyAwareParams& params) {
  params.validate();
  check_inputs(field, energy, x0, cond, energy_cond);
  const auto t_start = Clock::now();
  const Eigen::Index B = x0.rows(), D = x0.cols();
  const int K = params.k_max;
  EnergyAwareResult r = init_result(B, D);

  std::vector<Eigen::Index> active(static_cast<std::size_t>(B));
  for (Eigen::Index b = 0; b < B; ++b) {
    active[static_cast<std::size_t>(b)] = b;
    append_row(r.trajectory[b], x0.row(b));
  }
  RowMatrixXd x = x0;  // rows follow `active`
  RowMatrixXd c = cond;
  FieldEval ev;
  energy::TotalEval te;
  for (int k = 0; k < K && !active.empty(); ++k) {
    const double s = static_cast<double>(k) / K;
    field.evaluate(x, s, c, true, ev);
    ++r.batched_field_calls;
    energy.evaluate(ev.x1_hat, gather_energy_cond(energy_cond, active), te);
    std::vector<Eigen::Index> keep;
    std::vector<Eigen::Index> keep_local;
    for (std::size_t i = 0; i < active.size(); ++i) {
      const Eigen::Index b = active[i], ii = static_cast<Eigen::Index>(i);
      r.field_evaluations[b] += 1;
      r.energy_evaluations[b] += 1;
      r.energy_trace[b].push_back(te.total[ii]);
      append_row(r.term_trace[b], trace_row(te, ii));
      append_row(r.x1_hat_trace[b], ev.x1_hat.row(ii));
      if ((te.total[ii] < params.tau_low && k + 1 >= params.k_min) || k == K - 1) {
        r.x.row(b) = ev.x1_hat.row(ii);
        r.steps[b] = k + 1;
        append_row(r.trajectory[b], ev.x1_hat.row(ii));
      } else {
        keep.push_back(b);
        keep_local.push_back(ii);
      }
    }
    if (keep.empty()) break;
    RowMatrixXd x_next(static_cast<Eigen::Index>(keep.size()), D);
    for (std::size_t i = 0; i < keep.size(); ++i) {
      const Eigen::Index ii = keep_local[i];
      x_next.row(static_cast<Eigen::Index>(i)) = x.row(ii) + (1.0 / K) * ev.v.row(ii);
      append_row(r.trajectory[keep[i]], x_next.row(static_cast<Eigen::Index>(i)));
    }
    if (keep.size() != active.size()) c = gather_rows(c, keep_local);
    x = std::move(x_next);
    active = std::move(keep);
  }
  r.wall_time_us = std::chrono::duration<double, std::micro>(Clock::now() - t_start).count();
  return r;
}

double quantile(Eigen::VectorXd values, double q) {
  require(values.size() >= 1, "values", "expected at least one value");
  require_finite(values, "values");
  require(q >= 0.0 && q <= 1.0, "q", "expected a quantile in [0, 1], got " + std::to_string(q));
  std::sort(values.data(), values.data() + values.size());
  const double pos = q * static_cast<double>(values.size() - 1);
  const Eigen::Index lo = static_cast<Eigen::Index>(std::floor(pos));
  const Eigen::Index hi = std::min<Eigen::Index>(lo + 1, values.size() - 1);
  return values[lo] + (pos - static_cast<double>(lo)) * (values[hi] - values[lo]);
}

Calibration calibrate_thresholds(const Field& field, const TotalEnergy& energy,
                                 const Eigen::Ref<const RowMatrixXd>& cond, const Eigen::Ref<const RowMatrixXd>& energy_cond,
                                 int samples_per_observation, std::uint64_t seed, double q_low, double q_high) {
  require(samples_per_observation >= 1, "samples_per_observation",
          "expected >= 1, got " + std::to_string(samples_per_observation));
  require(q_low >= 0.0 && q_low <= 1.0, "q_low", "expected a quantile in [0, 1], got " + std::to_string(q_low));
  require(q_high >= q_low && q_high <= 1.0, "q_high",
          "expected a quantile in [q_low, 1], got " + std::to_string(q_high));
  require(field.dim() == 2 * energy::kInternalDim, "field",
          "expected a 20-D bimanual field, got dim " + std::to_string(field.dim()));
  require_shape(cond, -1, field.cond_dim(), "cond");
  require(cond.rows() >= 1, "cond", "expected at least one observation");
  require_finite(cond, "cond");
  const Eigen::Index N = cond.rows(), S = samples_per_observation;
  require(energy_cond.rows() == 1 || energy_cond.rows() == N, "energy_cond",
          "expected 1 or " + std::to_string(N) + " rows, got " + std::to_string(energy_cond.rows()));
  require_shape(energy_cond, energy_cond.rows(), energy.cond_dim(), "energy_cond");
  require_finite(energy_cond, "energy_cond");

  // Row n * S + j: observation n, noise sample j.
  RowMatrixXd c(N * S, cond.cols());
  RowMatrixXd ec(energy_cond.rows() == 1 ? 1 : N * S, energy_cond.cols());
  for (Eigen::Index n = 0; n < N; ++n)
    for (Eigen::Index j = 0; j < S; ++j) {
      c.row(n * S + j) = cond.row(n);
      if (energy_cond.rows() != 1) ec.row(n * S + j) = energy_cond.row(n);
    }
  if (energy_cond.rows() == 1) ec = energy_cond;
  const RowMatrixXd x0 = denoise::standard_normal(N * S, field.dim(), seed);
  FieldEval ev;
  field.evaluate(x0, 0.0, c, true, ev);
  energy::TotalEval te;
  energy.evaluate(ev.x1_hat, ec, te);
  Calibration out;
  out.energies = te.total;
  out.tau_low = quantile(out.energies, q_low);
  out.tau_high = quantile(out.energies, q_high);
  return out;
}

}  // namespace ea::energy
