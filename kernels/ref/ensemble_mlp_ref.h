// Scalar reference of the ensemble MLP: the test oracle for kernels/ensemble_mlp.h.
// Plain loops, one row at a time, double accumulation; T = float (against the fast path) or
// double (against finite differences). Same shapes, layouts and semantics as EnsembleMlp.
// Allocates; not for hot paths. `mode` is kShared or kPerMember: a state-action input is
// given as the per-member rows it stands for, concatenated.
#pragma once

#include "kernels/ensemble_mlp.h"

namespace pbac::kernels::ref {

template <typename T>
void EnsembleForward(const EnsembleMlpShape& shape, const T* params, const T* x, InputMode mode,
                     int batch_size, T* out);

template <typename T>
void EnsembleBackward(const EnsembleMlpShape& shape, const T* params, const T* x, InputMode mode,
                      int batch_size, const T* d_out, T* d_params, InputGradRange input_grad,
                      T* d_input);

}  // namespace pbac::kernels::ref
