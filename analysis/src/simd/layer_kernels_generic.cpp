// The layer kernels built with the project's default flags, for CPUs without AVX-512 (or with
// ANEMONE_SIMD=generic, or other than x86-64), and the run-time choice between the two builds.
#include <math.h>  // ::tanh only: the kernels use no standard-library templates (see the .inc)

#include <cstdlib>
#include <cstring>

#include "simd/layer_kernels.hpp"

#define ANEMONE_KERNEL_NS generic
#include "simd/layer_kernels.inc"

namespace anemone::analysis::simd {

bool use_avx512() {
#if ANEMONE_AVX512_KERNELS
  static const bool chosen = [] {
    const char* forced = std::getenv("ANEMONE_SIMD");
    if (forced && std::strcmp(forced, "generic") == 0) return false;
    return static_cast<bool>(__builtin_cpu_supports("avx512f"));
  }();
  return chosen;
#else
  return false;
#endif
}

}  // namespace anemone::analysis::simd
