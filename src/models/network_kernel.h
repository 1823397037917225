// Kernels for one point through a dense network (Mlp::ForwardInto), chosen at run time by
// what the processor has, never by the build flags: the Debian build targets x86-64's SSE2,
// and the AVX2/FMA kernel is compiled for those instructions alone (a function target
// attribute) and called only when the processor reports them.
//
//   kReference: Mlp::Forward itself (Eigen's product, libm's exp and log1p): the float64
//               reference every certified number is computed with.
//   kAvx2Fma:   z = W a + b accumulated column by column with fused multiply-adds (the same
//               terms in another order: |z_i - z_ref,i| <= 2 (n + 1) u (|b_i| + sum_j
//               |W_ij a_j|) with n the layer's input width and u = 2^-53, twice the standard
//               bound of a sum of n + 1 terms), and
//               softplus as max(z, 0) + log1p(exp(-|z|)) with polynomial exp and log1p
//               (relative error below 4e-16 each; tested against libm over z in [-700, 20];
//               for z < -700 the value, below 1e-304, is returned as 0). ReLU (NaN kept)
//               and the identity are exact; tanh calls libm per element.
//
// On processors other than x86-64 the AVX2/FMA kernel is not compiled: NetworkKernelSupported
// says false for it and the reference kernel is the fastest.
//
// Both run in float64; the difference is rounding only. Which kernel a caller uses is its
// choice (the planner's PlannerOptions::network_kernel); nothing here is process-wide state.
#pragma once

#include <string>

namespace safed {

enum class NetworkKernel { kReference, kAvx2Fma };

const char* NetworkKernelName(NetworkKernel kernel);  // "reference", "avx2_fma"
// Throws InputError("unknown network kernel ...", where) for another name.
NetworkKernel ParseNetworkKernel(const std::string& name, const std::string& where);

// True when this processor can run `kernel` (kReference always).
bool NetworkKernelSupported(NetworkKernel kernel);
// The fastest kernel this processor runs: kAvx2Fma where it has AVX2 and FMA.
NetworkKernel FastestNetworkKernel();

namespace kernels {
// z = W a + b for a column-major W (rows x cols); z must not alias a. AVX2 and FMA required.
void DenseAvx2Fma(const double* w, const double* b, const double* a, int rows, int cols, double* z);
// The same for m points at once (m <= 6): a (cols x m) and z (rows x m) column-major, each
// column of z with the bits DenseAvx2Fma gives for that column of a; W is read once.
void DenseBatchAvx2Fma(const double* w, const double* b, const double* a, int rows, int cols, int m,
                       double* z);
// z_i = softplus(z_i) (PyTorch's, threshold 20) in place. AVX2 and FMA required.
void SoftplusAvx2Fma(double* z, int n);
// z_i = max(z_i, 0) in place (exact). AVX2 required.
void ReluAvx2(double* z, int n);
}  // namespace kernels

}  // namespace safed
