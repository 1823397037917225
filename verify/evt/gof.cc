#include "verify/evt/gof.h"

#include "common/error.h"
#include "common/rng.h"

namespace safed::evt {

bool GofOptions::IsValid(std::string* error) const {
  if (num_bootstrap < 19) {
    *error = "num_bootstrap must be >= 19, got " + std::to_string(num_bootstrap);
    return false;
  }
  return true;
}

GofSummary GevGoodnessOfFit(const std::vector<double>& maxima, const GevFitSummary& fit,
                            const GofOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error, "GofOptions");
  GofSummary out;
  const GevParams p = fit.params;
  out.plain = KsTest(maxima, [&](double z) { return GevCdf(p, z); });
  out.num_bootstrap = options.num_bootstrap;
  out.seed = options.seed;
  Rng rng(options.seed);
  std::vector<double> sample(maxima.size());
  int exceed = 0;
  for (int b = 0; b < options.num_bootstrap; ++b) {
    for (double& v : sample) {
      double u;
      do {
        u = rng.Uniform01();
      } while (u <= 0.0);
      v = GevQuantile(p, u);
    }
    GevFitSummary refit;
    try {
      refit = FitGev(sample);
    } catch (const InputError&) {
      ++out.num_failed_refits;
      ++exceed;
      continue;
    }
    if (refit.status == FitStatus::kFailed) {
      ++out.num_failed_refits;
      ++exceed;
      continue;
    }
    const GevParams q = refit.params;
    const double d = KsTest(sample, [&](double z) { return GevCdf(q, z); }).statistic;
    if (d >= out.plain.statistic) ++exceed;
  }
  out.gating_pvalue = (1.0 + exceed) / (1.0 + options.num_bootstrap);
  return out;
}

}  // namespace safed::evt
