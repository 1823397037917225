// The options of the commands that admit a model under its certificate (safed plan,
// safed plan check, safed execute), registered in one place so that they read the same.
#pragma once

#include <sys/stat.h>

#include <CLI/CLI.hpp>
#include <optional>
#include <string>
#include <vector>

#include "certificates/gate.h"
#include "certificates/ledger.h"
#include "common/error.h"
#include "common/file_io.h"

namespace safed::cli {

// What the gate asks of a certificate's attempt ledger (certificates/ledger.h).
struct LedgerArgs {
  std::string ledger;  // empty: no ledger required
  bool require_first_attempt = false;
  double min_familywise_confidence = 0.0;
};

inline void AddLedgerOptions(CLI::App* cmd, LedgerArgs* a) {
  cmd->add_option("--ledger", a->ledger,
                  "Require the certificate's attempt to be recorded in this attempt ledger");
  cmd->add_flag("--require-first-attempt", a->require_first_attempt,
                "With --ledger: refuse a certificate from a second or later attempt on its model");
  cmd->add_option("--min-familywise-confidence", a->min_familywise_confidence,
                  "With --ledger: the family-wise confidence over the model's attempts so far "
                  "must be at least this")
      ->check(CLI::Range(0.0, 1.0));
}

// The gate's ledger policy: the ledger file's bytes as read now, or none when no --ledger.
inline std::optional<certificates::LedgerPolicy> LedgerPolicyOf(const LedgerArgs& a) {
  if (a.ledger.empty()) {
    if (a.require_first_attempt || a.min_familywise_confidence > 0) {
      throw InputError("--require-first-attempt and --min-familywise-confidence need --ledger",
                       "command line");
    }
    return std::nullopt;
  }
  struct stat st;
  if (::stat(a.ledger.c_str(), &st) != 0) throw InputError("no such ledger file", a.ledger);
  return certificates::LedgerPolicy{certificates::ReadLedgerBytes(a.ledger), a.ledger,
                                    a.require_first_attempt, a.min_familywise_confidence};
}

struct GateArgs {
  std::string model, cert, now;
  std::vector<std::string> trust;
  double min_confidence = 0.0;
  LedgerArgs ledger;
};

inline void AddGateOptions(CLI::App* cmd, GateArgs* a) {
  cmd->add_option("--model", a->model, "Model bundle folder (with model.json)");
  cmd->add_option("--cert", a->cert, "The model's certificate (DSSE envelope)");
  cmd->add_option("--trust", a->trust, "Trusted public key file (PREFIX.pub); repeatable");
  cmd->add_option("--now", a->now,
                  "Check the certificate's validity window at this time "
                  "(YYYY-MM-DDTHH:MM:SSZ; default: now)");
  cmd->add_option("--min-confidence", a->min_confidence,
                  "Required joint confidence of the certificate (default 0: any)")
      ->check(CLI::Range(0.0, 1.0));
  AddLedgerOptions(cmd, &a->ledger);
}

// InputError "missing OPTION" when `value` is empty.
inline void Require(const std::string& value, const char* option) {
  if (value.empty()) throw InputError(std::string("missing ") + option, "command line");
}

}  // namespace safed::cli
