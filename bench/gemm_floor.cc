#include "bench/gemm_floor.h"

#include <random>
#include <vector>

#include "kernels/gemm.h"

namespace pbac::bench {

using kernels::Gemm;
using kernels::Op;

struct GemmFloor::Impl {
  kernels::EnsembleMlpShape shape;
  int batch, tasks, rows_per_task;
  // Per (layer, task), row-major: weights [out x in], their gradient, the layer's input
  // [rows x in], its output / output gradient [rows x out], the input gradient [rows x in].
  std::vector<std::vector<float>> w, dw, in, out, dx;

  size_t Index(int l, int64_t t) const {
    return static_cast<size_t>(l) * static_cast<size_t>(tasks) + static_cast<size_t>(t);
  }
  const float* Weights(int l, int64_t t) const {
    return w[Index(l, shape.num_members > 1 ? t : 0)].data();
  }
};

GemmFloor::GemmFloor(const kernels::EnsembleMlpShape& s, int batch_size)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.shape = s;
  m.batch = batch_size;
  m.tasks = s.num_members > 1 ? s.num_members : 4;
  m.rows_per_task = s.num_members > 1 ? batch_size : (batch_size + 3) / 4;
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  auto random = [&](size_t n, float scale) {
    std::vector<float> v(n);
    for (float& x : v) x = scale * uniform(rng);
    return v;
  };
  const size_t rows = static_cast<size_t>(m.rows_per_task);
  for (int l = 0; l < s.num_layers; ++l) {
    const size_t in = static_cast<size_t>(s.LayerInDim(l)), out = static_cast<size_t>(s.LayerOutDim(l));
    for (int t = 0; t < m.tasks; ++t) {
      m.w.push_back(random(out * in, 0.05f));
      m.dw.emplace_back(out * in);
      m.in.push_back(random(rows * in, 1.0f));
      m.out.push_back(random(rows * out, 1.0f));
      m.dx.emplace_back(rows * in);
    }
  }
}

GemmFloor::~GemmFloor() = default;

void GemmFloor::Forward(core::ThreadPool& pool) {
  Impl& m = *impl_;
  pool.ParallelFor(m.tasks, 1, [&](int64_t begin, int64_t end) {
    for (int64_t t = begin; t < end; ++t) {
      for (int l = 0; l < m.shape.num_layers; ++l) {
        const int in = m.shape.LayerInDim(l), out = m.shape.LayerOutDim(l);
        const size_t i = m.Index(l, t);
        Gemm(Op::kNone, Op::kTranspose, m.rows_per_task, out, in, m.in[i].data(), in,
             m.Weights(l, t), in, m.out[i].data(), out);
      }
    }
  });
}

void GemmFloor::BackwardParams(core::ThreadPool& pool) {
  Impl& m = *impl_;
  pool.ParallelFor(m.tasks, 1, [&](int64_t begin, int64_t end) {
    for (int64_t t = begin; t < end; ++t) {
      for (int l = m.shape.num_layers - 1; l >= 0; --l) {
        const int in = m.shape.LayerInDim(l), out = m.shape.LayerOutDim(l);
        const size_t i = m.Index(l, t);
        Gemm(Op::kTranspose, Op::kNone, out, in, m.rows_per_task, m.out[i].data(), out,
             m.in[i].data(), in, m.dw[i].data(), in);
        if (l > 0) {
          Gemm(Op::kNone, Op::kNone, m.rows_per_task, in, out, m.out[i].data(), out,
               m.Weights(l, t), in, m.dx[i].data(), in);
        }
      }
    }
  });
}

void GemmFloor::BackwardToInput(core::ThreadPool& pool, int input_cols) {
  Impl& m = *impl_;
  pool.ParallelFor(m.tasks, 1, [&](int64_t begin, int64_t end) {
    for (int64_t t = begin; t < end; ++t) {
      for (int l = m.shape.num_layers - 1; l >= 0; --l) {
        const int in = m.shape.LayerInDim(l), out = m.shape.LayerOutDim(l);
        const int skip = l > 0 ? 0 : in - input_cols;  // layer 0: only the last input_cols
        const size_t i = m.Index(l, t);
        Gemm(Op::kNone, Op::kNone, m.rows_per_task, in - skip, out, m.out[i].data(), out,
             m.Weights(l, t) + skip, in, m.dx[i].data() + skip, in);
      }
    }
  });
}

double GemmFloor::ForwardFlops() const { return impl_->shape.ForwardFlops(impl_->batch); }

double GemmFloor::BackwardParamsFlops() const {
  const auto& s = impl_->shape;
  return 2.0 * ForwardFlops() -
         2.0 * impl_->batch * s.num_members * s.LayerInDim(0) * s.LayerOutDim(0);
}

double GemmFloor::BackwardToInputFlops(int input_cols) const {
  const auto& s = impl_->shape;
  return ForwardFlops() -
         2.0 * impl_->batch * s.num_members * (s.LayerInDim(0) - input_cols) * s.LayerOutDim(0);
}

}  // namespace pbac::bench
