#include "kernels/ref/ensemble_mlp_ref.h"

#include <cmath>
#include <vector>

#include "core/error.h"

namespace pbac::kernels::ref {
namespace {

constexpr double kLayerNormEps = 1e-5;

// One row through one member, keeping every intermediate.
template <typename T>
struct RowTrace {
  std::vector<std::vector<double>> input;   // input of each Linear layer
  std::vector<std::vector<double>> normed;  // hidden layers: LayerNorm output (or z)
  std::vector<double> inv_std;              // hidden layers: 1/sqrt(var + eps) (1 without LN)
  std::vector<double> output;
};

template <typename T>
RowTrace<T> TraceRow(const EnsembleMlpShape& s, const T* params, const T* x_row, int member) {
  RowTrace<T> t;
  std::vector<double> a(x_row, x_row + s.in_dim);
  for (int l = 0; l < s.num_layers; ++l) {
    const int in = s.LayerInDim(l), out = s.LayerOutDim(l);
    const T* w = params + s.WeightOffset(l, member);
    const T* b = params + s.BiasOffset(l, member);
    std::vector<double> z(out);
    for (int o = 0; o < out; ++o) {
      double acc = b[o];
      for (int i = 0; i < in; ++i) acc += double{w[o * in + i]} * a[i];
      z[o] = acc;
    }
    t.input.push_back(a);
    if (l == s.num_layers - 1) {
      t.output = z;
      break;
    }
    double inv_std = 1.0;
    if (s.layer_norm) {
      double mean = 0, var = 0;
      for (double v : z) mean += v;
      mean /= out;
      for (double v : z) var += (v - mean) * (v - mean);
      var /= out;
      inv_std = 1.0 / std::sqrt(var + kLayerNormEps);
      for (double& v : z) v = (v - mean) * inv_std;
    }
    t.normed.push_back(z);
    t.inv_std.push_back(inv_std);
    a.assign(s.LayerInDim(l + 1), 0.0);
    for (int o = 0; o < out; ++o) {
      a[o] = z[o] > 0 ? z[o] : 0.0;
      if (s.activation == Activation::kCrelu) a[out + o] = z[o] < 0 ? -z[o] : 0.0;
    }
  }
  return t;
}

template <typename T>
const T* InputRow(const EnsembleMlpShape& s, const T* x, InputMode mode, int batch_size, int member,
                  int row) {
  PBAC_CHECK(mode != InputMode::kStateAction, "the reference takes concatenated rows");
  const int64_t member_offset = mode == InputMode::kShared ? 0 : int64_t{member} * batch_size;
  return x + (member_offset + row) * s.in_dim;
}

}  // namespace

template <typename T>
void EnsembleForward(const EnsembleMlpShape& s, const T* params, const T* x, InputMode mode,
                     int batch_size, T* out) {
  for (int k = 0; k < s.num_members; ++k) {
    for (int r = 0; r < batch_size; ++r) {
      const RowTrace<T> t = TraceRow(s, params, InputRow(s, x, mode, batch_size, k, r), k);
      for (int o = 0; o < s.out_dim; ++o) {
        out[(int64_t{k} * batch_size + r) * s.out_dim + o] = static_cast<T>(t.output[o]);
      }
    }
  }
}

template <typename T>
void EnsembleBackward(const EnsembleMlpShape& s, const T* params, const T* x, InputMode mode,
                      int batch_size, const T* d_out, T* d_params, InputGradRange input_grad,
                      T* d_input) {
  std::vector<double> grads(s.NumParams(), 0.0);
  const int ncols = input_grad.size();
  const int64_t d_input_size =
      int64_t{mode == InputMode::kShared ? 1 : s.num_members} * batch_size * ncols;
  std::vector<double> d_in(d_input_size, 0.0);
  for (int k = 0; k < s.num_members; ++k) {
    for (int r = 0; r < batch_size; ++r) {
      const RowTrace<T> t = TraceRow(s, params, InputRow(s, x, mode, batch_size, k, r), k);
      std::vector<double> dz(d_out + (int64_t{k} * batch_size + r) * s.out_dim,
                             d_out + (int64_t{k} * batch_size + r + 1) * s.out_dim);
      for (int l = s.num_layers - 1; l >= 0; --l) {
        const int in = s.LayerInDim(l), out = s.LayerOutDim(l);
        const T* w = params + s.WeightOffset(l, k);
        double* gw = grads.data() + s.WeightOffset(l, k);
        double* gb = grads.data() + s.BiasOffset(l, k);
        const std::vector<double>& a = t.input[l];
        for (int o = 0; o < out; ++o) {
          gb[o] += dz[o];
          for (int i = 0; i < in; ++i) gw[o * in + i] += dz[o] * a[i];
        }
        std::vector<double> da(in, 0.0);
        for (int o = 0; o < out; ++o) {
          for (int i = 0; i < in; ++i) da[i] += dz[o] * w[o * in + i];
        }
        if (l == 0) {
          const int64_t row = (mode == InputMode::kShared ? 0 : int64_t{k} * batch_size) + r;
          for (int c = 0; c < ncols; ++c) d_in[row * ncols + c] += da[input_grad.begin + c];
          break;
        }
        // Activation backward, then LayerNorm backward: dz of the previous layer.
        const std::vector<double>& h = t.normed[l - 1];
        const int width = s.hidden_dim;
        std::vector<double> dh(width);
        for (int j = 0; j < width; ++j) {
          dh[j] = h[j] > 0 ? da[j] : 0.0;
          if (s.activation == Activation::kCrelu && h[j] < 0) dh[j] -= da[width + j];
        }
        if (s.layer_norm) {
          double mean_dh = 0, mean_dh_h = 0;
          for (int j = 0; j < width; ++j) {
            mean_dh += dh[j];
            mean_dh_h += dh[j] * h[j];
          }
          mean_dh /= width;
          mean_dh_h /= width;
          for (int j = 0; j < width; ++j) {
            dh[j] = t.inv_std[l - 1] * (dh[j] - mean_dh - h[j] * mean_dh_h);
          }
        }
        dz = dh;
      }
    }
  }
  if (d_params != nullptr) {
    for (int64_t i = 0; i < s.NumParams(); ++i) d_params[i] = static_cast<T>(grads[i]);
  }
  for (int64_t i = 0; i < d_input_size; ++i) d_input[i] = static_cast<T>(d_in[i]);
}

template void EnsembleForward<float>(const EnsembleMlpShape&, const float*, const float*,
                                     InputMode, int, float*);
template void EnsembleForward<double>(const EnsembleMlpShape&, const double*, const double*,
                                      InputMode, int, double*);
template void EnsembleBackward<float>(const EnsembleMlpShape&, const float*, const float*,
                                      InputMode, int, const float*, float*, InputGradRange, float*);
template void EnsembleBackward<double>(const EnsembleMlpShape&, const double*, const double*,
                                       InputMode, int, const double*, double*, InputGradRange,
                                       double*);

}  // namespace pbac::kernels::ref
