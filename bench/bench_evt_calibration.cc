// The EVT calibration study (docs/evt.md, "Calibration"): coverage and median excess of the
// psi = 0.95 and 0.99 end-point bounds over repetitions, per distribution and sample plan
// (N_s batches of N_b). Prints a Markdown table.
//
//   bench_evt_calibration [--reps R] [--threads T] [--seed S] [--quick]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "verify/evt/calibration.h"

int main(int argc, char** argv) {
  int reps = 1000, threads = 2;
  unsigned long long seed = 20261213;
  bool quick = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--reps") && i + 1 < argc)
      reps = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc)
      threads = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--seed") && i + 1 < argc)
      seed = std::strtoull(argv[++i], nullptr, 10);
    else if (!std::strcmp(argv[i], "--quick"))
      quick = true;
    else {
      std::fprintf(stderr, "usage: %s [--reps R] [--threads T] [--seed S] [--quick]\n", argv[0]);
      return 2;
    }
  }
  using safed::evt::BoundMethod;
  const std::vector<std::pair<int, int>> plans =
      quick ? std::vector<std::pair<int, int>>{{50, 10}, {200, 100}}
            : std::vector<std::pair<int, int>>{
                  {50, 10}, {50, 1000}, {200, 100}, {500, 10}, {500, 1000}};
  std::printf(
      "reps %d, seed %llu; coverage = fraction of repetitions with bound >= supremum "
      "(no finite bound counts as covering; 'inf' = fraction without a finite bound); "
      "excess = median(bound - supremum) over finite bounds; gap = median(supremum - "
      "sample max)\n\n",
      reps, seed);
  std::printf(
      "| distribution | N_s x N_b | gap | shipped 0.95: cov / inf / excess | shipped 0.99: "
      "cov / inf / excess | delta 0.95: cov / excess | delta 0.99: cov / excess |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  const int allowed95 = safed::evt::MaxAllowedMisses(reps, 0.95, 0.025);
  const int allowed99 = safed::evt::MaxAllowedMisses(reps, 0.99, 0.025);
  int missed_cells = 0;
  for (const auto& dist : safed::evt::CalibrationDistributions()) {
    for (const auto& [ns, nb] : plans) {
      const auto cells = safed::evt::RunCalibration(
          dist.name, ns, nb, reps, {0.95, 0.99},
          {BoundMethod::kOrderStatistic, BoundMethod::kDeltaMethod}, seed, threads);
      // cells: shipped 0.95, shipped 0.99, delta 0.95, delta 0.99
      auto cov = [&](const safed::evt::CalibrationCell& c) {
        return static_cast<double>(c.covered) / c.repetitions;
      };
      for (int i = 0; i < 2; ++i) {
        const int misses = cells[i].repetitions - cells[i].covered;
        if (misses > (i == 0 ? allowed95 : allowed99)) ++missed_cells;
      }
      std::printf(
          "| %s | %d x %d | %.3g | %.3f%s / %.3f / %.3g | %.3f%s / %.3f / %.3g | %.3f / "
          "%.3g | %.3f / %.3g |\n",
          dist.name.c_str(), ns, nb, cells[0].median_gap_of_max, cov(cells[0]),
          cells[0].repetitions - cells[0].covered > allowed95 ? " (MISS)" : "",
          static_cast<double>(cells[0].unbounded) / reps, cells[0].median_excess, cov(cells[1]),
          cells[1].repetitions - cells[1].covered > allowed99 ? " (MISS)" : "",
          static_cast<double>(cells[1].unbounded) / reps, cells[1].median_excess, cov(cells[2]),
          cells[2].median_excess, cov(cells[3]), cells[3].median_excess);
      std::fflush(stdout);
    }
  }
  std::printf(
      "\nMISS: more misses than the upper 0.025 binomial quantile at psi (%d of %d at "
      "0.95, %d at 0.99). Shipped cells missed: %d\n",
      allowed95, reps, allowed99, missed_cells);
  return 0;
}
