// Goodness of fit of a GEV to maxima.
//
// Plain KS: the maxima against the GEV with the parameters fitted to the same maxima, exact
// finite-n p-value (ks.h). With estimated parameters this p-value is conservative (Lilliefors
// 1967): it rejects less often than its nominal level.
//
// Gating p-value (the one that gates, p >= 0.05): parametric bootstrap (Stute, Gonzalez
// Manteiga and Presedo Quindimil 1993): B samples of m maxima from the fitted GEV, each refitted
// (FitGev) and its KS statistic against its own fit computed;
//   p = (1 + #{D*_b >= D}) / (B + 1).
// Refits that fail count as exceedances (conservative towards rejection). Randomness only from
// the Rng seeded with `seed` (recorded by callers).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "verify/evt/gev_fit.h"
#include "verify/evt/ks.h"

namespace safed::evt {

struct GofOptions {
  int num_bootstrap = 199;
  std::uint64_t seed = 20260101;
  bool IsValid(std::string* error) const;
};

struct GofSummary {
  KsResult plain;              // against the fit, exact p-value (conservative)
  double gating_pvalue = 1.0;  // parametric bootstrap
  int num_bootstrap = 0;
  std::uint64_t seed = 0;
  int num_failed_refits = 0;
};

GofSummary GevGoodnessOfFit(const std::vector<double>& maxima, const GevFitSummary& fit,
                            const GofOptions& options = {});

}  // namespace safed::evt
