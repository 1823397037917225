// The audit path's commands as functions: `safed certify`, `safed cert verify`, `safed plan`
// and `safed plan check` call these, and so does the Python module (python/safed, `safed.core`), so
// that both give the same numbers from the same code. Each throws InputError for bad input with
// the message the CLI prints.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "certificates/ledger.h"
#include "cli/gate_options.h"
#include "verify/certify.h"

namespace safed::cli {

struct CertifyArgs {
  std::string model, validation, key, out, report;
  std::string ledger;  // attempt ledger to append to (certificates/ledger.h); empty: none
  double confidence = 0.99;
  std::uint64_t seed = 1;
  int valid_days = 30;
  int threads = 2;
  std::string issued_at;           // RFC 3339 UTC; default now
  std::vector<std::string> plans;  // NAME=BATCHESxSIZE
  std::int64_t phi_batches = CertifyOptions{}.phi_num_batches;
  double delta_u_radius = CertifyOptions{}.delta_u_radius;
  std::string gof_gate = GofGateName(CertifyOptions{}.gof_gate);
};

struct CertifyOutcome {
  nlohmann::json summary;    // CertifySummaryToJson (verify/certify.h)
  std::string brief_report;  // what `safed certify` prints
  bool certified = false;
  std::string certificate_id;  // of the certificate written to args.out (certified only)
  std::optional<certificates::LedgerEntry> ledger_entry;  // the line appended to args.ledger
};

// `safed certify`: the summary, the attempt's line in args.ledger (in both outcomes, before
// any other file is written), the report (args.report, in both outcomes) and, when every
// constant is certified, the signed certificate at args.out (which records the line).
// `on_summary`, when given, sees the outcome once the statistics are done and the attempt is
// in the ledger, before the report or the certificate is written (the CLI prints the brief
// report then, so that a failed write does not lose it).
CertifyOutcome CertifyAndSign(const CertifyArgs& args,
                              const std::function<void(const CertifyOutcome&)>& on_summary = {});

struct VerifyArgs {
  std::string cert;
  std::vector<std::string> trust;
  std::string model_dir;
  bool json = false;
  double min_confidence = 0;
  std::string now;
  LedgerArgs ledger;
};

// `safed cert verify --json`: the gate's verdict ({"valid", "check", "message", ...; the
// constants when valid}).
nlohmann::json VerifyCertificateFile(const VerifyArgs& args);

// What `plan` and `plan check` both load.
struct CommonArgs : GateArgs {
  std::string scenario;
};

struct PlanArgs {
  CommonArgs common;
  std::string planner = "safed";
  std::uint64_t seed = 1;
  std::string out;
  std::int64_t max_iterations = 0;  // 0: the scenario's (or the default)
  bool no_tree = false;
  std::string network_kernel;  // empty: the fastest this processor runs
};

// `safed plan`: {"status", "reason", "planner", "brief"; when solved "edges", "duration_s",
// "iterations"}; the plan is written to args.out when solved (and args.out is given). A plan
// not found is a status, not an error.
nlohmann::json PlanToFile(const PlanArgs& args);

struct CheckArgs {
  CommonArgs common;
  std::string plan;
  int refine = 8;
};

// `safed plan check`: {"passed", "failures": [{"check", "index", "t_s", "message"}],
// "tube_checked", "fine_points", "max_state_deviation", "max_eta_understatement", "max_eta",
// "min_clearance_m", "brief"}.
nlohmann::json CheckPlanFile(const CheckArgs& args);

}  // namespace safed::cli
