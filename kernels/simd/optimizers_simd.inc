// Adam and Polyak element passes over the Simd vocabulary (kernels/x86/simd_*.h), compiled once
// per ISA: optimizers_avx2.cc and optimizers_avx512.cc include this inside their namespace.
// Nothing may be included here.
//
// Every element takes the same vector operations in the same order, the last block through
// masked loads and stores, so results depend neither on n, alignment or chunking nor on the
// ISA's lane count (AVX2 and AVX-512 give the same bytes; both use FMA for the moment updates
// and Polyak, so they may differ from the scalar path by an ulp).

void AdamUpdate(const AdamCoefficients& c, float* params, const float* grads, float* m, float* v,
                int64_t n) {
  using V = Simd::V;
  const V beta1 = Simd::Set1(c.beta1), one_minus_beta1 = Simd::Set1(c.one_minus_beta1);
  const V beta2 = Simd::Set1(c.beta2), one_minus_beta2 = Simd::Set1(c.one_minus_beta2);
  const V step_size = Simd::Set1(c.step_size), bc2_sqrt = Simd::Set1(c.bias_correction2_sqrt);
  const V eps = Simd::Set1(c.eps);
  for (int64_t i = 0; i < n; i += Simd::kLanes) {
    const int count = BlockCount(n, i);
    const V g = LoadN(grads + i, count);
    const V mi = Simd::Fmadd(one_minus_beta1, g, Simd::Mul(beta1, LoadN(m + i, count)));
    const V vi = Simd::Fmadd(Simd::Mul(one_minus_beta2, g), g,
                             Simd::Mul(beta2, LoadN(v + i, count)));
    const V denom = Simd::Add(Simd::Div(Simd::Sqrt(vi), bc2_sqrt), eps);
    const V p = Simd::Sub(LoadN(params + i, count),
                          Simd::Div(Simd::Mul(step_size, mi), denom));
    StoreN(m + i, mi, count);
    StoreN(v + i, vi, count);
    StoreN(params + i, p, count);
  }
}

void PolyakUpdate(float tau, float one_minus_tau, const float* online, float* target, int64_t n) {
  const Simd::V t = Simd::Set1(tau), omt = Simd::Set1(one_minus_tau);
  for (int64_t i = 0; i < n; i += Simd::kLanes) {
    const int count = BlockCount(n, i);
    StoreN(target + i,
                 Simd::Fmadd(t, LoadN(online + i, count),
                             Simd::Mul(omt, LoadN(target + i, count))),
                 count);
  }
}
