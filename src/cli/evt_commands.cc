// safed evt fit: GEV fit, psi-confidence bound of the maximum, KS goodness of fit
// (docs/evt.md; verify/evt/).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <iterator>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli/commands.h"
#include "common/csv.h"
#include "common/error.h"
#include "common/file_io.h"
#include "common/numbers.h"
#include "verify/evt/endpoint_bound.h"
#include "verify/evt/gev_fit.h"
#include "verify/evt/gof.h"

namespace safed::cli {
namespace {

struct EvtFitArgs {
  std::string file;
  std::string column;
  long long block_size = 0;
  bool block_size_given = false;
  double confidence = 0.99;
  bool json = false;
  int gof_bootstrap = 99;
  unsigned long long seed = 20260101;
};

std::string ReadInput(const std::string& file) {
  if (file == "-") {
    return std::string(std::istreambuf_iterator<char>(std::cin), std::istreambuf_iterator<char>());
  }
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError("cannot open the file", file);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// One number per line; blank lines and '#' comments ignored.
std::vector<double> ParseValues(const std::string& text, const std::string& source) {
  std::vector<double> values;
  std::size_t line_no = 0, pos = 0;
  while (pos <= text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(pos, end - pos);
    ++line_no;
    pos = end + 1;
    if (line.find('\0') != std::string::npos) {
      throw InputError("NUL byte in the input", source + ":" + std::to_string(line_no));
    }
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    const std::size_t b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos) continue;
    const std::size_t e = line.find_last_not_of(" \t\r");
    const std::string field = line.substr(b, e - b + 1);
    double v;
    if (!ParseFiniteDouble(field, &v)) {
      throw InputError("not a finite number: '" + field + "'",
                       source + ":" + std::to_string(line_no));
    }
    values.push_back(v);
  }
  return values;
}

// Throws InputError for a confidence outside (0, 1) or a given block size that is not positive.
void CheckEvtFitArgs(const EvtFitArgs& args) {
  if (!(args.confidence > 0.0 && args.confidence < 1.0)) {
    throw InputError("confidence must be in (0, 1), got " + FormatDouble(args.confidence),
                     "--confidence");
  }
  if (args.block_size_given && args.block_size <= 0) {
    throw InputError("block size must be positive, got " + std::to_string(args.block_size),
                     "--block-size");
  }
}

// The input's values: one per line, or the CSV column args.column; throws when there are none.
std::vector<double> ReadValues(const EvtFitArgs& args, const std::string& source) {
  const std::string text = ReadInput(args.file);
  std::vector<double> values;
  if (args.column.empty()) {
    values = ParseValues(text, source);
  } else {
    const CsvTable table = ParseCsv(text, source);
    const std::size_t col = table.ColumnIndex(args.column, source);
    values.reserve(table.num_rows);
    for (std::size_t r = 0; r < table.num_rows; ++r) values.push_back(table.at(r, col));
  }
  if (values.empty()) throw InputError("no values in the input", source);
  return values;
}

// The input's values and the maxima fitted to.
struct EvtInput {
  std::vector<double> values;
  std::vector<double> maxima;  // the values, or their block maxima
  std::size_t dropped = 0;     // values of an incomplete last block
};

// The maxima (block maxima with a block size); throws unless >= 10 and not all equal.
std::vector<double> MaximaOf(const std::vector<double>& values, const EvtFitArgs& args,
                             const std::string& source, std::size_t* dropped) {
  std::vector<double> maxima = values;
  if (args.block_size > 0) {
    if (values.size() < static_cast<std::size_t>(args.block_size)) {
      throw InputError("fewer values (" + std::to_string(values.size()) + ") than one block of " +
                           std::to_string(args.block_size),
                       source);
    }
    evt::BatchMaxima bm =
        evt::ComputeBatchMaxima(values, static_cast<std::size_t>(args.block_size));
    maxima = std::move(bm.maxima);
    *dropped = bm.num_dropped;
  }
  if (maxima.size() < 10) {
    throw InputError("at least 10 maxima are needed, got " + std::to_string(maxima.size()), source);
  }
  bool all_equal = true;
  for (double v : maxima) all_equal = all_equal && v == maxima[0];
  if (all_equal) {
    throw InputError("all " + std::to_string(maxima.size()) + " maxima are equal (" +
                         FormatDouble(maxima[0]) + ")",
                     source);
  }
  return maxima;
}

// The GEV fit (and its time), the bound, the goodness of fit and the fitted end point.
struct EvtStatistics {
  evt::GevFitSummary fit;
  double fit_seconds = 0.0;
  evt::BoundSummary bound;
  evt::GofSummary gof;
  double endpoint = HUGE_VAL;  // HUGE_VAL unless xi < 0
};

// Fits the GEV to the maxima, bounds their maximum and tests the fit's goodness.
EvtStatistics ComputeStatistics(const EvtFitArgs& args, const std::vector<double>& maxima) {
  EvtStatistics st;
  const auto t0 = std::chrono::steady_clock::now();
  st.fit = evt::FitGev(maxima);
  st.fit_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  evt::BoundOptions bound_options;
  bound_options.confidence = args.confidence;
  st.bound = evt::UpperBoundOfMaximum(maxima, st.fit, bound_options);
  evt::GofOptions gof_options;
  gof_options.num_bootstrap = args.gof_bootstrap;
  gof_options.seed = args.seed;
  std::string error;
  if (!gof_options.IsValid(&error)) throw InputError(error, "--gof-bootstrap");
  st.gof = evt::GevGoodnessOfFit(maxima, st.fit, gof_options);
  st.endpoint = st.fit.params.xi < 0.0 ? st.fit.params.UpperEndpoint() : HUGE_VAL;
  return st;
}

// The outcome: status, reason and the bound (HUGE_VAL unless bounded).
struct EvtVerdict {
  std::string status, reason;
  double upper_bound = HUGE_VAL;
};

// The outcome of the statistics: a rejected fit, a bound, or no bound.
EvtVerdict VerdictOf(const EvtStatistics& st) {
  EvtVerdict v;
  if (st.fit.status == evt::FitStatus::kFailed) {
    v.status = "rejected_fit";
    v.reason = "GEV fit failed: " + st.fit.reason;
  } else if (st.gof.gating_pvalue < 0.05) {
    v.status = "rejected_fit";
    v.reason = "KS goodness of fit rejected (parametric-bootstrap p = " +
               FormatDouble(st.gof.gating_pvalue) + " < 0.05)";
  } else if (st.bound.status == evt::BoundStatus::kBounded) {
    v.status = "bounded";
    v.upper_bound = st.bound.upper_bound;
    v.reason = st.bound.reason;
  } else {
    v.status = "unbounded";
    v.reason = st.bound.reason;
  }
  return v;
}

// Prints the result as one JSON object.
void PrintJson(const EvtFitArgs& args, const std::string& source, const EvtInput& input,
               const EvtStatistics& st, const EvtVerdict& verdict) {
  const evt::GevFitSummary& fit = st.fit;
  const evt::BoundSummary& bound = st.bound;
  const evt::GofSummary& gof = st.gof;
  nlohmann::json j;
  j["file"] = source;
  j["n_values"] = input.values.size();
  j["block_size"] = args.block_size > 0 ? nlohmann::json(args.block_size) : nlohmann::json();
  j["n_dropped"] = input.dropped;
  j["n_maxima"] = input.maxima.size();
  j["mu"] = FiniteOrNull(fit.params.mu);
  j["sigma"] = FiniteOrNull(fit.params.sigma);
  j["xi"] = FiniteOrNull(fit.params.xi);
  j["loglik"] = FiniteOrNull(fit.loglik);
  j["se"] = {{"mu", FiniteOrNull(fit.se[0])},
             {"sigma", FiniteOrNull(fit.se[1])},
             {"xi", FiniteOrNull(fit.se[2])}};
  j["fit_status"] = evt::ToString(fit.status);
  j["fit_regime"] = evt::ToString(fit.regime);
  j["upper_endpoint"] = FiniteOrNull(st.endpoint);
  j["sample_maximum"] = bound.sample_maximum;
  j["upper_bound"] = FiniteOrNull(verdict.upper_bound);
  j["confidence"] = args.confidence;
  j["bound_method"] = bound.method;
  j["xi_upper"] = FiniteOrNull(bound.xi_upper);
  j["tail_index"] = bound.tail_index > 0 ? FiniteOrNull(bound.tail_index) : nlohmann::json();
  j["num_order_statistics"] = bound.num_order_statistics;
  j["ks_statistic"] = gof.plain.statistic;
  j["ks_pvalue"] = gof.plain.pvalue;
  j["gating_pvalue"] = gof.gating_pvalue;
  j["gating_method"] = "parametric_bootstrap_ks";
  j["gating_bootstrap"] = gof.num_bootstrap;
  j["gating_seed"] = gof.seed;
  j["status"] = verdict.status;
  j["reason"] = verdict.reason;
  j["fit_seconds"] = st.fit_seconds;
  std::printf("%s\n", j.dump().c_str());
}

// Prints the result as text.
void PrintText(const EvtFitArgs& args, const std::string& source, const EvtInput& input,
               const EvtStatistics& st, const EvtVerdict& verdict) {
  const evt::GevFitSummary& fit = st.fit;
  const evt::BoundSummary& bound = st.bound;
  const evt::GofSummary& gof = st.gof;
  std::printf("%s: %zu maxima", source.c_str(), input.maxima.size());
  if (args.block_size > 0) {
    std::printf(" (blocks of %lld from %zu values, %zu dropped)", args.block_size,
                input.values.size(), input.dropped);
  }
  std::printf("\n  GEV fit %s (%s): mu = %.8g, sigma = %.8g, xi = %.6g, loglik = %.8g\n",
              evt::ToString(fit.status), evt::ToString(fit.regime), fit.params.mu, fit.params.sigma,
              fit.params.xi, fit.loglik);
  std::printf("  se: mu %.3g, sigma %.3g, xi %.3g; fit %.3f ms\n", fit.se[0], fit.se[1], fit.se[2],
              st.fit_seconds * 1e3);
  std::printf("  end point estimate %.8g, sample maximum %.8g\n", st.endpoint,
              bound.sample_maximum);
  std::printf(
      "  KS D = %.5g, p = %.4g (exact, conservative); gating p = %.4g (parametric "
      "bootstrap, %d, seed %llu)\n",
      gof.plain.statistic, gof.plain.pvalue, gof.gating_pvalue, gof.num_bootstrap,
      static_cast<unsigned long long>(gof.seed));
  if (verdict.status == "bounded") {
    std::printf("  %s: maximum <= %.10g with confidence %g (%s)\n", verdict.status.c_str(),
                verdict.upper_bound, args.confidence, bound.method.c_str());
  } else {
    std::printf("  %s: no bound (%s)\n", verdict.status.c_str(), verdict.reason.c_str());
  }
}

void RunEvtFit(const EvtFitArgs& args) {
  const std::string source = args.file == "-" ? "<stdin>" : args.file;
  CheckEvtFitArgs(args);
  EvtInput input;
  input.values = ReadValues(args, source);
  input.maxima = MaximaOf(input.values, args, source, &input.dropped);

  const EvtStatistics st = ComputeStatistics(args, input.maxima);
  const EvtVerdict verdict = VerdictOf(st);

  if (args.json) {
    PrintJson(args, source, input, st, verdict);
    return;
  }
  PrintText(args, source, input, st, verdict);
}

}  // namespace

void RegisterEvtCommands(CLI::App& app) {
  auto* evt = app.add_subcommand("evt", "Extreme-value statistics: bound a maximum from data");
  evt->require_subcommand(1);
  auto args = std::make_shared<EvtFitArgs>();
  auto* fit = evt->add_subcommand(
      "fit", "Fit a GEV to maxima and bound the maximum with confidence PSI (docs/evt.md)");
  fit->add_option("file", args->file,
                  "One number per line ('#' comments, blank lines ignored), a CSV with --column, "
                  "or - for stdin")
      ->required();
  fit->add_option("--column", args->column, "CSV column to read (the file has a header)");
  auto* block =
      fit->add_option("--block-size", args->block_size,
                      "Reduce consecutive groups of B values to their maxima (remainder dropped)");
  fit->add_option("--confidence", args->confidence, "Confidence psi of the bound")
      ->capture_default_str();
  fit->add_flag("--json", args->json, "One JSON object on stdout");
  fit->add_option("--gof-bootstrap", args->gof_bootstrap,
                  "Parametric-bootstrap replicates of the gating KS p-value (>= 19)")
      ->capture_default_str();
  fit->add_option("--seed", args->seed, "Seed of the bootstrap (recorded in the output)")
      ->capture_default_str();
  fit->callback([args, block] {
    args->block_size_given = block->count() > 0;
    RunEvtFit(*args);
  });
}

}  // namespace safed::cli
