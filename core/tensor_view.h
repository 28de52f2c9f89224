// Non-owning row-major matrix views: (pointer, rows, cols), rows contiguous.
//
//   core::MatrixView<const float> actions(data, num_envs, act_dim);
//   const float* a = actions.row(env);
#pragma once

#include <cstdint>

namespace pbac::core {

template <typename T>
struct MatrixView {
  T* data = nullptr;
  int64_t rows = 0;
  int64_t cols = 0;

  MatrixView() = default;
  MatrixView(T* data_, int64_t rows_, int64_t cols_) : data(data_), rows(rows_), cols(cols_) {}
  // A view of const T from a view of T.
  template <typename U>
  MatrixView(const MatrixView<U>& other)  // NOLINT(google-explicit-constructor)
      : data(other.data), rows(other.rows), cols(other.cols) {}

  int64_t size() const { return rows * cols; }
  T* row(int64_t r) const { return data + r * cols; }
};

}  // namespace pbac::core
