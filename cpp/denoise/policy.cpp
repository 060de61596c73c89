#include "denoise/policy.hpp"

namespace ea::denoise {

namespace detail {

std::shared_ptr<const nn::Network> check_denoiser(std::shared_ptr<const nn::Network> network) {
  require(network != nullptr, "network", "expected a network, got None");
  require(network->input_dim() == network->output_dim(), "network",
          "expected input_dim == output_dim (a denoiser maps x to a velocity/noise of the same width), got " +
              std::to_string(network->input_dim()) + " -> " + std::to_string(network->output_dim()));
  return network;
}

NetworkRunner::NetworkRunner(std::shared_ptr<const nn::Network> network)
    : net_(check_denoiser(std::move(network))),
      ws_(net_->make_workspace(nn::Network::kMaxSmallBatch)),
      x1_(static_cast<std::size_t>(nn::Network::kMaxSmallBatch) * net_->input_dim()),
      t1_(nn::Network::kMaxSmallBatch),
      c1_(static_cast<std::size_t>(nn::Network::kMaxSmallBatch) * net_->cond_dim(), 0.0f),
      o1_(static_cast<std::size_t>(nn::Network::kMaxSmallBatch) * net_->output_dim()),
      pair_out_(o1_.size()) {}

void NetworkRunner::run_rows(const Eigen::Ref<const RowMatrixXd>& x, int rows, float t,
                             const Eigen::Ref<const RowMatrixXd>& cond, Eigen::Index cond_rows, double* out) {
  const int D = net_->input_dim(), C = net_->cond_dim(), O = net_->output_dim();
  const Eigen::Index B = x.rows();
  for (int r = 0; r < rows; ++r) {
    for (int j = 0; j < D; ++j) x1_[r * D + j] = static_cast<float>(x(r % B, j));
    for (int j = 0; j < C; ++j) c1_[r * C + j] = r < cond_rows ? static_cast<float>(cond(r, j)) : 0.0f;
    t1_[r] = t;
  }
  net_->forward_rows(x1_.data(), t1_.data(), c1_.data(), rows, o1_.data(), ws_);
  for (int i = 0; i < rows * O; ++i) out[i] = o1_[i];
}

void NetworkRunner::run(const Eigen::Ref<const RowMatrixXd>& x, float t, const Eigen::Ref<const RowMatrixXd>& cond,
                        bool use_condition, RowMatrixXd& out) {
  const std::lock_guard<std::mutex> lock(mutex_);
  run_unlocked(x, t, cond, use_condition, out);
}

void NetworkRunner::run_unlocked(const Eigen::Ref<const RowMatrixXd>& x, float t,
                                 const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition, RowMatrixXd& out) {
  const Eigen::Index B = x.rows();
  const int C = net_->cond_dim();
  const bool with_cond = use_condition && C > 0;
  out.resize(B, net_->output_dim());
  if (B <= nn::Network::kMaxSmallBatch) {
    run_rows(x, static_cast<int>(B), t, cond, with_cond ? B : 0, out.data());
    return;
  }
  xf_ = x.cast<float>();
  tf_.setConstant(B, t);
  if (with_cond) {
    cf_ = cond.cast<float>();
  } else {
    cf_.setZero(B, C);
  }
  net_->forward(xf_, tf_, cf_, of_);
  out = of_.cast<double>();
}

void NetworkRunner::run_pair(const Eigen::Ref<const RowMatrixXd>& x, float t, const Eigen::Ref<const RowMatrixXd>& cond,
                             RowMatrixXd& out_cond, RowMatrixXd& out_uncond) {
  const std::lock_guard<std::mutex> lock(mutex_);
  const Eigen::Index B = x.rows();
  const int C = net_->cond_dim();
  if (C == 0) {
    run_unlocked(x, t, cond, true, out_cond);
    out_uncond = out_cond;  // no condition input: both are the same network output
    return;
  }
  if (2 * B <= nn::Network::kMaxSmallBatch) {
    // One small-batch pass, weights streamed once: rows [0, B) conditioned, [B, 2B) zero condition.
    const int O = net_->output_dim();
    out_cond.resize(B, O);
    out_uncond.resize(B, O);
    double* tmp = pair_out_.data();
    run_rows(x, static_cast<int>(2 * B), t, cond, B, tmp);
    std::copy(tmp, tmp + B * O, out_cond.data());
    std::copy(tmp + B * O, tmp + 2 * B * O, out_uncond.data());
    return;
  }
  // One 2B-row pass: rows [0, B) conditioned, [B, 2B) with a zero condition.
  xf_.resize(2 * B, x.cols());
  xf_.topRows(B) = x.cast<float>();
  xf_.bottomRows(B) = xf_.topRows(B);
  tf_.setConstant(2 * B, t);
  cf_.resize(2 * B, C);
  cf_.topRows(B) = cond.cast<float>();
  cf_.bottomRows(B).setZero();
  net_->forward(xf_, tf_, cf_, of_);
  out_cond = of_.topRows(B).cast<double>();
  out_uncond = of_.bottomRows(B).cast<double>();
}

}  // namespace detail

FlowPolicy::FlowPolicy(std::shared_ptr<const nn::Network> network)
    : net_(detail::check_denoiser(std::move(network))),
      dim_(net_->input_dim()),
      cond_dim_(net_->cond_dim()),
      runner_(net_) {}

void FlowPolicy::evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                          bool use_condition, FieldEval& out) const {
  check_evaluate_args(*this, x, s, cond, use_condition);
  runner_.run(x, static_cast<float>(s), cond, use_condition, out.v);
  complete_from_velocity(x, s, out);
}

void FlowPolicy::evaluate_pair(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                               FieldEval& conditioned, FieldEval& unconditioned) const {
  check_evaluate_args(*this, x, s, cond, true);
  runner_.run_pair(x, static_cast<float>(s), cond, conditioned.v, unconditioned.v);
  complete_from_velocity(x, s, conditioned);
  complete_from_velocity(x, s, unconditioned);
}

DiffusionPolicy::DiffusionPolicy(std::shared_ptr<const nn::Network> network, DiffusionSchedule schedule)
    : EpsilonField(std::move(schedule)),
      net_(detail::check_denoiser(std::move(network))),
      dim_(net_->input_dim()),
      cond_dim_(net_->cond_dim()),
      runner_(net_) {}

void DiffusionPolicy::predict_epsilon(const Eigen::Ref<const RowMatrixXd>& x_k, double level, double alpha_bar,
                                      const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition,
                                      RowMatrixXd& eps) const {
  runner_.run(x_k, static_cast<float>(level), cond, use_condition, eps);
}

void DiffusionPolicy::predict_epsilon_pair(const Eigen::Ref<const RowMatrixXd>& x_k, double level, double alpha_bar,
                                           const Eigen::Ref<const RowMatrixXd>& cond, RowMatrixXd& eps_cond,
                                           RowMatrixXd& eps_uncond) const {
  runner_.run_pair(x_k, static_cast<float>(level), cond, eps_cond, eps_uncond);
}

}  // namespace ea::denoise
