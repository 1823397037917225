// The operating characteristic of `safed certify` (docs/operating_characteristic.md): over
// fresh validation draws of each model of the known-truth suite (tests/verify/
// known_truth_suite.h), each draw with its own certify seed, the fraction certified and the
// fraction of false certificates (a stated bound below its truth), with 95 % Clopper-Pearson
// intervals, at each validation size, with each goodness-of-fit gate (interior fits, all fits,
// none; verify/certify.h GofGate). Prints a Markdown table; not run by ctest (a reduced
// version is, in tests/verify).
//
//   certify_oc [--draws N] [--rows R1,R2,...] [--cases a,b,...] [--gates interior,all,none]
//              [--threads T] [--verbose]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "common/error.h"
#include "common/progress.h"
#include "tests/verify/known_truth_suite.h"
#include "verify/evt/calibration.h"

namespace {

using safed::oc::SuiteCase;

std::vector<std::string> Split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream s(text);
  for (std::string item; std::getline(s, item, ',');) out.push_back(item);
  return out;
}

struct Args {
  int draws = 100;
  std::vector<int> rows = {2200, 20000};
  std::vector<std::string> cases;  // empty: all
  std::vector<safed::GofGate> gates = {safed::GofGate::kInteriorFits, safed::GofGate::kAllFits,
                                       safed::GofGate::kNone};
  int threads = 2;
  bool verbose = false;  // each refusal's reason on stderr
};

bool Parse(int argc, char** argv, Args* a) {
  for (int i = 1; i < argc; ++i) {
    const bool has_value = i + 1 < argc;
    if (!std::strcmp(argv[i], "--draws") && has_value) {
      a->draws = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--rows") && has_value) {
      a->rows.clear();
      for (const auto& r : Split(argv[++i])) a->rows.push_back(std::atoi(r.c_str()));
    } else if (!std::strcmp(argv[i], "--cases") && has_value) {
      a->cases = Split(argv[++i]);
    } else if (!std::strcmp(argv[i], "--gates") && has_value) {
      a->gates.clear();
      for (const auto& g : Split(argv[++i])) a->gates.push_back(safed::ParseGofGate(g, "--gates"));
    } else if (!std::strcmp(argv[i], "--threads") && has_value) {
      a->threads = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--verbose")) {
      a->verbose = true;
    } else {
      return false;
    }
  }
  return a->draws > 0 && a->threads > 0 && !a->rows.empty() && !a->gates.empty();
}

struct Tally {
  int draws = 0, certified = 0, false_certificates = 0;
  std::map<std::string, int> refused_by;
};

Tally RunCell(const SuiteCase& c, int case_index, int rows, safed::GofGate gate, const Args& a,
              double delta_u_truth) {
  const safed::ModelBundle model = safed::oc::SuiteModel(c);
  const safed::TrustedDomain domain = safed::oc::SuiteDomain();
  Tally t;
  safed::Progress progress(
      c.name + " rows " + std::to_string(rows) + " gate " + safed::GofGateName(gate), a.draws);
  for (int d = 1; d <= a.draws; ++d) {
    // Draw d of every cell uses the same data seed and the same certify seed.
    const std::uint64_t data_seed = 1000003ULL * static_cast<std::uint64_t>(case_index + 1) + d;
    safed::CertifyOptions o;
    o.seed = 500000 + static_cast<std::uint64_t>(d);
    o.num_threads = a.threads;
    o.gof_gate = gate;
    const safed::CertifySummary s =
        safed::Certify(model, domain, safed::oc::SuiteDraw(c, rows, data_seed), o);
    const safed::oc::DrawOutcome out = safed::oc::Judge(c, s, delta_u_truth);
    ++t.draws;
    t.certified += out.certified;
    t.false_certificates += out.false_certificate;
    if (!out.certified) ++t.refused_by[out.refused_by];
    if (!out.certified && a.verbose) {
      std::fprintf(stderr, "%s rows %d draw %d: %s: %s\n", c.name.c_str(), rows, d,
                   out.refused_by.c_str(), out.reason.c_str());
    }
    progress.Update(d);
  }
  progress.Finish();
  return t;
}

std::string Rate(int k, int n) {
  const auto ci = safed::evt::ClopperPearson(k, n, 0.95);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%d/%d = %.2f [%.2f, %.2f]", k, n, static_cast<double>(k) / n,
                ci.lower, ci.upper);
  return buf;
}

std::string Refusals(const Tally& t) {
  std::string s;
  for (const auto& [name, count] : t.refused_by) {
    s += (s.empty() ? "" : ", ") + name + " " + std::to_string(count);
  }
  return s.empty() ? "-" : s;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  bool parsed = false;
  try {
    parsed = Parse(argc, argv, &a);
  } catch (const safed::InputError& e) {
    std::fprintf(stderr, "%s\n", e.what());
  }
  if (!parsed) {
    std::fprintf(stderr,
                 "usage: %s [--draws N] [--rows R1,R2] [--cases a,b] [--gates interior,all,none] "
                 "[--threads T] [--verbose]\n",
                 argv[0]);
    return 2;
  }
  const std::vector<SuiteCase> suite = safed::oc::Suite();
  const double delta_u_truth = safed::oc::DeltaUTruth(safed::oc::SuiteModel(suite.front()));
  std::printf(
      "draws %d per cell; delta_u truth %.6g; psi 0.99 per constant; certify seed "
      "500000 + draw\n\n",
      a.draws, delta_u_truth);
  std::printf(
      "| case | safe | unsafe mass | phi truth | rows | GoF gate | certified [95 %% CI] | "
      "false certificates [95 %% CI] | refused by |\n|---|---|---|---|---|---|---|---|---|\n");
  for (std::size_t i = 0; i < suite.size(); ++i) {
    const SuiteCase& c = suite[i];
    bool wanted = a.cases.empty();
    for (const auto& name : a.cases) wanted = wanted || name == c.name;
    if (!wanted) continue;
    for (int rows : a.rows) {
      for (safed::GofGate gate : a.gates) {
        const Tally t = RunCell(c, static_cast<int>(i), rows, gate, a, delta_u_truth);
        std::printf("| %s | %s | %.3f | %.4g | %d | %s | %s | %s | %s |\n", c.name.c_str(),
                    c.safe ? "yes" : "no", c.unsafe_mass, c.phi_true, rows,
                    safed::GofGateName(gate), Rate(t.certified, t.draws).c_str(),
                    Rate(t.false_certificates, t.draws).c_str(), Refusals(t).c_str());
        std::fflush(stdout);
      }
    }
  }
  return 0;
}
