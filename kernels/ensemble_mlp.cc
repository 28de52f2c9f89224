#include "kernels/ensemble_mlp.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/config.h"
#include "core/cpu_features.h"
#include "core/error.h"
#include "kernels/internal/ensemble_mlp_impl.h"

namespace pbac::kernels {
namespace {

// The member kernels of core::ActiveIsa() (the generic ones on kScalar).
const internal::MemberKernels* FastKernels() {
  switch (core::ActiveIsa()) {
#ifdef PBAC_HAVE_AVX512
    case core::Isa::kAvx512: return &internal::avx512::kMemberKernels;
#endif
#ifdef PBAC_HAVE_AVX2
    case core::Isa::kAvx2Fma: return &internal::avx2::kMemberKernels;
#endif
    default: return &internal::generic::kMemberKernels;
  }
}

int MaxWidth(const EnsembleMlpShape& s) {
  int width = 0;
  for (int l = 0; l < s.num_layers; ++l) width = std::max({width, s.LayerInDim(l), s.LayerOutDim(l)});
  return width;
}

}  // namespace

namespace internal {

TaskScratch ScratchFor(const EnsembleMlpShape& s, int rows, int max_width) {
  struct Buffers {
    std::vector<float> hidden, inv_std, activated, grad_a, grad_z;
  };
  thread_local Buffers buffers;
  auto at_least = [](std::vector<float>& v, size_t n) {
    if (v.size() < n) v.resize(n);
    return v.data();
  };
  const size_t wide = size_t(rows) * size_t(max_width);
  return {at_least(buffers.hidden, size_t(rows) * size_t(s.hidden_dim)),
          at_least(buffers.inv_std, size_t(rows)), at_least(buffers.activated, wide),
          at_least(buffers.grad_a, wide), at_least(buffers.grad_z, wide)};
}

}  // namespace internal

void EnsembleMlpShape::Validate() const {
  core::RequireConfig(num_members >= 1, "num_members", num_members, "an integer >= 1");
  core::RequireConfig(in_dim >= 1, "in_dim", in_dim, "an integer >= 1");
  core::RequireConfig(hidden_dim >= 1, "hidden_dim", hidden_dim, "an integer >= 1");
  core::RequireConfig(num_layers >= 1, "num_layers", num_layers, "an integer >= 1");
  core::RequireConfig(out_dim >= 1, "out_dim", out_dim, "an integer >= 1");
}

EnsembleMlpShape SubsetShape(const EnsembleMlpShape& full, int num_members) {
  EnsembleMlpShape s = full;
  s.num_members = num_members;
  return s;
}

void GatherMembers(const EnsembleMlpShape& full, const float* params, const int* members,
                   int num_members, float* out) {
  const EnsembleMlpShape sub = SubsetShape(full, num_members);
  for (int l = 0; l < full.num_layers; ++l) {
    const int64_t w = int64_t{full.LayerOutDim(l)} * full.LayerInDim(l), b = full.LayerOutDim(l);
    for (int i = 0; i < num_members; ++i) {
      PBAC_CHECK(members[i] >= 0 && members[i] < full.num_members, "member {} of {}", members[i],
                 full.num_members);
      std::memcpy(out + sub.WeightOffset(l, i), params + full.WeightOffset(l, members[i]),
                  sizeof(float) * w);
      std::memcpy(out + sub.BiasOffset(l, i), params + full.BiasOffset(l, members[i]),
                  sizeof(float) * b);
    }
  }
}

int64_t EnsembleMlpShape::LayerOffset(int layer) const {
  int64_t offset = 0;
  for (int l = 0; l < layer; ++l) {
    offset += int64_t{num_members} * LayerOutDim(l) * (LayerInDim(l) + 1);
  }
  return offset;
}

double EnsembleMlpShape::ForwardFlops(int batch_size) const {
  double macs = 0;
  for (int l = 0; l < num_layers; ++l) macs += static_cast<double>(LayerInDim(l)) * LayerOutDim(l);
  return 2.0 * macs * batch_size * num_members;
}

EnsembleWorkspace::Sizes EnsembleWorkspace::SizesFor(const EnsembleMlpShape& s, int max_batch) {
  const int64_t hidden_layers = s.num_layers - 1;
  const int64_t rows = int64_t{s.num_members} * max_batch;
  Sizes sizes{.normalized = hidden_layers * rows * s.hidden_dim,
              .inv_std = hidden_layers * rows,
              .grad_input = rows * s.in_dim,
              .single_network = 0};
  if (internal::RowTilesPerMember(s, max_batch) > 1) {
    // Two full-batch activation and two output-gradient buffers (see BackwardSplitByColumns).
    sizes.single_network = 2 * int64_t{max_batch} * (s.activation_multiplier() * s.hidden_dim) +
                           2 * int64_t{max_batch} * MaxWidth(s);
  }
  return sizes;
}

int64_t EnsembleWorkspace::BytesNeeded(const EnsembleMlpShape& shape, int max_batch) {
  const Sizes s = SizesFor(shape, max_batch);
  return static_cast<int64_t>(sizeof(float)) *
         (s.normalized + s.inv_std + s.grad_input + s.single_network);
}

EnsembleWorkspace::EnsembleWorkspace(const EnsembleMlp& mlp, int max_batch)
    : max_batch_(max_batch) {
  core::RequireConfig(max_batch >= 1, "max_batch", max_batch, "an integer >= 1");
  const Sizes sizes = SizesFor(mlp.shape(), max_batch);
  normalized_.resize(sizes.normalized);
  inv_std_.resize(sizes.inv_std);
  grad_input_.resize(sizes.grad_input);
  single_network_.resize(sizes.single_network);
}

EnsembleMlp::EnsembleMlp(const EnsembleMlpShape& shape) : shape_(shape) { shape_.Validate(); }

void EnsembleMlp::InitParameters(float* params, core::RngStream& rng) const {
  for (int l = 0; l < shape_.num_layers; ++l) {
    const int in = shape_.LayerInDim(l), out = shape_.LayerOutDim(l);
    const double bound = 1.0 / std::sqrt(static_cast<double>(in));
    for (int k = 0; k < shape_.num_members; ++k) {
      float* w = params + shape_.WeightOffset(l, k);
      for (int64_t i = 0; i < int64_t{out} * in; ++i) w[i] = static_cast<float>(rng.Uniform(-bound, bound));
    }
    for (int k = 0; k < shape_.num_members; ++k) {
      float* b = params + shape_.BiasOffset(l, k);
      for (int o = 0; o < out; ++o) b[o] = static_cast<float>(rng.Uniform(-bound, bound));
    }
  }
}

namespace {

// The backward of a single network split into row tiles (the multi-head actor), layer by layer.
// Splitting the whole pass by row tiles would leave one partial parameter gradient per tile to
// sum afterwards, which for Humanoid's actor costs 0.6 ms of a 3 ms backward at 2 threads.
// Instead stage l is one ParallelFor over
//   - column tasks: layer l's weight rows (output columns) of the gradient, over the whole batch,
//     from dZ_l and the layer's input A_l; and
//   - row tasks: dZ_{l-1} from dZ_l for their rows (or the input gradient at l = 0) and, for the
//     next stage, A_{l-1} rebuilt from the cached hidden rows.
// A and dZ alternate between two full-batch buffers each, so a stage's writes never touch what
// its column tasks read. Column chunks are multiples of 8 columns, fixed by the shape.
template <typename InputRows>
void BackwardSplitByColumns(const EnsembleMlpShape& s, const internal::MemberKernels& fast,
                            const float* params, const EnsembleInput& x, float* buffers,
                            const internal::WorkspaceRefs& refs, const float* d_out,
                            float* d_params, InputGradRange input_grad, InputRows&& d_input_rows,
                            core::ThreadPool& pool) {
  const int batch = x.batch_size, tiles = internal::RowTilesPerMember(s, batch);
  const int64_t act_size = int64_t{batch} * s.activation_multiplier() * s.hidden_dim;
  const int64_t grad_size = int64_t{batch} * MaxWidth(s);
  float* act[2] = {buffers, buffers + act_size};
  float* grad[2] = {buffers + 2 * act_size, buffers + 2 * act_size + grad_size};
  // Input and output gradient of layer l.
  auto layer_input = [&](int l) {
    return l == 0 ? internal::MemberInputRows(s, x, 0, 0)
                  : internal::WholeRows(act[l % 2], s.LayerInDim(l));
  };
  auto layer_grad = [&](int l) {
    return l == s.num_layers - 1 ? d_out : static_cast<const float*>(grad[l % 2]);
  };
  const int last = s.num_layers - 1;
  if (last > 0) {
    pool.ParallelFor(tiles, 1, [&](int64_t begin, int64_t end) {
      for (int64_t t = begin; t < end; ++t) {
        const internal::RowRange rows = internal::RowTile(batch, tiles, static_cast<int>(t));
        fast.rebuild_activations(s, refs, 0, last - 1, rows,
                                 act[last % 2] + int64_t{rows.begin} * s.LayerInDim(last));
      }
    });
  }
  for (int l = last; l >= 0; --l) {
    const int out = s.LayerOutDim(l);
    const int chunk = (out + 8 * tiles - 1) / (8 * tiles) * 8;
    const int col_tasks = (out + chunk - 1) / chunk;
    const bool row_tasks = l > 0 || input_grad.size() > 0;
    pool.ParallelFor(col_tasks + (row_tasks ? tiles : 0), 1, [&](int64_t begin, int64_t end) {
      for (int64_t task = begin; task < end; ++task) {
        if (task < col_tasks) {
          const int c0 = static_cast<int>(task) * chunk;
          fast.param_grad_columns(s, 0, l, batch, layer_grad(l), layer_input(l), c0,
                                  std::min(out, c0 + chunk), d_params);
          continue;
        }
        const internal::RowRange rows =
            internal::RowTile(batch, tiles, static_cast<int>(task - col_tasks));
        const float* dz = layer_grad(l) + int64_t{rows.begin} * out;
        if (l == 0) {
          fast.backward_rows(s, params, 0, 0, rows, dz, input_grad, d_input_rows(0, rows), refs);
          continue;
        }
        fast.backward_rows(s, params, 0, l, rows, dz, input_grad,
                           grad[(l - 1) % 2] + int64_t{rows.begin} * s.hidden_dim, refs);
        if (l - 1 > 0) {
          fast.rebuild_activations(s, refs, 0, l - 2, rows,
                                   act[(l - 1) % 2] + int64_t{rows.begin} * s.LayerInDim(l - 1));
        }
      }
    });
  }
}

void CheckInput(const EnsembleMlpShape& s, const EnsembleInput& x, const EnsembleWorkspace* ws) {
  PBAC_CHECK(x.data != nullptr && x.batch_size >= 1, "ensemble input needs rows (batch_size {})",
             x.batch_size);
  PBAC_CHECK(ws == nullptr || x.batch_size <= ws->max_batch(),
             "batch_size {} exceeds the workspace's max_batch {}", x.batch_size,
             ws ? ws->max_batch() : 0);
  if (x.mode == InputMode::kStateAction) {
    PBAC_CHECK(x.state_dim >= 1 && x.state_dim < s.in_dim && x.actions != nullptr &&
                   x.action_rows.row_stride >= s.in_dim - x.state_dim &&
                   x.action_rows.member_stride >= 0 && x.action_rows.members_per_block >= 1,
               "state-action input: state_dim {} of in_dim {}, actions {}, row stride {}",
               x.state_dim, s.in_dim, static_cast<const void*>(x.actions),
               x.action_rows.row_stride);
  }
}


}  // namespace

void EnsembleMlp::Forward(const float* params, const EnsembleInput& x, float* out,
                          EnsembleWorkspace* ws, core::ThreadPool& pool) const {
  CheckInput(shape_, x, ws);
  const internal::MemberKernels* fast = FastKernels();
  // Without a workspace (inference) the kernels keep the hidden rows in their own scratch.
  const internal::WorkspaceRefs refs{ws ? ws->normalized_.data() : nullptr,
                                     ws ? ws->inv_std_.data() : nullptr,
                                     ws ? ws->max_batch_ : x.batch_size, MaxWidth(shape_)};
  const int tiles = internal::RowTilesPerMember(shape_, x.batch_size);
  pool.ParallelFor(int64_t{shape_.num_members} * tiles, 1, [&](int64_t begin, int64_t end) {
    for (int64_t task = begin; task < end; ++task) {
      const int k = static_cast<int>(task / tiles), t = static_cast<int>(task % tiles);
      fast->forward(shape_, params, x, k, internal::RowTile(x.batch_size, tiles, t), out, refs);
    }
  });
  if (ws) ws->cached_batch_ = x.batch_size;
}

void EnsembleMlp::Backward(const float* params, const EnsembleInput& x, EnsembleWorkspace& ws,
                           const float* d_out, float* d_params, InputGradRange input_grad,
                           float* d_input, core::ThreadPool& pool) const {
  CheckInput(shape_, x, &ws);
  PBAC_CHECK(ws.cached_batch_ == x.batch_size,
             "Backward with batch_size {} after a Forward of {} rows", x.batch_size,
             ws.cached_batch_);
  PBAC_CHECK(input_grad.begin >= 0 && input_grad.end <= shape_.in_dim &&
                 input_grad.begin <= input_grad.end,
             "input gradient columns [{}, {}) outside [0, {})", input_grad.begin, input_grad.end,
             shape_.in_dim);
  PBAC_CHECK(input_grad.size() == 0 || d_input != nullptr, "input gradient requested, no buffer");
  const internal::MemberKernels* fast = FastKernels();
  const internal::WorkspaceRefs refs{ws.normalized_.data(), ws.inv_std_.data(), ws.max_batch_,
                                     MaxWidth(shape_)};
  const int batch = x.batch_size;
  const int ncols = input_grad.size();
  const bool shared = InputGradientIsShared(x);
  const int tiles = internal::RowTilesPerMember(shape_, batch);
  auto d_input_rows = [&](int k, const internal::RowRange& rows) -> float* {
    const int64_t first_row = int64_t{k} * batch + rows.begin;
    return ncols == 0 ? nullptr
           : shared   ? ws.grad_input_.data() + first_row * ncols
                      : d_input + first_row * ncols;
  };
  if (tiles > 1 && d_params != nullptr) {
    BackwardSplitByColumns(shape_, *fast, params, x, ws.single_network_.data(), refs, d_out,
                           d_params, input_grad, d_input_rows, pool);
  } else {
    // One task per member (and row tile, which then computes no parameter gradient).
    pool.ParallelFor(int64_t{shape_.num_members} * tiles, 1, [&](int64_t begin, int64_t end) {
      for (int64_t task = begin; task < end; ++task) {
        const int k = static_cast<int>(task / tiles), t = static_cast<int>(task % tiles);
        const internal::RowRange rows = internal::RowTile(batch, tiles, t);
        fast->backward(shape_, params, x, k, rows, d_out, d_params, input_grad,
                       d_input_rows(k, rows), refs);
      }
    });
  }
  if (shared && ncols > 0) {
    // Sum over members in member order: the same bytes for any thread count.
    const int64_t n = int64_t{batch} * ncols;
    std::memcpy(d_input, ws.grad_input_.data(), sizeof(float) * n);
    for (int k = 1; k < shape_.num_members; ++k) {
      const float* src = ws.grad_input_.data() + k * n;
      for (int64_t i = 0; i < n; ++i) d_input[i] += src[i];
    }
  }
}

}  // namespace pbac::kernels
