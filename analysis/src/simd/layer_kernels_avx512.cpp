// The layer kernels built for AVX-512F + FMA (analysis/CMakeLists.txt sets the flags for this
// file only); layer_kernels.hpp chooses at run time whether they run.
#define ANEMONE_KERNEL_NS avx512
#define ANEMONE_KERNEL_AVX512 1

#include <immintrin.h>
#include <sleef.h>

#include "simd/layer_kernels.hpp"
#include "simd/layer_kernels.inc"
