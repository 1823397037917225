// CSV reader throughput (target: 100,000 rows x 25 columns in under 0.5 s).
// Run: build/bench/bench_csv
#include <benchmark/benchmark.h>

#include "common/csv.h"
#include "datasets/generate.h"

namespace {

// quad10d uniform data has 10 + 4 + 10 = 24 columns; rollout mode adds traj,t: 26. Use the
// uniform set plus one extra column to get exactly 25 full-precision numeric columns.
const std::string& Csv100k() {
  static const std::string csv = [] {
    safed::GenerateOptions o;
    o.system = "quad10d";
    o.num_samples = 100000;
    o.seed = 1;
    std::string text = safed::GenerateDataset(o).csv;
    std::string out;
    out.reserve(text.size() + 100000 * 20);
    std::size_t pos = 0, line = 0;
    while (pos < text.size()) {
      const std::size_t end = text.find('\n', pos);
      out.append(text, pos, end - pos);
      out += line == 0 ? ",extra\n" : ",0.123456789012345\n";
      pos = end + 1;
      ++line;
    }
    return out;
  }();
  return csv;
}

void BM_ParseCsv100kx25(benchmark::State& state) {
  const std::string& csv = Csv100k();
  for (auto _ : state) {
    safed::CsvTable t = safed::ParseCsv(csv, "bench.csv");
    benchmark::DoNotOptimize(t.values.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * csv.size()));
  state.counters["rows"] = 100000;
  state.counters["cols"] = 25;
}
BENCHMARK(BM_ParseCsv100kx25)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
