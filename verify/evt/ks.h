// One-sample Kolmogorov-Smirnov test, two-sided, with the distribution of D_n for finite n.
//
//   D_n = max_i max(i/n - F(x_(i)), F(x_(i)) - (i-1)/n)      (x_(i) sorted ascending)
//
// P(D_n >= d) is computed with the method-switching rules of Simard and L'Ecuyer (2011,
// "Computing the two-sided Kolmogorov-Smirnov distribution", J. Stat. Softw. 39(11)), as scipy's
// `kstwo` (scipy.stats._ksstats._kolmogn, which `kstest(method='exact')` uses) applies them:
//   - n d <= 1/2 or n d >= n - 1, or d >= 1: closed forms (Ruben and Gambino 1982);
//   - d >= 1/2: 2 P(D_n^+ >= d), exact (one-sided Smirnov, Birnbaum and Tingey 1951);
//   - n <= 140: Durbin matrix, Marsaglia, Tsang and Wang (2003, J. Stat. Softw. 8(18)) for
//     n d^2 < 4 (scipy uses Pomeranz's recursion in 0.754693 < n d^2 <= 4; both are exact, and
//     they agree to rounding), otherwise 2 P(D_n^+ >= d) (Miller 1956: the error is below
//     1e-14 there);
//   - n > 140: sf 0 for n d^2 >= 370, 2 P(D_n^+ >= d) for n d^2 >= 2.2; otherwise 1 - cdf with
//     the cdf from the Durbin matrix (MTW) when n <= 100000 and n d^1.5 <= 1.4, from the
//     Pelz-Good (1976) asymptotic series otherwise.
// Pure functions, thread safe.
#pragma once

#include <cstddef>
#include <functional>
#include <vector>

namespace safed::evt {

// P(D_n <= d) and P(D_n >= d) (the p-value).
double KolmogorovCdf(std::size_t n, double d);
double KolmogorovSf(std::size_t n, double d);

// One-sided Smirnov: P(D_n^+ >= d), exact (Birnbaum and Tingey 1951).
double SmirnovSf(std::size_t n, double d);

// The MTW Durbin-matrix value of P(D_n <= d) alone (exposed for tests).
double KolmogorovCdfDurbinMtw(std::size_t n, double d);

struct KsResult {
  double statistic = 0.0;
  double pvalue = 1.0;
};

// KS test of `data` (unsorted) against a continuous CDF. Requires data non-empty.
KsResult KsTest(std::vector<double> data, const std::function<double(double)>& cdf);

}  // namespace safed::evt
