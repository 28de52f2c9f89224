#include "kernels/ensemble_mlp.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <malloc.h>

#include "core/config.h"
#include "core/cpu_features.h"
#include "core/error.h"
#include "kernels/internal/ensemble_mlp_impl.h"
#include "kernels/ref/ensemble_mlp_ref.h"

namespace pbac::kernels {
namespace {

// Eigen's GEMM allocates its packing buffers (~256 KB for these shapes) on the heap at every
// product. With glibc's default thresholds each free hands the top of the heap back to the
// kernel (brk) and the next product faults fresh zeroed pages in again: a third of an update's
// time was system time. Keeping freed memory in the process (no trim below 256 MB, no mmap
// below 32 MB, glibc's maximum) makes those allocations plain reuse. Process-wide, set once
// when the kernels are loaded; large buffers (replay, parameters) are allocated once anyway.
const bool kAllocatorTuned = [] {
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  return true;
}();

// The AVX2 member kernels, or null when this CPU (or PBAC_ISA) rules them out.
const internal::MemberKernels* FastKernels() {
#ifdef PBAC_HAVE_AVX2
  if (core::ActiveIsa() == core::Isa::kAvx2Fma) return &internal::avx2::kMemberKernels;
#endif
  return nullptr;
}

int MaxWidth(const EnsembleMlpShape& s) {
  int width = 0;
  for (int l = 0; l < s.num_layers; ++l) width = std::max({width, s.LayerInDim(l), s.LayerOutDim(l)});
  return width;
}

}  // namespace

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

EnsembleWorkspace::EnsembleWorkspace(const EnsembleMlp& mlp, int max_batch)
    : max_batch_(max_batch) {
  const EnsembleMlpShape& s = mlp.shape();
  core::RequireConfig(max_batch >= 1, "max_batch", max_batch, "an integer >= 1");
  const int64_t hidden_layers = s.num_layers - 1;
  const int64_t rows = int64_t{s.num_members} * max_batch;
  normalized_.resize(hidden_layers * rows * s.hidden_dim);
  activated_.resize(hidden_layers * rows * s.activation_multiplier() * s.hidden_dim);
  inv_std_.resize(hidden_layers * rows);
  grad_a_.resize(rows * MaxWidth(s));
  grad_z_.resize(rows * MaxWidth(s));
  grad_input_.resize(rows * s.in_dim);
  const int max_tiles = internal::RowTilesPerMember(s, max_batch);
  if (max_tiles > 1) tile_grads_.resize(max_tiles * s.NumParams());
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

internal::WorkspaceRefs Refs(const EnsembleMlpShape& s, std::vector<float>& normalized,
                             std::vector<float>& activated, std::vector<float>& inv_std,
                             std::vector<float>& grad_a, std::vector<float>& grad_z,
                             std::vector<float>& grad_input, int max_batch) {
  return {normalized.data(), activated.data(), inv_std.data(), grad_a.data(),
          grad_z.data(),     grad_input.data(), max_batch,     MaxWidth(s)};
}

void CheckInput(const EnsembleMlpShape& s, const EnsembleInput& x, const EnsembleWorkspace* ws) {
  PBAC_CHECK(x.data != nullptr && x.batch_size >= 1, "ensemble input needs rows (batch_size {})",
             x.batch_size);
  PBAC_CHECK(ws == nullptr || x.batch_size <= ws->max_batch(),
             "batch_size {} exceeds the workspace's max_batch {}", x.batch_size,
             ws ? ws->max_batch() : 0);
  (void)s;
}

}  // namespace

void EnsembleMlp::Forward(const float* params, const EnsembleInput& x, float* out,
                          EnsembleWorkspace* ws, core::ThreadPool& pool) const {
  CheckInput(shape_, x, ws);
  const internal::MemberKernels* fast = FastKernels();
  if (fast == nullptr) {
    ref::EnsembleForward(shape_, params, x.data, x.mode, x.batch_size, out);
    if (ws) ws->cached_batch_ = x.batch_size;
    return;
  }
  // Inference without a workspace still needs the hidden buffers: use a local one.
  EnsembleWorkspace* cache = ws;
  std::unique_ptr<EnsembleWorkspace> local;
  if (cache == nullptr) {
    local = std::make_unique<EnsembleWorkspace>(*this, x.batch_size);
    cache = local.get();
  }
  const internal::WorkspaceRefs refs =
      Refs(shape_, cache->normalized_, cache->activated_, cache->inv_std_, cache->grad_a_,
           cache->grad_z_, cache->grad_input_, cache->max_batch_);
  const int tiles = internal::RowTilesPerMember(shape_, x.batch_size);
  pool.ParallelFor(int64_t{shape_.num_members} * tiles, 1, [&](int64_t begin, int64_t end) {
    for (int64_t task = begin; task < end; ++task) {
      const int k = static_cast<int>(task / tiles), t = static_cast<int>(task % tiles);
      fast->forward(shape_, params, x, k, internal::RowTile(x.batch_size, tiles, t), out, refs);
    }
  });
  cache->cached_batch_ = x.batch_size;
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
  if (fast == nullptr) {
    ref::EnsembleBackward(shape_, params, x.data, x.mode, x.batch_size, d_out, d_params,
                          input_grad, d_input);
    return;
  }
  const internal::WorkspaceRefs refs =
      Refs(shape_, ws.normalized_, ws.activated_, ws.inv_std_, ws.grad_a_, ws.grad_z_,
           ws.grad_input_, ws.max_batch_);
  const int batch = x.batch_size;
  const int ncols = input_grad.size();
  const bool shared = x.mode == InputMode::kShared;
  // With several row tiles per member, each tile writes its own copy of the gradient and the
  // copies are summed in tile order below.
  const int tiles = internal::RowTilesPerMember(shape_, batch);
  const int64_t num_params = shape_.NumParams();
  pool.ParallelFor(int64_t{shape_.num_members} * tiles, 1, [&](int64_t begin, int64_t end) {
    for (int64_t task = begin; task < end; ++task) {
      const int k = static_cast<int>(task / tiles), t = static_cast<int>(task % tiles);
      const internal::RowRange rows = internal::RowTile(batch, tiles, t);
      const int64_t first_row = int64_t{k} * batch + rows.begin;
      float* d_input_rows = ncols == 0 ? nullptr
                            : shared   ? refs.grad_input + first_row * ncols
                                       : d_input + first_row * ncols;
      float* grads = tiles == 1 || d_params == nullptr ? d_params
                                                        : ws.tile_grads_.data() + t * num_params;
      fast->backward(shape_, params, x, k, rows, d_out, grads, input_grad, d_input_rows, refs);
    }
  });
  if (tiles > 1 && d_params != nullptr) {
    constexpr int64_t kChunk = 16384;
    pool.ParallelFor(num_params, kChunk, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) {
        float sum = ws.tile_grads_[i];
        for (int t = 1; t < tiles; ++t) sum += ws.tile_grads_[t * num_params + i];
        d_params[i] = sum;
      }
    });
  }
  if (shared && ncols > 0) {
    // Sum over members in member order: the same bytes for any thread count.
    const int64_t n = int64_t{batch} * ncols;
    std::memcpy(d_input, refs.grad_input, sizeof(float) * n);
    for (int k = 1; k < shape_.num_members; ++k) {
      const float* src = refs.grad_input + k * n;
      for (int64_t i = 0; i < n; ++i) d_input[i] += src[i];
    }
  }
}

}  // namespace pbac::kernels
