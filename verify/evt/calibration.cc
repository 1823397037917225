#include "verify/evt/calibration.h"

#include <algorithm>
#include <boost/math/distributions/binomial.hpp>
#include <boost/math/special_functions/beta.hpp>
#include <cmath>
#include <limits>
#include <thread>

#include "common/error.h"
#include "common/numbers.h"

namespace safed::evt {
namespace {

double Open01(Rng& rng) {
  double u;
  do {
    u = rng.Uniform01();
  } while (u <= 0.0);
  return u;
}

double SampleUniform(Rng& rng) { return rng.Uniform01(); }
double SampleTriangular(Rng& rng) {
  const double u = rng.Uniform01();
  return u < 0.5 ? std::sqrt(u / 2.0) : 1.0 - std::sqrt((1.0 - u) / 2.0);
}
double SampleBeta13(Rng& rng) { return 1.0 - std::cbrt(Open01(rng)); }
double SampleBeta1Half(Rng& rng) {
  const double u = Open01(rng);
  return 1.0 - u * u;  // 1 - U^(1/b), b = 1/2
}
double SampleTruncNorm(Rng& rng) {
  for (;;) {
    const double r = std::sqrt(-2.0 * std::log(Open01(rng)));
    const double x = r * std::cos(2.0 * M_PI * rng.Uniform01());
    if (x <= 1.0) return x;
  }
}
double SamplePaper(Rng& rng) {
  const double x = rng.Uniform(-1.0, 1.0);
  const double scale = 1.0 + 0.5 * x * x;
  double z = -std::numeric_limits<double>::infinity();
  for (const double s : {0.01, 0.02, 0.03}) {
    const double b = s * scale;
    const double eps = b * (2.0 * rng.Uniform01() - 1.0);
    z = std::max(z, std::fabs(eps) - (0.8 * b + 0.002));
  }
  return z;
}

}  // namespace

const std::vector<TestDistribution>& CalibrationDistributions() {
  static const std::vector<TestDistribution> kAll = {
      {"uniform", 1.0, -1.0, SampleUniform},       {"triangular", 1.0, -0.5, SampleTriangular},
      {"beta_1_3", 1.0, -1.0 / 3.0, SampleBeta13}, {"beta_1_0.5", 1.0, -2.0, SampleBeta1Half},
      {"truncnorm", 1.0, -1.0, SampleTruncNorm},   {"paper", 0.007, -0.5, SamplePaper},
  };
  return kAll;
}

const TestDistribution& FindCalibrationDistribution(const std::string& name) {
  for (const auto& d : CalibrationDistributions()) {
    if (d.name == name) return d;
  }
  throw InputError("unknown calibration distribution '" + name + "'", "distribution");
}

std::vector<CalibrationCell> RunCalibration(const std::string& distribution, int num_batches,
                                            int batch_size, int repetitions,
                                            const std::vector<double>& confidences,
                                            const std::vector<BoundMethod>& methods,
                                            std::uint64_t seed, int num_threads) {
  const TestDistribution& dist = FindCalibrationDistribution(distribution);
  const std::size_t num_cells = confidences.size() * methods.size();
  // Per repetition and cell: bound (inf when unbounded), fit status; per repetition the gap.
  std::vector<double> bounds(static_cast<std::size_t>(repetitions) * num_cells);
  std::vector<char> failed(static_cast<std::size_t>(repetitions), 0);
  std::vector<double> gaps(static_cast<std::size_t>(repetitions));
  auto work = [&](int first, int stride) {
    std::vector<double> maxima(static_cast<std::size_t>(num_batches));
    for (int r = first; r < repetitions; r += stride) {
      Rng rng(seed + static_cast<std::uint64_t>(r));
      for (auto& m : maxima) {
        double best = -std::numeric_limits<double>::infinity();
        for (int i = 0; i < batch_size; ++i) best = std::max(best, dist.sample(rng));
        m = best;
      }
      gaps[r] = dist.supremum - *std::max_element(maxima.begin(), maxima.end());
      const GevFitSummary fit = FitGev(maxima);
      failed[r] = fit.status == FitStatus::kFailed;
      std::size_t c = 0;
      for (const BoundMethod method : methods) {
        for (const double psi : confidences) {
          BoundOptions o;
          o.confidence = psi;
          o.method = method;
          const BoundSummary b = UpperBoundOfMaximum(maxima, fit, o);
          bounds[static_cast<std::size_t>(r) * num_cells + c++] =
              b.status == BoundStatus::kBounded ? b.upper_bound
                                                : std::numeric_limits<double>::infinity();
        }
      }
    }
  };
  num_threads = std::max(1, num_threads);
  std::vector<std::thread> threads;
  for (int t = 1; t < num_threads; ++t) threads.emplace_back(work, t, num_threads);
  work(0, num_threads);
  for (auto& t : threads) t.join();

  std::vector<CalibrationCell> cells;
  std::size_t c = 0;
  const double gap_median = Median(gaps);
  int num_failed = 0;
  for (char f : failed) num_failed += f;
  for (const BoundMethod method : methods) {
    for (const double psi : confidences) {
      CalibrationCell cell;
      cell.distribution = distribution;
      cell.num_batches = num_batches;
      cell.batch_size = batch_size;
      cell.confidence = psi;
      cell.method = method;
      cell.repetitions = repetitions;
      cell.fit_failed = num_failed;
      cell.median_gap_of_max = gap_median;
      std::vector<double> excess;
      for (int r = 0; r < repetitions; ++r) {
        const double b = bounds[static_cast<std::size_t>(r) * num_cells + c];
        if (b >= dist.supremum) ++cell.covered;
        if (std::isinf(b)) {
          ++cell.unbounded;
        } else {
          excess.push_back(b - dist.supremum);
        }
      }
      cell.median_excess = Median(excess);
      cells.push_back(cell);
      ++c;
    }
  }
  return cells;
}

int MaxAllowedMisses(int repetitions, double confidence, double alpha) {
  const boost::math::binomial_distribution<double> misses(repetitions, 1.0 - confidence);
  int t = 0;
  while (t < repetitions && boost::math::cdf(boost::math::complement(misses, t)) > alpha) ++t;
  return t;
}

ProportionInterval ClopperPearson(int successes, int trials, double confidence) {
  if (trials < 1 || successes < 0 || successes > trials) {
    throw InputError("a proportion needs 0 <= k <= n and n >= 1, got k = " +
                         std::to_string(successes) + ", n = " + std::to_string(trials),
                     "ClopperPearson");
  }
  if (!(confidence > 0.0 && confidence < 1.0)) {
    throw InputError("confidence must be in (0, 1), got " + std::to_string(confidence),
                     "ClopperPearson");
  }
  const double tail = 0.5 * (1.0 - confidence);
  const double k = successes, n = trials;
  ProportionInterval p;
  if (successes > 0) p.lower = boost::math::ibeta_inv(k, n - k + 1.0, tail);
  if (successes < trials) p.upper = boost::math::ibeta_inv(k + 1.0, n - k, 1.0 - tail);
  return p;
}

}  // namespace safed::evt
