// GEV fit speed (docs/evt.md, "Speed"): FitGev on 1,000 and 100,000 maxima (Google Benchmark,
// median of repetitions), then scipy's genextreme.fit on the same data when /usr/bin/python3
// has scipy, with the ratio. Data: maxima of blocks of 50 triangular(0, 1/2, 1) samples
// (xi ~ -1/2) and of 50 uniforms (xi ~ -1), Rng seed 1.
//
//   bench_evt [--benchmark_repetitions=N ...]
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "common/rng.h"
#include "verify/evt/calibration.h"
#include "verify/evt/endpoint_bound.h"
#include "verify/evt/gev_fit.h"

namespace {

std::vector<double> Maxima(const std::string& dist, int m) {
  const auto& d = safed::evt::FindCalibrationDistribution(dist);
  safed::Rng rng(1);
  std::vector<double> z(m);
  for (auto& v : z) {
    v = -1e300;
    for (int k = 0; k < 50; ++k) v = std::max(v, d.sample(rng));
  }
  return z;
}

const std::vector<double>& Data(const std::string& dist, int m) {
  static std::map<std::pair<std::string, int>, std::vector<double>> cache;
  auto& v = cache[{dist, m}];
  if (v.empty()) v = Maxima(dist, m);
  return v;
}

void BM_FitGev(benchmark::State& state, const std::string& dist) {
  const auto& z = Data(dist, static_cast<int>(state.range(0)));
  for (auto _ : state) {
    auto fit = safed::evt::FitGev(z);
    benchmark::DoNotOptimize(fit.loglik);
  }
}

void BM_Bound(benchmark::State& state) {
  const auto& z = Data("triangular", static_cast<int>(state.range(0)));
  const auto fit = safed::evt::FitGev(z);
  for (auto _ : state) {
    auto b = safed::evt::UpperBoundOfMaximum(z, fit, safed::evt::BoundOptions{});
    benchmark::DoNotOptimize(b.upper_bound);
  }
}

BENCHMARK_CAPTURE(BM_FitGev, triangular, std::string("triangular"))
    ->Arg(1000)
    ->Arg(100000)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_FitGev, uniform, std::string("uniform"))
    ->Arg(1000)
    ->Arg(100000)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Bound)->Arg(1000)->Unit(benchmark::kMillisecond);

// Median in-process time of FitGev over `reps` calls.
double MedianFitSeconds(const std::vector<double>& z, int reps, double* loglik) {
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto fit = safed::evt::FitGev(z);
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    *loglik = fit.loglik;
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

void SideBySide() {
  std::printf("\nside by side with scipy.stats.genextreme.fit (median wall time, same data):\n");
  std::printf(
      "| data | m | safed FitGev | safed loglik | scipy fit | scipy loglik | scipy / safed |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const std::string dist : {"triangular", "uniform"}) {
    for (const int m : {1000, 100000}) {
      const auto& z = Data(dist, m);
      const std::string file = "/tmp/bench_evt_" + dist + "_" + std::to_string(m) + ".txt";
      {
        std::ofstream out(file);
        out.precision(17);
        for (double v : z) out << v << "\n";
      }
      double ll;
      const double ours = MedianFitSeconds(z, m > 10000 ? 11 : 101, &ll);
      const std::string cmd = std::string("/usr/bin/python3 ") + SAFED_EVT_SCIPY_BENCH + " " +
                              file + " " + (m > 10000 ? "3" : "11") + " 2>/dev/null";
      FILE* p = popen(cmd.c_str(), "r");
      double scipy_s = 0, scipy_ll = 0;
      const bool ok = p && std::fscanf(p, "%lf %lf", &scipy_s, &scipy_ll) == 2;
      if (p) pclose(p);
      if (ok) {
        std::printf("| %s | %d | %.3f ms | %.6f | %.1f ms | %.6f | %.1f |\n", dist.c_str(), m,
                    ours * 1e3, ll, scipy_s * 1e3, scipy_ll, scipy_s / ours);
      } else {
        std::printf("| %s | %d | %.3f ms | %.6f | (no scipy) | | |\n", dist.c_str(), m, ours * 1e3,
                    ll);
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  SideBySide();
  return 0;
}
