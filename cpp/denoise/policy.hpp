#pragma once
/// Learned policies as common-frame fields: flow matching (velocity) and diffusion (epsilon).
///
/// Both wrap an ea::nn::Network f(x, t, cond) with input_dim = output_dim = D. Condition dropped
/// (use_condition = false) means the network receives a zero condition vector: this is how
/// classifier-free condition dropout is trained (docs/design.md §3, dropout p = 0.1), so training code
/// must zero the condition of the dropped samples. Batch 1 runs Network::forward_one (no heap
/// allocation once the output is sized); larger batches run the batched forward pass.
#include <memory>
#include <mutex>
#include <vector>

#include "denoise/epsilon_field.hpp"
#include "denoise/field.hpp"
#include "nn/network.hpp"

namespace ea::denoise {

namespace detail {
/// float32 scratch around one network; run()/run_pair() serialise concurrent callers.
class NetworkRunner {
 public:
  explicit NetworkRunner(std::shared_ptr<const nn::Network> network);
  const nn::Network& network() const { return *net_; }
  /// out (B×output_dim, resized) = f(x, t, cond), cond = zeros when !use_condition.
  void run(const Eigen::Ref<const RowMatrixXd>& x, float t, const Eigen::Ref<const RowMatrixXd>& cond,
           bool use_condition, RowMatrixXd& out);
  /// Conditioned and zero-condition outputs at the same (x, t).
  void run_pair(const Eigen::Ref<const RowMatrixXd>& x, float t, const Eigen::Ref<const RowMatrixXd>& cond,
                RowMatrixXd& out_cond, RowMatrixXd& out_uncond);

 private:
  void run_unlocked(const Eigen::Ref<const RowMatrixXd>& x, float t, const Eigen::Ref<const RowMatrixXd>& cond,
                    bool use_condition, RowMatrixXd& out);
  /// `rows` ≤ kMaxSmallBatch rows through Network::forward_rows (no heap allocation): row r
  /// reads x row r mod B, and cond row r when r < cond_rows (zero condition otherwise).
  void run_rows(const Eigen::Ref<const RowMatrixXd>& x, int rows, float t, const Eigen::Ref<const RowMatrixXd>& cond,
                Eigen::Index cond_rows, double* out);
  std::mutex mutex_;
  std::shared_ptr<const nn::Network> net_;
  nn::Workspace ws_;
  AlignedVector<float> x1_, t1_, c1_, o1_;
  AlignedVector<double> pair_out_;
  RowMatrixXf xf_, cf_, of_;
  Eigen::VectorXf tf_;
};

/// Throws std::invalid_argument naming `network` unless it maps D → D (D ≥ 1).
std::shared_ptr<const nn::Network> check_denoiser(std::shared_ptr<const nn::Network> network);
}  // namespace detail

/// Flow-matching policy: the network predicts the velocity v(x_s, s | cond); time input t = s.
class FlowPolicy : public Field {
 public:
  explicit FlowPolicy(std::shared_ptr<const nn::Network> network);
  int dim() const override { return dim_; }
  int cond_dim() const override { return cond_dim_; }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, FieldEval& out) const override;
  void evaluate_pair(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                     FieldEval& conditioned, FieldEval& unconditioned) const override;
  const nn::Network& network() const { return runner_.network(); }
  std::shared_ptr<const nn::Network> network_ptr() const { return net_; }

 private:
  std::shared_ptr<const nn::Network> net_;
  int dim_, cond_dim_;
  mutable detail::NetworkRunner runner_;
};

/// Diffusion (DDPM/DDIM) policy: the network predicts eps(x_k, k | cond) on `schedule`; time input
/// t = the continuous train level k (float, 0..K-1). Queried through the common frame
/// (EpsilonField): level with matching SNR, x_k = x_s sqrt(ab)/s.
class DiffusionPolicy : public EpsilonField {
 public:
  DiffusionPolicy(std::shared_ptr<const nn::Network> network, DiffusionSchedule schedule);
  int dim() const override { return dim_; }
  int cond_dim() const override { return cond_dim_; }
  void predict_epsilon(const Eigen::Ref<const RowMatrixXd>& x_k, double level, double alpha_bar,
                       const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition,
                       RowMatrixXd& eps) const override;
  void predict_epsilon_pair(const Eigen::Ref<const RowMatrixXd>& x_k, double level, double alpha_bar,
                            const Eigen::Ref<const RowMatrixXd>& cond, RowMatrixXd& eps_cond,
                            RowMatrixXd& eps_uncond) const override;
  const nn::Network& network() const { return runner_.network(); }
  std::shared_ptr<const nn::Network> network_ptr() const { return net_; }

 private:
  std::shared_ptr<const nn::Network> net_;
  int dim_, cond_dim_;
  mutable detail::NetworkRunner runner_;
};

}  // namespace ea::denoise
