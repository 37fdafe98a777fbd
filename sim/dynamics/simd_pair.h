// Two doubles in one SIMD register (Pair), for the SSE2 forms of BlockLdlt's and ContactHessian's
// 3D kernels, and four (Quad), for the passes of L-BFGS and the 3D force loop, whose one body
// compiles into SSE2 (two operations of two lanes per Quad operation) and AVX2 (one of four):
// GCC's and Clang's vector extension, SSE2 on x86-64 and NEON on AArch64, loaded and stored
// unaligned. Its arithmetic is lane by lane IEEE, without fused multiply-adds unless the target
// has them and contraction is allowed.
//
// YS_SIMD_AVX2 is defined where kernels may also be compiled for AVX2 ([[gnu::target("avx2")]])
// and chosen at run time with cpu_has_avx2() (those kernels, and L-BFGS's passes).
#pragma once

#include <cstring>

#if defined(__x86_64__) && defined(__GNUC__)
#define YS_SIMD_AVX2 1
#endif

namespace sim::simd {

// Whether the processor runs AVX2, asked once (__builtin_cpu_init first, in case this runs
// before the constructors that would have called it).
inline bool cpu_has_avx2() {
#ifdef YS_SIMD_AVX2
  static const bool has = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") != 0;
  }();
  return has;
#else
  return false;
#endif
}

using Pair = double __attribute__((vector_size(16)));

inline Pair load(const double* p) {
  Pair v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

inline void store(double* p, Pair v) { std::memcpy(p, &v, sizeof v); }

inline Pair splat(double v) { return Pair{v, v}; }

using Quad = double __attribute__((vector_size(32)));

// Without AVX a Quad is passed and returned differently from with it (GCC's -Wpsabi, here and
// at every call): these helpers are always inlined, never called through an ABI, and the files
// that call them switch the warning off for themselves.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"

[[gnu::always_inline]] inline Quad load4(const double* p) {
  Quad v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

[[gnu::always_inline]] inline void store4(double* p, const Quad& v) {
  std::memcpy(p, &v, sizeof v);
}

[[gnu::always_inline]] inline Quad splat4(double v) { return Quad{v, v, v, v}; }

#pragma GCC diagnostic pop

}  // namespace sim::simd
