#pragma once
// The network's hot loops: one layer's forward pass (eqs. 1-3) and its backpropagation through
// time, on packed buffers. DynamicNetwork (network.cpp) packs parameters and owns the buffers;
// these kernels only compute.
//
// Layout. Neurons are padded to a multiple of kLanes = 8 (one AVX-512 register of doubles);
// every buffer is column-major with `stride` rows: entry (neuron j, column k) is at
// [k * stride + j]. Padding neurons have zero parameters, so their phi, gamma and y are exactly
// zero and they add nothing downstream. A layer's input buffer has `in_stride` rows (the
// previous layer's padded size, or the padded input count).
//
// The work is done block by block (8 neurons at a time) through all time steps: neurons of a
// layer are independent in eq. (2) and in its adjoint, so a block's recursion runs with its
// accumulators in registers. Summation orders are fixed by the shapes alone (never by threads),
// and documented where they differ from the textbook order.
//
// Two builds of the same source (layer_kernels.inc): one compiled for AVX-512F + FMA, one with
// the project's default flags. The AVX-512 build runs when the CPU has AVX-512F and
// ANEMONE_SIMD is not set to "generic"; the choice is made once per process, so every thread and
// call of a process computes alike. The two builds round differently (FMA contraction), so a
// seed reproduces bit for bit on one machine and build, as the determinism contract states.
// The AVX-512 build exists only on x86-64 (analysis/CMakeLists.txt defines
// ANEMONE_AVX512_KERNELS there); elsewhere (arm64) the generic build is the only one.

#include <cstddef>

namespace anemone::analysis::simd {

constexpr int kLanes = 8;

// One layer's packed parameters (all arrays 64-byte aligned, padding entries zero).
struct LayerParams {
  int n = 0;          // real neurons
  int stride = 0;     // padded(n): rows of this layer's buffers
  int m = 0;          // real inputs
  int in_stride = 0;  // rows of the input buffer
  int P = 0, Q = 0;
  bool single_input = false;   // phi_j = w_j x_j (the paper's input layer)
  bool tanh = true;            // F = tanh, else identity
  const double* W = nullptr;   // single_input: stride; else m columns of stride: W[i*stride + j]
  const double* WT = nullptr;  // not single_input: n rows of in_stride: WT[j*in_stride + i]
  const double* c = nullptr;   // stride (zeros without bias)
  const double* B = nullptr;   // Q+1 columns of stride: b_q at [q*stride + j]
  const double* A = nullptr;   // P columns of stride: a_p at [(p-1)*stride + j]
  const double* g = nullptr;   // stride
};

// Gradients of one layer, same layouts as the parameters (A in raw-a coordinates). Written, not
// accumulated.
struct LayerGradients {
  double* W = nullptr;
  double* c = nullptr;
  double* B = nullptr;
  double* A = nullptr;
  double* g = nullptr;
};

// Forward over T steps. X: in_stride x T. phi: stride x (Q + T) and gamma: stride x (P + T),
// whose first Q (P) columns hold the initial state on entry. y: stride x T receives F(g gamma).
struct ForwardBuffers {
  const double* X;
  double* phi;
  double* gamma;
  double* y;
};

// Backward over T steps. ybar: stride x T, dJ/dy on entry (overwritten). delta: stride x
// (T + max(P, Q)) scratch. phibar: stride x T scratch. prev_ybar: in_stride x T receives
// dJ/dX when non-null. scratch: at least 8 * (P + Q + 2) doubles, 64-byte aligned.
struct BackwardBuffers {
  const double* X;
  const double* phi;
  const double* gamma;
  const double* y;
  double* ybar;
  double* delta;
  double* phibar;
  double* prev_ybar;
  double* scratch;
};

#if ANEMONE_AVX512_KERNELS
namespace avx512 {
void forward(const LayerParams& p, std::ptrdiff_t T, const ForwardBuffers& b);
void backward(const LayerParams& p, std::ptrdiff_t T, const BackwardBuffers& b,
              const LayerGradients& grad);
}  // namespace avx512
#endif

namespace generic {
void forward(const LayerParams& p, std::ptrdiff_t T, const ForwardBuffers& b);
void backward(const LayerParams& p, std::ptrdiff_t T, const BackwardBuffers& b,
              const LayerGradients& grad);
}  // namespace generic

// The inline helpers below stay out of the AVX-512 file: compiled there, the linker could keep
// that copy for the whole program.
#ifndef ANEMONE_KERNEL_AVX512

constexpr int padded(int n) { return (n + kLanes - 1) / kLanes * kLanes; }

// True when the AVX-512 build runs in this process (built, CPU support, ANEMONE_SIMD !=
// "generic"); always false where it is not built.
bool use_avx512();

inline void forward(const LayerParams& p, std::ptrdiff_t T, const ForwardBuffers& b) {
#if ANEMONE_AVX512_KERNELS
  if (use_avx512()) {
    avx512::forward(p, T, b);
    return;
  }
#endif
  generic::forward(p, T, b);
}

inline void backward(const LayerParams& p, std::ptrdiff_t T, const BackwardBuffers& b,
                     const LayerGradients& grad) {
#if ANEMONE_AVX512_KERNELS
  if (use_avx512()) {
    avx512::backward(p, T, b, grad);
    return;
  }
#endif
  generic::backward(p, T, b, grad);
}

#endif  // ANEMONE_KERNEL_AVX512

}  // namespace anemone::analysis::simd
