// The layer kernels of layer_kernels.hpp. This file is compiled twice, by
// layer_kernels_avx512.cpp (AVX-512F + FMA, ANEMONE_KERNEL_AVX512 defined) and by
// layer_kernels_generic.cpp (default flags), each with its own ANEMONE_KERNEL_NS.
//
// Nothing here uses the standard library: every function but the two entry points has internal
// linkage, so no inline or template code compiled for AVX-512 can be merged by the linker into
// the rest of the program (a one-definition-rule hazard with per-file instruction sets).
//
// Vectors are GCC vector extensions of 8 doubles: one register with AVX-512, four SSE2
// operations in the generic build. Loads and stores go through memcpy (unaligned-safe; the
// buffers are 64-byte aligned, so they are single aligned moves in practice).

namespace anemone::analysis::simd::ANEMONE_KERNEL_NS {
namespace {

typedef double vd __attribute__((vector_size(64)));

inline vd load(const double* p) {
  vd v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}
inline void store(double* p, vd v) { __builtin_memcpy(p, &v, sizeof v); }
inline vd splat(double s) { return vd{s, s, s, s, s, s, s, s}; }

#ifdef ANEMONE_KERNEL_AVX512
inline vd tanh8(vd x) { return (vd)Sleef_tanhd8_u35avx512f((__m512d)x); }
#else
inline vd tanh8(vd x) {
  vd r;
  for (int i = 0; i < kLanes; ++i) r[i] = ::tanh(x[i]);
  return r;
}
#endif

// Coefficients and accumulators of one block: in registers when the orders are known at compile
// time (kP, kQ >= 0, arrays indexed by constants after unrolling), in memory otherwise.
template <int kN>
struct Fixed {
  vd v[kN > 0 ? kN : 1];
};

// Weighted sum of eq. (1) for one block: sum_i W[:, i] x_i, then + c. Up to four inputs in one
// chain (i = 0, 1, ...); more in four interleaved partial sums (input i goes to sum i mod 4,
// combined as (s0 + s1) + (s2 + s3)) so that the additions do not wait on each other.
__attribute__((always_inline)) inline vd weighted_sum(const LayerParams& p,
                                                      const double* __restrict x, int o) {
  const double* __restrict W = p.W + o;
  const long s = p.stride;
  if (p.m <= 4) {
    vd acc = load(W) * splat(x[0]);
    for (int i = 1; i < p.m; ++i) acc += load(W + i * s) * splat(x[i]);
    return acc;
  }
  vd part[4] = {vd{}, vd{}, vd{}, vd{}};
  int i = 0;
  for (; i + 4 <= p.m; i += 4) {
    part[0] += load(W + i * s) * splat(x[i]);
    part[1] += load(W + (i + 1) * s) * splat(x[i + 1]);
    part[2] += load(W + (i + 2) * s) * splat(x[i + 2]);
    part[3] += load(W + (i + 3) * s) * splat(x[i + 3]);
  }
  for (int r = 0; i < p.m; ++i, ++r) part[r] += load(W + i * s) * splat(x[i]);
  return (part[0] + part[1]) + (part[2] + part[3]);
}

// Eqs. (1)-(3) for the 8 neurons at rows [o, o + 8), all time steps.
template <int kP, int kQ>
void forward_block(const LayerParams& p, long T, const ForwardBuffers& buf, int o) {
  const int P = kP >= 0 ? kP : p.P;
  const int Q = kQ >= 0 ? kQ : p.Q;
  const long s = p.stride, ms = p.in_stride;
  const double* __restrict X = buf.X;
  double* __restrict phi = buf.phi;
  double* __restrict gam = buf.gamma;
  double* __restrict y = buf.y;
  const vd c = load(p.c + o), g = load(p.g + o);
  Fixed<kQ + 1> b;
  Fixed<kP> a;
  if constexpr (kQ >= 0)
    for (int q = 0; q <= kQ; ++q) b.v[q] = load(p.B + q * s + o);
  if constexpr (kP >= 0)
    for (int q = 0; q < kP; ++q) a.v[q] = load(p.A + q * s + o);
  auto B = [&](int q) {
    if constexpr (kQ >= 0) {
      return b.v[q];
    } else {
      return load(p.B + q * s + o);
    }
  };
  auto A = [&](int q) {  // q = 1..P
    if constexpr (kP >= 0) {
      return a.v[q - 1];
    } else {
      return load(p.A + (q - 1) * s + o);
    }
  };
  const vd w = p.single_input ? load(p.W + o) : vd{};

  for (long k = 0; k < T; ++k) {
    const double* x = X + k * ms;
    const vd f = c + (p.single_input ? w * load(x + o) : weighted_sum(p, x, o));
    store(phi + (Q + k) * s + o, f);
    // eq. (2), a_1 gamma(k-1) last: it is the only term that waits on the previous step.
    vd acc = B(0) * f;
    for (int q = 1; q <= Q; ++q) acc += B(q) * load(phi + (Q + k - q) * s + o);
    for (int q = P; q >= 1; --q) acc -= A(q) * load(gam + (P + k - q) * s + o);
    store(gam + (P + k) * s + o, acc);
    store(y + k * s + o, g * acc);
  }
  if (p.tanh)  // eq. (3)
    for (long k = 0; k < T; ++k) store(y + k * s + o, tanh8(load(y + k * s + o)));
}

// The adjoint of eqs. (2)-(3) for one block, backwards in time:
//   sbar(k)   = ybar(k) F'(s(k))                     (F' = 1 - y^2 for tanh)
//   delta(k)  = g sbar(k) - sum_p a_p delta(k + p)     (delta = 0 beyond T)
//   phibar(k) = sum_q b_q delta(k + q)
// with the parameter gradients summed from k = T-1 down to 0:
//   dJ/dg = sum sbar gamma, dJ/db_q = sum delta(k) phi(k-q), dJ/da_p = -sum delta(k) gamma(k-p),
//   dJ/dc = sum phibar.
template <int kP, int kQ>
void backward_block(const LayerParams& p, long T, const BackwardBuffers& buf,
                    const LayerGradients& grad, int o) {
  const int P = kP >= 0 ? kP : p.P;
  const int Q = kQ >= 0 ? kQ : p.Q;
  const int D = P > Q ? P : Q;
  const long s = p.stride;
  const double* __restrict phi = buf.phi;
  const double* __restrict gam = buf.gamma;
  const double* __restrict y = buf.y;
  const double* __restrict ybar = buf.ybar;
  double* __restrict delta = buf.delta;
  double* __restrict phibar = buf.phibar;
  double* __restrict mem = buf.scratch;  // accumulators of runtime orders: b_0..b_Q, a_1..a_P
  const vd g = load(p.g + o);
  Fixed<kQ + 1> b, bacc;
  Fixed<kP> a, aacc;
  if constexpr (kQ >= 0)
    for (int q = 0; q <= kQ; ++q) b.v[q] = load(p.B + q * s + o), bacc.v[q] = vd{};
  if constexpr (kP >= 0)
    for (int q = 0; q < kP; ++q) a.v[q] = load(p.A + q * s + o), aacc.v[q] = vd{};
  if constexpr (kP < 0 || kQ < 0)
    for (int i = 0; i < (P + Q + 1) * kLanes; ++i) mem[i] = 0.0;
  auto B = [&](int q) {
    if constexpr (kQ >= 0) {
      return b.v[q];
    } else {
      return load(p.B + q * s + o);
    }
  };
  auto A = [&](int q) {  // q = 1..P
    if constexpr (kP >= 0) {
      return a.v[q - 1];
    } else {
      return load(p.A + (q - 1) * s + o);
    }
  };
  auto add_b = [&](int q, vd v) {
    if constexpr (kQ >= 0) {
      bacc.v[q] += v;
    } else {
      store(mem + q * kLanes, load(mem + q * kLanes) + v);
    }
  };
  auto add_a = [&](int q, vd v) {  // q = 1..P
    if constexpr (kP >= 0) {
      aacc.v[q - 1] += v;
    } else {
      double* at = mem + (Q + q) * kLanes;
      store(at, load(at) + v);
    }
  };

  for (long k = T; k < T + D; ++k) store(delta + k * s + o, vd{});
  vd gacc = vd{}, cacc = vd{};
  for (long k = T - 1; k >= 0; --k) {
    vd sb = load(ybar + k * s + o);
    if (p.tanh) {
      const vd yk = load(y + k * s + o);
      sb = sb * (splat(1.0) - yk * yk);
    }
    gacc += sb * load(gam + (P + k) * s + o);
    vd d = g * sb;
    for (int q = P; q >= 1; --q) d -= A(q) * load(delta + (k + q) * s + o);
    store(delta + k * s + o, d);
    for (int q = 0; q <= Q; ++q) add_b(q, d * load(phi + (Q + k - q) * s + o));
    for (int q = 1; q <= P; ++q) add_a(q, -(d * load(gam + (P + k - q) * s + o)));
    vd pb = B(0) * d;
    for (int q = 1; q <= Q; ++q) pb += B(q) * load(delta + (k + q) * s + o);
    cacc += pb;
    store(phibar + k * s + o, pb);
  }
  store(grad.g + o, gacc);
  store(grad.c + o, cacc);
  if constexpr (kQ >= 0) {
    for (int q = 0; q <= Q; ++q) store(grad.B + q * s + o, bacc.v[q]);
  } else {
    for (int q = 0; q <= Q; ++q) store(grad.B + q * s + o, load(mem + q * kLanes));
  }
  if constexpr (kP >= 0) {
    for (int q = 1; q <= P; ++q) store(grad.A + (q - 1) * s + o, aacc.v[q - 1]);
  } else {
    for (int q = 1; q <= P; ++q) store(grad.A + (q - 1) * s + o, load(mem + (Q + q) * kLanes));
  }
}

// dJ/dW for inputs [i0, i0 + N) of block o: sum_k phibar(k) x_i(k), k = 0..T-1, with the N
// accumulators in registers.
template <int N>
void weight_gradient_tile(const LayerParams& p, long T, const BackwardBuffers& buf, double* gW,
                          int o, int i0) {
  const long s = p.stride, ms = p.in_stride;
  const double* __restrict X = buf.X + i0;
  const double* __restrict phibar = buf.phibar + o;
  vd acc[N];
  for (int i = 0; i < N; ++i) acc[i] = vd{};
  for (long k = 0; k < T; ++k) {
    const vd pb = load(phibar + k * s);
    for (int i = 0; i < N; ++i) acc[i] += pb * splat(X[k * ms + i]);
  }
  for (int i = 0; i < N; ++i) store(gW + (i0 + i) * s + o, acc[i]);
}

// The adjoint of eq. (1) over all blocks: dJ/dW = sum_k phibar(k) x(k)^T (summed k = 0..T-1)
// and dJ/dx(k) = W^T phibar(k) (summed over neurons j = 0..n-1).
void input_adjoint(const LayerParams& p, long T, const BackwardBuffers& buf,
                   const LayerGradients& grad) {
  const long s = p.stride, ms = p.in_stride;
  const double* __restrict X = buf.X;
  const double* __restrict phibar = buf.phibar;
  double* __restrict prev = buf.prev_ybar;
  double* __restrict gW = grad.W;
  if (p.single_input) {
    // m == n, so ms == s: neuron j's input is row j of X.
    for (int o = 0; o < s; o += kLanes) {
      const vd w = load(p.W + o);
      vd acc = vd{};
      for (long k = 0; k < T; ++k) {
        const vd pb = load(phibar + k * s + o);
        acc += pb * load(X + k * ms + o);
        if (prev) store(prev + k * ms + o, w * pb);
      }
      store(gW + o, acc);
    }
    return;
  }
  for (int o = 0; o < s; o += kLanes) {
    for (int i0 = 0; i0 < p.m; i0 += 8) {
      switch (p.m - i0 >= 8 ? 8 : p.m - i0) {
        case 8:
          weight_gradient_tile<8>(p, T, buf, gW, o, i0);
          break;
        case 7:
          weight_gradient_tile<7>(p, T, buf, gW, o, i0);
          break;
        case 6:
          weight_gradient_tile<6>(p, T, buf, gW, o, i0);
          break;
        case 5:
          weight_gradient_tile<5>(p, T, buf, gW, o, i0);
          break;
        case 4:
          weight_gradient_tile<4>(p, T, buf, gW, o, i0);
          break;
        case 3:
          weight_gradient_tile<3>(p, T, buf, gW, o, i0);
          break;
        case 2:
          weight_gradient_tile<2>(p, T, buf, gW, o, i0);
          break;
        default:
          weight_gradient_tile<1>(p, T, buf, gW, o, i0);
          break;
      }
    }
  }
  if (!prev) return;
  for (long k = 0; k < T; ++k) {
    const double* __restrict pbk = phibar + k * s;
    double* __restrict out = prev + k * ms;
    for (int oi = 0; oi < ms; oi += kLanes) {
      vd acc = vd{};
      for (int j = 0; j < p.n; ++j) acc += load(p.WT + j * ms + oi) * splat(pbk[j]);
      store(out + oi, acc);
    }
  }
}

template <int kP, int kQ>
void forward_layer(const LayerParams& p, long T, const ForwardBuffers& buf) {
  for (int o = 0; o < p.stride; o += kLanes) forward_block<kP, kQ>(p, T, buf, o);
}

template <int kP, int kQ>
void backward_layer(const LayerParams& p, long T, const BackwardBuffers& buf,
                    const LayerGradients& grad) {
  for (int o = 0; o < p.stride; o += kLanes) backward_block<kP, kQ>(p, T, buf, grad, o);
  input_adjoint(p, T, buf, grad);
}

}  // namespace

// Orders with a compiled specialization (accumulators in registers); others take the runtime
// path, which computes the same sums in the same order.
void forward(const LayerParams& p, std::ptrdiff_t T, const ForwardBuffers& buf) {
  if (p.P == 2 && p.Q == 2) return forward_layer<2, 2>(p, T, buf);
  if (p.P == 1 && p.Q == 1) return forward_layer<1, 1>(p, T, buf);
  if (p.P == 0 && p.Q == 0) return forward_layer<0, 0>(p, T, buf);
  if (p.P == 3 && p.Q == 3) return forward_layer<3, 3>(p, T, buf);
  forward_layer<-1, -1>(p, T, buf);
}

void backward(const LayerParams& p, std::ptrdiff_t T, const BackwardBuffers& buf,
              const LayerGradients& grad) {
  if (p.P == 2 && p.Q == 2) return backward_layer<2, 2>(p, T, buf, grad);
  if (p.P == 1 && p.Q == 1) return backward_layer<1, 1>(p, T, buf, grad);
  if (p.P == 0 && p.Q == 0) return backward_layer<0, 0>(p, T, buf, grad);
  if (p.P == 3 && p.Q == 3) return backward_layer<3, 3>(p, T, buf, grad);
  backward_layer<-1, -1>(p, T, buf, grad);
}

}  // namespace anemone::analysis::simd::ANEMONE_KERNEL_NS
