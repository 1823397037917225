// The generalised extreme value (GEV) distribution and its log-likelihood, in Coles'
// parameterisation (Coles 2001, "An Introduction to Statistical Modeling of Extreme Values",
// eq. 3.2):
//
//   G(z) = exp(-[1 + xi (z - mu) / sigma]^(-1/xi)),   1 + xi (z - mu)/sigma > 0,  sigma > 0,
//
// with the Gumbel form exp(-exp(-(z - mu)/sigma)) as the xi -> 0 limit (eq. 3.3 region).
// xi < 0 (scipy's c = -xi) is the bounded (reverse Weibull) type, with upper end point
//   x_F = mu - sigma / xi                                           (Coles 2001, sec. 3.1.3).
//
// Negative log-likelihood of maxima z_1..z_m (Coles 2001, eq. 3.7 and, for xi = 0, eq. 3.8),
// written in one form that is smooth through xi = 0:
//
//   nll = sum_i [ log sigma + (1 + xi) s_i + exp(-s_i) ],
//   s_i = log1p(xi y_i) / xi = y_i g(xi y_i),  y_i = (z_i - mu)/sigma,  g(u) = log1p(u)/u,
//
// (so exp(-s_i) = [1 + xi y_i]^(-1/xi)); g, g', g'' use a Taylor series for |u| < 1e-2, which
// is the Gumbel branch. Gradient and Hessian are analytic (checked against finite differences
// in tests/evt). All functions are pure and thread safe.
#pragma once

#include <array>
#include <cstddef>
#include <vector>

namespace safed::evt {

struct GevParams {
  double mu = 0.0;
  double sigma = 1.0;
  double xi = 0.0;
  // Upper end point mu - sigma/xi when xi < 0, +infinity otherwise.
  double UpperEndpoint() const;
};

// Distribution functions (Coles 2001, eq. 3.2). Outside the support the CDF is 0 or 1 and the
// log density -infinity. Quantile: G^-1(p) = mu - sigma/xi [1 - (-log p)^(-xi)] (eq. 3.4).
double GevCdf(const GevParams& p, double z);
double GevLogPdf(const GevParams& p, double z);
double GevQuantile(const GevParams& p, double prob);

// Negative log-likelihood, gradient and Hessian in (mu, sigma, xi). Returns false (and leaves
// the outputs unspecified) when sigma <= 0 or some 1 + xi y_i <= 0 (outside the support).
// `grad` and `hess` may be null.
using Vec3 = std::array<double, 3>;
using Mat3 = std::array<std::array<double, 3>, 3>;
bool GevNegLogLik(const std::vector<double>& z, const GevParams& p, double* nll, Vec3* grad,
                  Mat3* hess);

// Block (batch) maxima: consecutive groups of `block_size` values reduced to their maximum;
// an incomplete last group is dropped and counted in `num_dropped`.
struct BatchMaxima {
  std::vector<double> maxima;
  std::size_t num_dropped = 0;
};
// Throws InputError when block_size == 0 or fewer values than one block.
BatchMaxima ComputeBatchMaxima(const std::vector<double>& values, std::size_t block_size);

}  // namespace safed::evt
