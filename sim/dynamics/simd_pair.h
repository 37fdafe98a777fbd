// Two doubles in one SIMD register, for the hand-vectorised loops of the dynamics (L-BFGS's
// passes, BlockLdlt's and ContactHessian's 3D kernels): GCC's and Clang's vector extension, SSE2
// on x86-64 and NEON on AArch64, loaded and stored unaligned. Its arithmetic is lane by lane
// IEEE, without fused multiply-adds unless the target has them and contraction is allowed.
#pragma once

#include <cstring>

namespace sim::simd {

using Pair = double __attribute__((vector_size(16)));

inline Pair load(const double* p) {
  Pair v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

inline void store(double* p, Pair v) { std::memcpy(p, &v, sizeof v); }

inline Pair splat(double v) { return Pair{v, v}; }

}  // namespace sim::simd
