// Block helpers over the Simd vocabulary, shared by the ISA bodies (kernels/simd/*.inc): included
// inside the ISA's namespace after its Simd header, before the body; nothing may be included here.

// `count` (1..kLanes) floats at p: a full vector, or a masked short block that reads zeros beyond
// its end and writes nothing there.
inline Simd::V LoadN(const float* p, int count) {
  return count == Simd::kLanes ? Simd::Load(p) : Simd::LoadPartial(p, count);
}
inline void StoreN(float* p, Simd::V v, int count) {
  if (count == Simd::kLanes) {
    Simd::Store(p, v);
  } else {
    Simd::StorePartial(p, v, count);
  }
}
// Floats in the block starting at j of a row of n.
inline int BlockCount(int64_t n, int64_t j) {
  return n - j < Simd::kLanes ? static_cast<int>(n - j) : Simd::kLanes;
}
