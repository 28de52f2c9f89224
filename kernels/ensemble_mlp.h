// The ensemble MLP: K independent members with one topology, evaluated in one pass.
//
//   kernels::EnsembleMlp critic({.num_members = 10, .in_dim = 14, .hidden_dim = 256,
//                                .num_layers = 3, .out_dim = 1});
//   std::vector<float> params(critic.num_params()), grads(critic.num_params());
//   critic.InitParameters(params.data(), rng);
//   kernels::EnsembleWorkspace ws(critic, /*max_batch=*/256);
//   critic.Forward(params.data(), kernels::SharedInput(obs_act, 256), q, &ws, pool);  // q: [K x B]
//   critic.Backward(params.data(), kernels::SharedInput(obs_act, 256), ws, dq, grads.data(),
//                   {}, pool);
//
// Topology (../shared/spec/algorithms.md §1.1), per member:
//   num_layers = 1: Linear(in -> out).
//   num_layers = D >= 2: Linear(in -> W), then D-1 blocks [LayerNorm(W)] -> act -> Linear, the
//   last Linear being (m·W -> out), the others (m·W -> W); m = 2 for CReLU, 1 for ReLU.
//   LayerNorm has no affine, eps 1e-5, biased variance. CReLU(x) = [relu(x), relu(-x)].
// Parameter layout (one flat float array, kernels::EnsembleMlpShape::WeightOffset/BiasOffset):
//   layer-major, member-contiguous within a layer: for layer l, the weights of members 0..K-1
//   ([out_l x in_l] row-major each, PyTorch's layout), then their biases ([out_l] each). So the
//   first-layer weights of all members form one [K·W x in] matrix.
// Inputs: shared (all members see the same [B x in] rows), per-member ([K x B x in], member k
//   sees its own rows), or state-action (member k's rows are [state, its own action], from one
//   [B x S] state matrix and the actions in a MemberRowLayout: the critics' inputs, with no
//   K-fold copy of the states).
// Output: [K x B x out], member-major.
// ISAs: the fast path of core::ActiveIsa(): AVX-512, AVX2, or on kScalar the same bodies
//   compiled for the baseline ISA (kernels/generic); results are for one ISA (they differ
//   between ISAs in the last bits). kernels/ref is the tests' double-precision oracle.
// Threads and determinism: work is split over (member, row tile) tasks; the tiling depends on
//   K and B only (members for ensembles; up to 4 row tiles for a single network such as the
//   multi-head actor, B >= 128). A single network's backward goes layer by layer: row tiles
//   carry the gradient down while the parameter gradient is split over output columns, each
//   entry one GEMM over the whole batch. Each task writes its own outputs, and the one sum
//   across tasks (the shared-input input gradient over members) is reduced in member order, so
//   outputs and gradients are byte-identical for any thread count and any buffer alignment.
// Allocation: Forward and Backward write only into the workspace, the caller's buffers and a
//   per-thread scratch of the fast kernels (one member task's activations and gradients, kept
//   per thread so that it stays in cache; it grows on a thread's first, or largest, task), plus
//   the one packing buffer oneDNN allocates per large GEMM call (kernels/gemm.h). The
//   activations the backward needs are rebuilt there from the cached hidden rows, exactly.
#pragma once

#include <cstdint>
#include <vector>

#include "core/parallel.h"
#include "core/rng.h"

namespace pbac::kernels {

enum class Activation { kRelu, kCrelu };

struct EnsembleMlpShape {
  int num_members = 1;  // K
  int in_dim = 1;
  int hidden_dim = 256;  // W
  int num_layers = 3;    // D, Linear layers
  int out_dim = 1;
  Activation activation = Activation::kCrelu;
  bool layer_norm = true;

  void Validate() const;  // throws core::Error(kUsage) naming the field

  int activation_multiplier() const { return activation == Activation::kCrelu ? 2 : 1; }
  int LayerInDim(int layer) const {
    return layer == 0 ? in_dim : activation_multiplier() * hidden_dim;
  }
  int LayerOutDim(int layer) const { return layer == num_layers - 1 ? out_dim : hidden_dim; }
  // Offsets into the flat parameter array (see the layout above).
  int64_t LayerOffset(int layer) const;
  int64_t WeightOffset(int layer, int member) const {
    return LayerOffset(layer) + int64_t{member} * LayerOutDim(layer) * LayerInDim(layer);
  }
  int64_t BiasOffset(int layer, int member) const {
    return LayerOffset(layer) + int64_t{num_members} * LayerOutDim(layer) * LayerInDim(layer) +
           int64_t{member} * LayerOutDim(layer);
  }
  int64_t NumParams() const { return LayerOffset(num_layers); }
  // Multiply-adds of one forward pass for `batch_size` rows (all members).
  double ForwardFlops(int batch_size) const;
};

// Where member k's row b of a per-member operand lies: Offset(k, b) floats from its start.
// Affine in the row, so member k's rows are one strided matrix (leading dimension row_stride).
struct MemberRowLayout {
  int64_t member_stride = 0;  // floats between the rows of consecutive member blocks (0: shared)
  int64_t row_stride = 0;     // floats between consecutive rows of one member
  int members_per_block = 1;  // consecutive members that read one block

  int64_t Offset(int member, int64_t row) const {
    return member / members_per_block * member_stride + row * row_stride;
  }
  // [B x n]: one block every member reads.
  static MemberRowLayout Shared(int n) { return {0, n, 1}; }
  // [K x B x n]: one block per member.
  static MemberRowLayout MemberMajor(int batch, int n) { return {int64_t{batch} * n, n, 1}; }
  // [B x K x n]: row b holds every member's n values (a multi-head actor's output).
  static MemberRowLayout RowMajor(int members, int n) { return {n, int64_t{members} * n, 1}; }
  // [N x B x n] for K = m·N members: members m·j .. m·j + m − 1 read block j.
  static MemberRowLayout Grouped(int batch, int n, int members_per_block) {
    return {int64_t{batch} * n, n, members_per_block};
  }
};

enum class InputMode {
  kShared,       // data: [B x in], the same rows for every member
  kPerMember,    // data: [K x B x in], member k reads its own block
  kStateAction,  // member k's row b is [state b, action (k, b)]: see StateActionInput
};

struct EnsembleInput {
  const float* data = nullptr;  // shared / per-member: the rows; state-action: states [B x S]
  InputMode mode = InputMode::kShared;
  int batch_size = 0;
  // kStateAction only: the actions (in_dim − state_dim values per row), read through
  // action_rows, and the states' width S.
  const float* actions = nullptr;
  MemberRowLayout action_rows;
  int state_dim = 0;
};
inline EnsembleInput SharedInput(const float* x, int batch_size) {
  return {x, InputMode::kShared, batch_size};
}
inline EnsembleInput PerMemberInput(const float* x, int batch_size) {
  return {x, InputMode::kPerMember, batch_size};
}
// Member k's input rows are [states b, actions (k, b)] (state first) without building them:
// the first layer multiplies the two parts by their weight columns and adds the products, so
// K members evaluating their own actions at one batch of states need no K-fold copy of the
// states. The action part continues each entry's FMA chain from the state part's result, so the
// bits equal a concatenated input's wherever the GEMM computes an entry as one chain in input
// order (our small loops; oneDNN's AVX-512 kernels at every task's shapes, checked); elsewhere
// (oneDNN's AVX2 kernels) they differ in the last places, so an ensemble should take its (s, a)
// inputs one way only.
inline EnsembleInput StateActionInput(const float* states, int state_dim, const float* actions,
                                      const MemberRowLayout& action_rows, int batch_size) {
  return {states, InputMode::kStateAction, batch_size, actions, action_rows, state_dim};
}
// Whether Backward's input gradient for `x` is one [B x cols] sum over members (every member
// read the same rows: InputGradRange says which inputs) rather than [K x B x cols].
inline bool InputGradientIsShared(const EnsembleInput& x) {
  return x.mode == InputMode::kShared ||
         (x.mode == InputMode::kStateAction && x.action_rows.member_stride == 0);
}

// Which input columns [begin, end) get a gradient (e.g. the action columns for actor updates).
// Shared input, and state-action input whose actions every member shares (member_stride 0):
// d_input is [B x (end-begin)], summed over members. Per-member input, and state-action input
// with per-member actions: d_input is [K x B x (end-begin)], member-major. Empty range: no
// input gradient.
struct InputGradRange {
  int begin = 0;
  int end = 0;
  int size() const { return end - begin; }
};

// The parameters of members `members` (in that order, repeats allowed) of an ensemble of shape
// `full`, laid out as an ensemble of members.size() members (REDQ's target subset, one DRND
// target): out holds SubsetShape(full, n).NumParams() floats.
EnsembleMlpShape SubsetShape(const EnsembleMlpShape& full, int num_members);
void GatherMembers(const EnsembleMlpShape& full, const float* params, const int* members,
                   int num_members, float* out);

class EnsembleMlp;

// What Forward keeps for Backward, plus Backward's scratch; sized for up to max_batch rows.
// One workspace per concurrent Forward/Backward pair.
class EnsembleWorkspace {
 public:
  EnsembleWorkspace(const EnsembleMlp& mlp, int max_batch);
  int max_batch() const { return max_batch_; }
  // The bytes the constructor allocates for `shape` and `max_batch`, without allocating them
  // (memory estimates before a run starts).
  static int64_t BytesNeeded(const EnsembleMlpShape& shape, int max_batch);

 private:
  friend class EnsembleMlp;
  int max_batch_;
  int cached_batch_ = 0;            // batch size of the last Forward that filled the cache
  std::vector<float> normalized_;   // per hidden layer: [K x B x W], LayerNorm output (or Z)
  std::vector<float> inv_std_;      // per hidden layer: [K x B], 1/sqrt(var + eps)
  std::vector<float> grad_input_;   // [K x B x ncols] per-member input gradients before the sum
  std::vector<float> single_network_;  // a single network's split backward: 2 activation and 2
                                       // gradient buffers, [B x m·W] and [B x max width] each

  struct Sizes {  // floats of each buffer above
    int64_t normalized, inv_std, grad_input, single_network;
  };
  static Sizes SizesFor(const EnsembleMlpShape& shape, int max_batch);
};

class EnsembleMlp {
 public:
  explicit EnsembleMlp(const EnsembleMlpShape& shape);  // validates
  const EnsembleMlpShape& shape() const { return shape_; }
  int64_t num_params() const { return shape_.NumParams(); }

  // PyTorch's default Linear init, every member independently: W, b ~ U(±1/sqrt(fan_in)), drawn
  // from `rng` in layout order.
  void InitParameters(float* params, core::RngStream& rng) const;

  // out: [K x B x out]. With a workspace, keeps what Backward needs (ws->max_batch() >= B).
  void Forward(const float* params, const EnsembleInput& x, float* out, EnsembleWorkspace* ws,
               core::ThreadPool& pool) const;

  // After Forward(params, x, ..., &ws): parameter gradients of sum(d_out ⊙ out) into d_params
  // (overwritten, num_params floats; null skips them, e.g. for the actor update, which needs
  // only dQ/da), and input gradients for `input_grad` columns into d_input.
  void Backward(const float* params, const EnsembleInput& x, EnsembleWorkspace& ws,
                const float* d_out, float* d_params, InputGradRange input_grad, float* d_input,
                core::ThreadPool& pool) const;

 private:
  EnsembleMlpShape shape_;
};

}  // namespace pbac::kernels
