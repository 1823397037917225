// Calibration study of the end-point bounds (docs/evt.md, "Calibration"): bounded distributions
// with a known supremum, sample plans (N_s batches of N_b), coverage P(bound >= supremum) and the
// median excess (bound - supremum) over repetitions. Shared by tests/evt (a fast fixed-seed
// subset) and bench/bench_evt_calibration (the full table).
//
// Distributions (name: supremum, tail 1 - F(sup - t) ~ c t^a, the maxima's GEV xi = -1/a):
//   uniform        U(0,1): 1, a = 1, xi = -1
//   triangular     symmetric triangular on [0,1]: 1, a = 2, xi = -1/2
//   beta_1_3       Beta(1,3): 1, a = 3, xi = -1/3
//   beta_1_0.5     Beta(1,1/2) (density unbounded at 1): 1, a = 1/2, xi = -2
//   truncnorm      N(0,1) truncated to (-inf, 1] (a jump at the end point): 1, a = 1, xi = -1
//   paper          max_k (|eps_k| - w_k(x)), x ~ U(-1,1), eps_k ~ U(-b_k(x), b_k(x)),
//                  b_k = s_k (1 + x^2/2), s = (0.01, 0.02, 0.03), w_k = 0.8 b_k + 0.002
//                  (the paper's phi variable with a slightly loose learned bound): 0.007, a = 2
// Randomness: repetition r draws from Rng(seed + r); results do not depend on thread count.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/rng.h"
#include "verify/evt/endpoint_bound.h"

namespace safed::evt {

struct TestDistribution {
  std::string name;
  double supremum;
  double xi;  // the maxima's limiting GEV shape
  double (*sample)(Rng& rng);
};

const std::vector<TestDistribution>& CalibrationDistributions();
const TestDistribution& FindCalibrationDistribution(const std::string& name);

struct CalibrationCell {
  std::string distribution;
  int num_batches = 0;  // N_s
  int batch_size = 0;   // N_b
  double confidence = 0.0;
  BoundMethod method = BoundMethod::kOrderStatistic;
  int repetitions = 0;
  int covered = 0;    // bound >= supremum (an unbounded result counts as covered)
  int unbounded = 0;  // no finite bound
  int fit_failed = 0;
  double median_excess = 0.0;      // median of (bound - supremum) over bounded repetitions
  double median_gap_of_max = 0.0;  // median of (supremum - sample maximum of all samples)
};

// Runs `repetitions` for one distribution and sample plan; one cell per (method, confidence).
std::vector<CalibrationCell> RunCalibration(const std::string& distribution, int num_batches,
                                            int batch_size, int repetitions,
                                            const std::vector<double>& confidences,
                                            const std::vector<BoundMethod>& methods,
                                            std::uint64_t seed, int num_threads = 1);

// Largest number of misses t such that P(Binomial(n, 1 - psi) > t) <= alpha: a test that sees
// more misses than this rejects "coverage >= psi" at level alpha.
int MaxAllowedMisses(int repetitions, double confidence, double alpha);

// The Clopper-Pearson interval of a binomial proportion at `confidence` (two-sided, e.g.
// 0.95): k successes in n trials; lower 0 when k = 0, upper 1 when k = n. InputError for
// k outside [0, n], n < 1 or a confidence outside (0, 1).
struct ProportionInterval {
  double lower = 0.0, upper = 1.0;
};
ProportionInterval ClopperPearson(int successes, int trials, double confidence);

}  // namespace safed::evt
