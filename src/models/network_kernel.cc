#include "models/network_kernel.h"

#include <cmath>

#include "common/error.h"

#if defined(__x86_64__)
#define SAFED_HAVE_AVX2_KERNEL 1
#include <immintrin.h>
#else
#define SAFED_HAVE_AVX2_KERNEL 0
#endif

namespace safed {

const char* NetworkKernelName(NetworkKernel kernel) {
  switch (kernel) {
    case NetworkKernel::kReference:
      return "reference";
    case NetworkKernel::kAvx2Fma:
      return "avx2_fma";
  }
  return "?";
}

NetworkKernel ParseNetworkKernel(const std::string& name, const std::string& where) {
  for (NetworkKernel k : {NetworkKernel::kReference, NetworkKernel::kAvx2Fma}) {
    if (name == NetworkKernelName(k)) return k;
  }
  throw InputError("unknown network kernel '" + name + "' (known: reference, avx2_fma)", where);
}

bool NetworkKernelSupported(NetworkKernel kernel) {
  switch (kernel) {
    case NetworkKernel::kReference:
      return true;
    case NetworkKernel::kAvx2Fma:
#if SAFED_HAVE_AVX2_KERNEL
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
      return false;
#endif
  }
  return false;
}

NetworkKernel FastestNetworkKernel() {
  return NetworkKernelSupported(NetworkKernel::kAvx2Fma) ? NetworkKernel::kAvx2Fma
                                                         : NetworkKernel::kReference;
}

namespace kernels {
#if SAFED_HAVE_AVX2_KERNEL
namespace {

#define SAFED_AVX2_FMA __attribute__((target("avx2,fma")))

// exp(y) for y in [-700, 0]: y = n ln2 + r with |r| <= ln2 / 2 (ln2 split in a high part
// exact in 31 bits times n and a low part), exp(r) by its Taylor polynomial of degree 13
// (remainder below r^14 / 14! < 5e-18 relative), times 2^n built in the exponent bits
// (n >= -1010, a normal number).
constexpr double kLn2Hi = 0.693147180369123816490;     // ln 2 = kLn2Hi + kLn2Lo, kLn2Hi
constexpr double kLn2Lo = 1.90821492927058770002e-10;  // exact times any |n| <= 1024

SAFED_AVX2_FMA inline __m256d ExpNonPositive(__m256d y) {
  const __m256d kLog2e = _mm256_set1_pd(1.4426950408889634);
  const __m256d ln2_hi = _mm256_set1_pd(kLn2Hi);
  const __m256d ln2_lo = _mm256_set1_pd(kLn2Lo);
  y = _mm256_max_pd(y, _mm256_set1_pd(-700.0));
  const __m256d n =
      _mm256_round_pd(_mm256_mul_pd(y, kLog2e), _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m256d r = _mm256_fnmadd_pd(n, ln2_hi, y);
  r = _mm256_fnmadd_pd(n, ln2_lo, r);
  // 1/k! for k = 13 down to 0.
  static constexpr double kInvFactorial[14] = {1.0 / 6227020800.0,
                                               1.0 / 479001600.0,
                                               1.0 / 39916800.0,
                                               1.0 / 3628800.0,
                                               1.0 / 362880.0,
                                               1.0 / 40320.0,
                                               1.0 / 5040.0,
                                               1.0 / 720.0,
                                               1.0 / 120.0,
                                               1.0 / 24.0,
                                               1.0 / 6.0,
                                               0.5,
                                               1.0,
                                               1.0};
  __m256d p = _mm256_set1_pd(kInvFactorial[0]);
  for (int k = 1; k < 14; ++k) p = _mm256_fmadd_pd(p, r, _mm256_set1_pd(kInvFactorial[k]));
  // 2^n: (n + 1023) << 52 in each 64-bit lane.
  const __m128i n32 = _mm256_cvtpd_epi32(n);
  const __m256i biased = _mm256_add_epi64(_mm256_cvtepi32_epi64(n32), _mm256_set1_epi64x(1023));
  const __m256d scale = _mm256_castsi256_pd(_mm256_slli_epi64(biased, 52));
  return _mm256_mul_pd(p, scale);
}

// log1p(t) for t in (0, 1]: m = 1 + t rounded, c = t - (m - 1) its rounding error (exact),
// log(m) with m = 2^k m', m' in [sqrt(2)/2, sqrt(2)], f = m' - 1 (exact), s = f / (2 + f),
// log(1 + f) = 2 atanh(s) = 2 s sum_j s^2j / (2j + 1) (|s| <= 0.172; 11 terms, remainder below
// 3e-18 relative), and log1p(t) = k ln2 + log(m') + c / m.
SAFED_AVX2_FMA inline __m256d Log1pUnit(__m256d t) {
  const __m256d one = _mm256_set1_pd(1.0);
  const __m256d m = _mm256_add_pd(one, t);
  const __m256d c = _mm256_sub_pd(t, _mm256_sub_pd(m, one));
  const __m256d big = _mm256_cmp_pd(m, _mm256_set1_pd(1.4142135623730951), _CMP_GT_OQ);
  const __m256d k = _mm256_and_pd(big, one);
  const __m256d mp = _mm256_blendv_pd(m, _mm256_mul_pd(m, _mm256_set1_pd(0.5)), big);
  const __m256d f = _mm256_sub_pd(mp, one);
  const __m256d s = _mm256_div_pd(f, _mm256_add_pd(_mm256_set1_pd(2.0), f));
  const __m256d s2 = _mm256_mul_pd(s, s);
  __m256d p = _mm256_set1_pd(1.0 / 21.0);
  for (int j = 9; j >= 0; --j) p = _mm256_fmadd_pd(p, s2, _mm256_set1_pd(1.0 / (2 * j + 1)));
  const __m256d log_mp = _mm256_mul_pd(_mm256_add_pd(s, s), p);
  const __m256d kln2 =
      _mm256_fmadd_pd(k, _mm256_set1_pd(kLn2Hi), _mm256_mul_pd(k, _mm256_set1_pd(kLn2Lo)));
  return _mm256_add_pd(_mm256_add_pd(kln2, log_mp), _mm256_div_pd(c, m));
}

SAFED_AVX2_FMA inline __m256d Softplus4(__m256d z) {
  const __m256d sign = _mm256_set1_pd(-0.0);
  const __m256d neg_abs = _mm256_or_pd(z, sign);  // -|z|
  const __m256d tail = Log1pUnit(ExpNonPositive(neg_abs));
  const __m256d value = _mm256_add_pd(_mm256_max_pd(z, _mm256_setzero_pd()), tail);
  // PyTorch's threshold: z itself above 20 (and NaN); below -700, exp(z) < 1e-304 is
  // returned as 0.
  const __m256d above = _mm256_cmp_pd(z, _mm256_set1_pd(20.0), _CMP_GT_OQ);
  const __m256d below = _mm256_cmp_pd(z, _mm256_set1_pd(-700.0), _CMP_LT_OQ);
  const __m256d nan = _mm256_cmp_pd(z, z, _CMP_UNORD_Q);  // NaN stays NaN
  return _mm256_andnot_pd(below, _mm256_blendv_pd(value, z, _mm256_or_pd(above, nan)));
}

}  // namespace

namespace {

// M points, rows [i, i + 4 R) with R registers per point: z(row, c) = b(row) + sum_j
// W(row, j) a(j, c), accumulated over j in order with one fused multiply-add each. Every
// block size and the scalar tail do the same operations per row, so a column's bits do not
// depend on M or on where its rows fall.
template <int M, int R>
SAFED_AVX2_FMA inline void DenseBlock(const double* w, const double* b, const double* a, int rows,
                                      int cols, int i, double* z) {
  __m256d acc[M][R];
  for (int c = 0; c < M; ++c) {
    for (int r = 0; r < R; ++r) acc[c][r] = _mm256_loadu_pd(b + i + 4 * r);
  }
  const double* col = w + i;
  for (int j = 0; j < cols; ++j, col += rows) {
    __m256d wj[R];
    for (int r = 0; r < R; ++r) wj[r] = _mm256_loadu_pd(col + 4 * r);
    for (int c = 0; c < M; ++c) {
      const __m256d aj = _mm256_broadcast_sd(a + static_cast<long>(c) * cols + j);
      for (int r = 0; r < R; ++r) acc[c][r] = _mm256_fmadd_pd(wj[r], aj, acc[c][r]);
    }
  }
  for (int c = 0; c < M; ++c) {
    for (int r = 0; r < R; ++r) {
      _mm256_storeu_pd(z + static_cast<long>(c) * rows + i + 4 * r, acc[c][r]);
    }
  }
}

// Blocks of 16 rows for one point, 8 for several (the accumulators must fit 16 registers),
// then 4, then one row at a time.
template <int M>
SAFED_AVX2_FMA void DenseBatchFixed(const double* w, const double* b, const double* a, int rows,
                                    int cols, double* z) {
  constexpr int kWide = M == 1 ? 4 : 2;
  int i = 0;
  for (; i + 4 * kWide <= rows; i += 4 * kWide) DenseBlock<M, kWide>(w, b, a, rows, cols, i, z);
  for (; i + 4 <= rows; i += 4) DenseBlock<M, 1>(w, b, a, rows, cols, i, z);
  for (; i < rows; ++i) {
    for (int c = 0; c < M; ++c) {
      const double* ac = a + static_cast<long>(c) * cols;
      double acc = b[i];
      for (int j = 0; j < cols; ++j) acc = std::fma(w[i + static_cast<long>(j) * rows], ac[j], acc);
      z[static_cast<long>(c) * rows + i] = acc;
    }
  }
}

}  // namespace

SAFED_AVX2_FMA void DenseAvx2Fma(const double* w, const double* b, const double* a, int rows,
                                 int cols, double* z) {
  DenseBatchFixed<1>(w, b, a, rows, cols, z);
}

SAFED_AVX2_FMA void DenseBatchAvx2Fma(const double* w, const double* b, const double* a, int rows,
                                      int cols, int m, double* z) {
  switch (m) {
    case 1:
      return DenseBatchFixed<1>(w, b, a, rows, cols, z);
    case 2:
      return DenseBatchFixed<2>(w, b, a, rows, cols, z);
    case 3:
      return DenseBatchFixed<3>(w, b, a, rows, cols, z);
    case 4:
      return DenseBatchFixed<4>(w, b, a, rows, cols, z);
    case 5:
      return DenseBatchFixed<5>(w, b, a, rows, cols, z);
    case 6:
      return DenseBatchFixed<6>(w, b, a, rows, cols, z);
    default:
      SAFED_CHECK(false, "DenseBatchAvx2Fma: m must be in [1, 6]");
  }
}

SAFED_AVX2_FMA void SoftplusAvx2Fma(double* z, int n) {
  int i = 0;
  for (; i + 4 <= n; i += 4) _mm256_storeu_pd(z + i, Softplus4(_mm256_loadu_pd(z + i)));
  if (i < n) {  // the tail through one padded register
    alignas(32) double buf[4] = {0.0, 0.0, 0.0, 0.0};
    for (int k = i; k < n; ++k) buf[k - i] = z[k];
    _mm256_store_pd(buf, Softplus4(_mm256_load_pd(buf)));
    for (int k = i; k < n; ++k) z[k] = buf[k - i];
  }
}

SAFED_AVX2_FMA void ReluAvx2(double* z, int n) {
  int i = 0;
  const __m256d zero = _mm256_setzero_pd();
  // max_pd returns its second operand when either is NaN: NaN stays NaN.
  for (; i + 4 <= n; i += 4) _mm256_storeu_pd(z + i, _mm256_max_pd(zero, _mm256_loadu_pd(z + i)));
  for (; i < n; ++i) z[i] = z[i] > 0.0 || std::isnan(z[i]) ? z[i] : 0.0;
}

#else  // no AVX2 kernel on this architecture: NetworkKernelSupported says so, callers check it

void DenseAvx2Fma(const double*, const double*, const double*, int, int, double*) {
  SAFED_CHECK(false, "the AVX2/FMA kernel is not built for this processor");
}
void DenseBatchAvx2Fma(const double*, const double*, const double*, int, int, int, double*) {
  SAFED_CHECK(false, "the AVX2/FMA kernel is not built for this processor");
}
void SoftplusAvx2Fma(double*, int) {
  SAFED_CHECK(false, "the AVX2/FMA kernel is not built for this processor");
}
void ReluAvx2(double*, int) {
  SAFED_CHECK(false, "the AVX2/FMA kernel is not built for this processor");
}

#endif
}  // namespace kernels
}  // namespace safed
