// psi-confidence upper bound of the maximum (the upper end point x_F) of a bounded random
// variable from its batch maxima; the lower bound of a minimum by negation.
//
// Shipped method, kOrderStatistic ("order-statistic end point, profile-likelihood tail
// index"): with psi1 = psi2 = (1 + psi)/2 (Bonferroni, so the two errors add to 1 - psi),
//   1. fit the GEV (gev_fit.h); xi_up = the one-sided psi2 profile-likelihood upper limit of
//      xi (Coles 2001, sec. 2.6.6 and 3.3.2: l_p(xi_up) = l_max - z_psi2^2 / 2, z the normal
//      quantile), found with Boost's TOMS 748 bracketing solver on [xi_hat, 0]. If xi_hat >= 0
//      or l_p(0) >= l_max - z^2/2 (xi >= 0 cannot be excluded) there is no finite bound.
//   2. tail index alpha = max(1, -1/xi_up) (alpha = -1/xi; never below 1, the uniform case, so
//      that a steeper-than-linear density at the end point only makes the bound conservative).
//   3. with the maxima sorted, M_(1) >= M_(2) >= ..., and k order statistics,
//        U = M_(1) + R (M_(1) - M_(k+1)),   R = v / (1 - v),   v = (1 - (1-psi1)^(1/k))^(1/alpha).
//      Pivot: if 1 - G(x) = c (x_F - x)^alpha near x_F, then
//      ((x_F - M_(1)) / (x_F - M_(k+1)))^alpha = U_(1)/U_(k+1) ~ Beta(1, k) exactly (uniform
//      order statistics), so P(x_F <= U) = psi1 when alpha is right, and more when alpha is
//      larger than the truth (R grows with alpha). For a GEV, -log G is an exact power of
//      (x_F - x), so the pivot holds up to the exponential-vs-uniform spacing (O(k/m)).
//      k = clamp(round(sqrt(m)), 4, m/4) unless given.
// The bound is never below the sample maximum. Rationale and the calibration study that shows
// coverage: docs/evt.md, "Calibration".
//
// Comparison methods (not covering in the non-regular region; for the calibration study):
//   kDeltaMethod: x_F_hat + z_psi se(x_F_hat), se by the delta method from the inverse
//     observed information (Coles 2001, eq. 3.10 and sec. 2.6.4), no bound when the fit is not
//     interior or xi_hat + z_psi se(xi) >= 0.
#pragma once

#include <string>
#include <vector>

#include "verify/evt/gev_fit.h"

namespace safed::evt {

enum class BoundMethod { kOrderStatistic, kDeltaMethod };
const char* ToString(BoundMethod method);

struct BoundOptions {
  double confidence = 0.99;  // psi in (0, 1)
  BoundMethod method = BoundMethod::kOrderStatistic;
  int num_order_statistics = 0;  // k; 0: automatic (see above)
  bool IsValid(std::string* error) const;
};

enum class BoundStatus {
  kBounded,    // upper_bound is a finite psi-confidence bound
  kUnbounded,  // the data cannot exclude xi >= 0 (or the fit gives no support): no bound
};
const char* ToString(BoundStatus status);

struct BoundSummary {
  BoundStatus status = BoundStatus::kUnbounded;
  std::string reason;
  double upper_bound = 0.0;     // +infinity unless kBounded
  double point_endpoint = 0.0;  // x_F_hat; +infinity unless xi_hat < 0
  double sample_maximum = 0.0;
  double confidence = 0.0;
  std::string method;            // ToString(BoundMethod)
  double xi_upper = 0.0;         // kOrderStatistic: the profile upper limit of xi
  double tail_index = 0.0;       // kOrderStatistic: alpha used
  int num_order_statistics = 0;  // kOrderStatistic: k used
};

// Upper psi-confidence bound of the end point of the distribution of `maxima` (m >= 10).
// `fit` must be FitGev(maxima). Throws InputError for invalid options or data.
BoundSummary UpperBoundOfMaximum(const std::vector<double>& maxima, const GevFitSummary& fit,
                                 const BoundOptions& options);
// Convenience: fits first.
BoundSummary UpperBoundOfMaximum(const std::vector<double>& maxima, const BoundOptions& options);

// Lower psi-confidence bound of the lower end point of the distribution of `minima` (batch
// minima), by negation: -UpperBoundOfMaximum(-minima). The summary's bound fields
// (upper_bound, point_endpoint, sample_maximum) hold the lower bound, the point lower end point
// and the sample minimum (-infinity when unbounded).
BoundSummary LowerBoundOfMinimum(const std::vector<double>& minima, const BoundOptions& options);

// The one-sided psi profile-likelihood upper limit of xi (step 1 above); +infinity when
// xi >= 0 cannot be excluded.
double ProfileUpperLimitXi(const std::vector<double>& maxima, const GevFitSummary& fit,
                           double confidence);

}  // namespace safed::evt
