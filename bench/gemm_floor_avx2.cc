#include "bench/gemm_floor.h"

#include <vector>

#include <Eigen/Core>

namespace pbac::bench {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct GemmFloor::Impl {
  kernels::EnsembleMlpShape shape;
  int batch, tasks, rows_per_task;
  // Per (layer, task): weights [out x in], grads, layer input [rows x in], output/dZ, dX.
  std::vector<RowMatrix> w, dw, in, out, dx;

  size_t Index(int l, int64_t t) const { return static_cast<size_t>(l) * tasks + static_cast<size_t>(t); }
  const RowMatrix& Weights(int l, int64_t t) const {
    return w[Index(l, shape.num_members > 1 ? t : 0)];
  }
};

GemmFloor::GemmFloor(const kernels::EnsembleMlpShape& s, int batch_size)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.shape = s;
  m.batch = batch_size;
  m.tasks = s.num_members > 1 ? s.num_members : 4;
  m.rows_per_task = s.num_members > 1 ? batch_size : (batch_size + 3) / 4;
  for (int l = 0; l < s.num_layers; ++l) {
    for (int t = 0; t < m.tasks; ++t) {
      m.w.emplace_back(RowMatrix::Random(s.LayerOutDim(l), s.LayerInDim(l)) * 0.05f);
      m.dw.emplace_back(s.LayerOutDim(l), s.LayerInDim(l));
      m.in.emplace_back(RowMatrix::Random(m.rows_per_task, s.LayerInDim(l)));
      m.out.emplace_back(RowMatrix::Random(m.rows_per_task, s.LayerOutDim(l)));
      m.dx.emplace_back(m.rows_per_task, s.LayerInDim(l));
    }
  }
}

GemmFloor::~GemmFloor() = default;

void GemmFloor::Forward(core::ThreadPool& pool) {
  Impl& m = *impl_;
  pool.ParallelFor(m.tasks, 1, [&](int64_t begin, int64_t end) {
    for (int64_t t = begin; t < end; ++t) {
      for (int l = 0; l < m.shape.num_layers; ++l) {
        m.out[m.Index(l, t)].noalias() = m.in[m.Index(l, t)] * m.Weights(l, t).transpose();
      }
    }
  });
}

void GemmFloor::BackwardParams(core::ThreadPool& pool) {
  Impl& m = *impl_;
  pool.ParallelFor(m.tasks, 1, [&](int64_t begin, int64_t end) {
    for (int64_t t = begin; t < end; ++t) {
      for (int l = m.shape.num_layers - 1; l >= 0; --l) {
        const size_t i = m.Index(l, t);
        m.dw[i].noalias() = m.out[i].transpose() * m.in[i];
        if (l > 0) m.dx[i].noalias() = m.out[i] * m.Weights(l, t);
      }
    }
  });
}

void GemmFloor::BackwardToInput(core::ThreadPool& pool, int input_cols) {
  Impl& m = *impl_;
  pool.ParallelFor(m.tasks, 1, [&](int64_t begin, int64_t end) {
    for (int64_t t = begin; t < end; ++t) {
      for (int l = m.shape.num_layers - 1; l >= 0; --l) {
        const size_t i = m.Index(l, t);
        if (l > 0) {
          m.dx[i].noalias() = m.out[i] * m.Weights(l, t);
        } else {
          m.dx[i].rightCols(input_cols).noalias() =
              m.out[i] * m.Weights(l, t).rightCols(input_cols);
        }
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
