#pragma once
/// MLP runtime (float32, Eigen) for every learned policy: denoisers f(x, t, cond), energy MLPs.
///
/// # Layer-spec format
/// A network is a straight-line program over named tensors. Every tensor is a batch of rows
/// (B×width). The spec is an ordered list of layers; each layer reads already-defined tensors
/// (`inputs`) and defines one new tensor (`output`, every name defined exactly once). The network
/// output is the output of the LAST layer. Every defined tensor must be consumed by a later layer
/// (except the last), so dead wiring is an error. The same format is used from Python (a list of
/// dicts whose keys are the LayerSpec field names below; omitted keys take the defaults) and is
/// what `energyaction.nn.TorchNetwork.export()` writes.
///
/// Network inputs are declared by `input` layers (at most one each, before use):
///   {type:"input", output:"x",    dim:D}   required; D = input_dim() ≥ 1
///   {type:"input", output:"t"}            optional; width 1 (per-row scalar time); uses_time()
///   {type:"input", output:"cond", dim:C}  optional; C = cond_dim() ≥ 0 (absent → 0)
///
/// Layer types (`type`), their fields, and their parameters. Parameters are named float32 arrays
/// "<name>.<param>" (`name` must match [A-Za-z_][A-Za-z0-9_]* and be unique among parameterised
/// layers); shapes use PyTorch's layout:
///   linear         inputs:[a]       in_features (= width(a)), out_features, bias (default true)
///                  y = a W^T + b;   "<name>.weight" (out_features, in_features), "<name>.bias" (out_features,)
///   relu | silu | gelu | mish       inputs:[a]; elementwise, same width.
///                  silu = a·σ(a); gelu = 0.5·a·(1+erf(a/√2)) (exact, torch default);
///                  mish = a·tanh(softplus(a)).
///   layer_norm     inputs:[a]       dim (= width(a)), eps (default 1e-5), affine (default true)
///                  y = (a-mean)/sqrt(var+eps)·γ+β over each row (biased var, torch semantics);
///                  "<name>.weight" γ (dim,), "<name>.bias" β (dim,) when affine.
///   time_embedding inputs:[a] (width 1, normally "t")  dim (even ≥ 2), max_period (10000),
///                  freq_shift (1), time_scale (1), cos_first (false). With h = dim/2, k = 0..h-1:
///                  f_k = exp(-ln(max_period)·k/(h - freq_shift)) (h - freq_shift must be > 0),
///                  y = [sin(time_scale·a·f), cos(time_scale·a·f)] (cos block first if cos_first).
///                  freq_shift=1 is Diffusion Policy's SinusoidalPosEmb, freq_shift=0 Ho et al./diffusers.
///                  time_scale·f_k is evaluated in double from the float fields, then rounded to float.
///   concat         inputs:[a, b, ...] (≥ 2)  y = [a, b, ...] along the row.
///   add            inputs:[a, b, ...] (≥ 2, equal widths)  y = a + b + ... (residual connections).
///   film           inputs:[h, p] with width(p) = 2·width(h)  scale_offset (default 1)
///                  y = h·(scale_offset + p[:, :H]) + p[:, H:], H = width(h) (FiLM; scale first).
///                  scale_offset = 0 is Diffusion Policy's ConditionalResidualBlock1D form.
///
/// A residual block with LayerNorm and FiLM is thus, e.g.:
///   u0 = layer_norm(h); u1 = linear(u0); u2 = film(u1, linear(act(emb))); u3 = act(u2);
///   u4 = linear(u3); h' = add(h, u4)
/// where `emb` is a conditioning embedding built by its own layers from time_embedding(t) and cond.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/types.hpp"

namespace ea::nn {

class Network;

/// One layer of the spec (see the format above). Fields a layer type does not use are ignored
/// (the Python wrapper rejects them).
struct LayerSpec {
  std::string type;                  ///< input|linear|relu|silu|gelu|mish|layer_norm|time_embedding|concat|add|film
  std::string name;                  ///< parameter prefix (linear, layer_norm with affine); optional otherwise
  std::vector<std::string> inputs;   ///< tensor names read (empty for input layers)
  std::string output;                ///< tensor name defined
  int dim = 0;                       ///< input: width; layer_norm: width; time_embedding: embedding width
  int in_features = 0;               ///< linear
  int out_features = 0;              ///< linear
  bool bias = true;                  ///< linear
  float eps = 1e-5f;                 ///< layer_norm
  bool affine = true;                ///< layer_norm
  float max_period = 10000.0f;       ///< time_embedding
  float freq_shift = 1.0f;           ///< time_embedding
  float time_scale = 1.0f;           ///< time_embedding
  bool cos_first = false;            ///< time_embedding
  float scale_offset = 1.0f;         ///< film
};

/// Named parameters, "<layer name>.<param>" → array (matrices out×in; vectors stored 1×N or N×1).
using WeightMap = std::map<std::string, RowMatrixXf>;

namespace detail {
/// Weights of one linear layer re-laid out for the small-batch kernel (internal): for each block
/// of 4 output rows, ceil(in/8) chunks of 32 floats [w_r[8c..8c+8) for r = 4b..4b+3], zero-padded
/// past `in`, 32-byte aligned, so the kernel reads one sequential stream. Rows past the last full
/// block (out % 4) are not packed; the kernel reads them from the original matrix.
struct PackedLinear {
  AlignedVector<float> data;  ///< blocks × chunks × 32 floats
  Eigen::Index out = 0, in = 0, blocks = 0, chunks = 0;
  /// Packs W (out×in row-major).
  void pack(const RowMatrixXf& W);
  bool empty() const { return data.empty(); }
};

/// Y (B×out, row-major) = A W^T for 1 ≤ B ≤ Network::kMaxSmallBatch, allocation-free; row b of A
/// starts at a + b·stride and its first W.cols() floats are used. Rows are taken in pairs by the
/// AVX2 kernel, an odd last row by Eigen's row-major GEMV or, with `packed`, by a kernel that sums
/// each output in exactly that GEMV's order. `packed` (may be null or empty) holds W packed: the
/// results are bit-identical with and without it (the packed kernels only read the same weights
/// in a different memory order, as one prefetched stream).
void linear_small(const RowMatrixXf& W, const PackedLinear* packed, const float* a, Eigen::Index stride,
                  Eigen::Index B, float* y);

/// Weights of one linear layer packed for the batched kernel (internal): for each block of 16
/// output features, `in` rows of 16 floats (W^T[k, 16b..16b+16)), 32-byte aligned. Empty unless
/// the layer's shape is one where Eigen's GEMM sums every output as one FMA chain over k in order
/// (see linear_batch), the only case this kernel reproduces bit for bit.
struct PackedGemm {
  AlignedVector<float> data;  ///< (out/16) × in × 16 floats
  Eigen::Index out = 0, in = 0;
  /// Packs W (out×in) when out % 16 == 0 and out % 24 is 0 or 16 (the row panels of Eigen's
  /// 24×4 float kernel whose outputs are plain FMA chains); otherwise leaves data empty.
  void pack(const RowMatrixXf& W);
  bool empty() const { return data.empty(); }
};

/// Y (B×out) = A W^T (+ bias) for the batched path (B > Network::kMaxSmallBatch), A B×in row-major.
/// Bit-identical to Eigen's `Y.noalias() = A * W.transpose(); Y.rowwise() += bias` (which it
/// replaces): with `packed` non-empty and the depth in one block of Eigen's blocking (kc ≥ in),
/// every output is acc = fma(A[i,k], W[j,k], acc) for k = 0..in-1 from acc = 0, then (acc + 0) + b,
/// which this AVX2 6×16 kernel computes with W read packed once per 16 columns; otherwise it
/// calls Eigen. bias may be empty.
void linear_batch(const RowMatrixXf& W, const PackedGemm* packed, const Eigen::VectorXf& bias, const float* a,
                  Eigen::Index B, float* y);

/// One compiled layer (internal).
struct Op {
  enum class Kind { Linear, ReLU, SiLU, GELU, Mish, LayerNorm, TimeEmbedding, Concat, Add, FiLM };
  Kind kind = Kind::Linear;
  int layer = -1;                 ///< index into the spec
  std::vector<int> in;            ///< input tensor ids
  int out = -1;                   ///< output tensor id
  bool needs_grad = false;        ///< output depends on x (input_vjp only walks these)
  RowMatrixXf weight;             ///< linear: out×in
  Eigen::VectorXf bias;           ///< linear (empty if no bias)
  Eigen::VectorXf gamma, beta;    ///< layer_norm (empty if !affine)
  Eigen::VectorXf freqs;          ///< time_embedding: time_scale·f_k
  float eps = 1e-5f;              ///< layer_norm
  float scale_offset = 1.0f;      ///< film
  bool cos_first = false;         ///< time_embedding
  /// linear fed by a concat whose last part is the `cond` input: that part's width C (else 0).
  /// The small-batch path then computes weight_head · a[:in-C] + (weight_cond · cond + bias),
  /// the bracket cached per workspace row while the row's condition stays the same (a sampler
  /// re-evaluates a policy with one condition at every denoising step).
  int cond_tail = 0;
  RowMatrixXf weight_head;        ///< out×(in-C) = weight.leftCols(in-C)
  RowMatrixXf weight_cond;        ///< out×C = weight.rightCols(C)
  PackedLinear packed;            ///< linear: weight packed for linear_small
  PackedLinear packed_head;       ///< linear with cond_tail: weight_head packed
  PackedGemm packed_gemm;         ///< linear: weight packed for linear_batch (eligible shapes)
  std::size_t cache_offset = 0;   ///< start of this op's [cond (C), value (out)] in a cache row
  int cache_slot = 0;             ///< index among the cached ops (validity flags)
};
}  // namespace detail

/// Per-caller scratch for Network::forward_one / forward_rows (one float buffer holding every
/// tensor for up to max_rows() rows). Create with Network::make_workspace(); not shareable
/// between threads.
class Workspace {
 public:
  Workspace() = default;
  /// Number of floats held.
  std::size_t size() const { return buffer_.size(); }
  /// Largest batch forward_rows accepts with this workspace.
  int max_rows() const { return max_rows_; }

 private:
  friend class Network;
  Workspace(std::size_t n, int max_rows, std::uint64_t owner, std::size_t cache_per_row, int cache_slots)
      : buffer_(n, 0.0f),
        max_rows_(max_rows),
        owner_(owner),
        cond_cache_(cache_per_row * static_cast<std::size_t>(max_rows), 0.0f),
        cache_valid_(static_cast<std::size_t>(cache_slots) * static_cast<std::size_t>(max_rows), 0) {}
  AlignedVector<float> buffer_;               ///< aligned: results must not depend on the allocation
  int max_rows_ = 0;
  std::uint64_t owner_ = 0;                 ///< id of the Network that made it (cache key)
  AlignedVector<float> cond_cache_;         ///< per row: [cond, W_cond·cond + b] of each cached op
  std::vector<unsigned char> cache_valid_;  ///< per row and cached op
};

/// Immutable compiled network; thread-safe to share (all mutable state lives in Workspace).
class Network {
 public:
  /// Validates the spec (types, wiring, widths, field values) and the weights (every required
  /// parameter present with the expected shape, all finite, none unused). Throws
  /// std::invalid_argument "layers[i] '<name>' (<type>): ..." or "weights['<key>']: expected
  /// shape (..), got (..)" on any violation.
  Network(std::vector<LayerSpec> layers, WeightMap weights);

  int input_dim() const { return input_dim_; }
  int cond_dim() const { return cond_dim_; }
  bool uses_time() const { return uses_time_; }
  int output_dim() const { return output_dim_; }
  /// Total number of scalar parameters.
  std::size_t num_parameters() const;
  const std::vector<LayerSpec>& layers() const { return layers_; }
  const WeightMap& weights() const { return weights_; }

  /// Batched: x B×input_dim, t length B (ignored if !uses_time()), cond B×cond_dim (0 cols if
  /// cond_dim()==0) -> out B×output_dim (resized).
  void forward(const Eigen::Ref<const RowMatrixXf>& x, const Eigen::Ref<const Eigen::VectorXf>& t,
               const Eigen::Ref<const RowMatrixXf>& cond, RowMatrixXf& out) const;

  /// Scratch for forward_one (and forward_rows with 1 row).
  Workspace make_workspace() const;
  /// Scratch for forward_rows with up to max_rows rows (1 ≤ max_rows ≤ kMaxSmallBatch).
  Workspace make_workspace(int max_rows) const;

  /// Largest batch of forward_rows (small-batch kernels, weights streamed once for all rows).
  static constexpr int kMaxSmallBatch = 16;

  /// Batch-1, performs NO heap allocation (ws from make_workspace()). x: input_dim floats,
  /// cond: cond_dim floats (may be null when cond_dim()==0), out: output_dim floats.
  void forward_one(const float* x, float t, const float* cond, float* out, Workspace& ws) const;

  /// Small batch, NO heap allocation, rows ≤ ws.max_rows(): x rows×input_dim, t rows (may be null
  /// if !uses_time()), cond rows×cond_dim (may be null if cond_dim()==0), out rows×output_dim,
  /// all row-major. Each weight matrix is read once for all rows, so e.g. a policy's conditional
  /// and unconditional rows cost far less than two forward_one calls.
  void forward_rows(const float* x, const float* t, const float* cond, int rows, float* out, Workspace& ws) const;

  // ---- Staged evaluation: the ops of one evaluation split over two threads (ComposedField runs
  // the prior's first ops on the calling thread and the rest on its helper). Each part is the
  // same code as the whole, so results are bit-identical to forward_rows / forward.
  /// Number of compiled ops (layers other than inputs); op ranges below index them.
  int num_ops() const { return static_cast<int>(ops_.size()); }
  /// Weight floats the linear ops in [op_begin, op_end) read per evaluation (their cost proxy;
  /// a linear with a cached condition counts only its head columns).
  std::size_t weight_floats(int op_begin, int op_end) const;
  /// Small batch, part 1: the checks and input copy of forward_rows (same arguments).
  void begin_rows(const float* x, const float* t, const float* cond, int rows, Workspace& ws) const;
  /// Small batch: ops [op_begin, op_end) on the rows loaded by begin_rows (0 ≤ op_begin ≤ op_end ≤ num_ops()).
  void run_rows(int rows, Workspace& ws, int op_begin, int op_end) const;
  /// Small batch, last part: copies the output (rows×output_dim) of a finished evaluation.
  void end_rows(int rows, float* out, Workspace& ws) const;
  /// Floats of the buffer of a batched evaluation per row (forward's B·floats_per_row() scratch).
  std::size_t floats_per_row() const { return workspace_size_; }
  /// Batched, part 1: the checks and input copy of forward; buf holds B·floats_per_row() floats
  /// and must be aligned like Eigen's allocations (AlignedVector).
  void begin_batch(const Eigen::Ref<const RowMatrixXf>& x, const Eigen::Ref<const Eigen::VectorXf>& t,
                   const Eigen::Ref<const RowMatrixXf>& cond, float* buf) const;
  /// Batched: ops [op_begin, op_end) of forward on the B rows loaded by begin_batch.
  void run_batch(Eigen::Index B, float* buf, int op_begin, int op_end) const;
  /// Batched: the output rows (B×output_dim, row-major) inside buf after every op has run.
  const float* batch_output(Eigen::Index B, const float* buf) const {
    return buf + B * static_cast<Eigen::Index>(offsets_[out_id_]);
  }

  /// Input VJP: x_grad = d<out_grad, f(x,t,cond)>/dx, B×input_dim (resized).
  void input_vjp(const Eigen::Ref<const RowMatrixXf>& x, const Eigen::Ref<const Eigen::VectorXf>& t,
                 const Eigen::Ref<const RowMatrixXf>& cond, const Eigen::Ref<const RowMatrixXf>& out_grad,
                 RowMatrixXf& x_grad) const;

 private:
  void check_batch(const Eigen::Ref<const RowMatrixXf>& x, const Eigen::Ref<const Eigen::VectorXf>& t,
                   const Eigen::Ref<const RowMatrixXf>& cond) const;
  /// Copy a batch's inputs into their tensor slots of `buf` (B·workspace floats).
  void load_inputs(const Eigen::Ref<const RowMatrixXf>& x, const Eigen::Ref<const Eigen::VectorXf>& t,
                   const Eigen::Ref<const RowMatrixXf>& cond, float* buf) const;
  /// Evaluate every op on B rows; tensor k occupies buf[B·offsets_[k] ...] as B×width row-major.
  /// ws: the caller's workspace for the condition cache (small batches only), or nullptr.
  void run(Eigen::Index B, float* buf, Workspace* ws = nullptr, int op_begin = 0, int op_end = -1) const;
  void split_condition_layers();

  std::vector<LayerSpec> layers_;
  WeightMap weights_;
  std::vector<detail::Op> ops_;
  std::vector<int> widths_;          ///< width of every tensor (index = tensor id)
  std::vector<std::size_t> offsets_; ///< offset of every tensor in the Workspace buffer
  std::size_t workspace_size_ = 0;
  int x_id_ = -1, t_id_ = -1, cond_id_ = -1, out_id_ = -1;
  int input_dim_ = 0, cond_dim_ = 0, output_dim_ = 0;
  bool uses_time_ = false;
  std::uint64_t id_ = 0;             ///< unique per constructed network (workspace ownership)
  std::size_t cache_per_row_ = 0;    ///< floats of the condition cache per row
  int cache_slots_ = 0;              ///< number of ops using the condition cache
};

/// Instruction set of the linear kernels this build uses: "avx2-fma" (x86-64-v3, the default build)
/// or "generic" (EA_PORTABLE or another architecture: Eigen's kernels only). Results are
/// bit-reproducible within one ISA; the two sum in different orders.
const char* kernel_isa();

/// Options of denoiser_spec().
struct DenoiserOptions {
  int input_dim = 10;            ///< D, width of x
  int cond_dim = 0;              ///< C, width of cond (0: no cond input)
  int output_dim = 0;            ///< network output width (0: = input_dim)
  int hidden = 256;              ///< trunk width
  int depth = 4;                 ///< MLP: linear layers (depth-1 hidden layers); residual/FiLM: blocks
  int time_embed_dim = 32;       ///< sinusoidal embedding width (even; 0: no time input)
  std::string activation = "mish";  ///< relu | silu | gelu | mish
  bool residual = false;         ///< pre-LayerNorm residual trunk
  bool film = false;             ///< FiLM-conditioned residual trunk (implies residual)
  int cond_embed_dim = 0;        ///< FiLM conditioning-embedding width (0: = hidden)
  float time_scale = 1.0f;       ///< time_embedding time_scale (e.g. 1000 for s ∈ [0,1])
  float max_period = 10000.0f;   ///< time_embedding max_period
  float freq_shift = 1.0f;       ///< time_embedding freq_shift
};

/// Standard denoising-network spec f(x, t, cond). Parameterised layer names in brackets.
/// - MLP (film = residual = false), `depth` linear layers: h = concat(x, temb(t), cond);
///   (depth-1) × {[fc<i>] linear → hidden, act}; [out] linear → output_dim. depth 4, hidden 256 is
///   (D+temb+C)-256-256-256-out.
/// - residual, `depth` blocks: h = [in] linear(concat(x, temb(t), cond)) → hidden; depth blocks
///   h = h + [b<i>_fc] linear(act([b<i>_norm] layer_norm(h))); then [out_norm] layer_norm, act,
///   [out] linear.
/// - film, `depth` blocks: e = act([emb_fc2] linear(act([emb_fc1] linear(concat(temb(t), cond))))) (width
///   cond_embed_dim); h = [in] linear(x); depth blocks h = h + [b<i>_fc] linear(act(film(
///   [b<i>_norm] layer_norm(h), [b<i>_film] linear(e)))) with scale_offset 1; then as residual.
/// Absent parts (no time, cond_dim 0) are left out of the concats. Throws std::invalid_argument
/// naming the option on invalid values.
std::vector<LayerSpec> denoiser_spec(const DenoiserOptions& options);

/// PyTorch-default initialisation, deterministic in `seed` (std::mt19937_64): linear weight and bias
/// U(-1/sqrt(in_features), 1/sqrt(in_features)); layer_norm weight 1, bias 0.
WeightMap init_weights(const std::vector<LayerSpec>& layers, std::uint64_t seed);

}  // namespace ea::nn
