// The options of the commands that admit a model under its certificate (safed plan,
// safed plan check, safed execute), registered in one place so that they read the same.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "common/error.h"

namespace safed::cli {

struct GateArgs {
  std::string model, cert, now;
  std::vector<std::string> trust;
  double min_confidence = 0.0;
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
}

// InputError "missing OPTION" when `value` is empty.
inline void Require(const std::string& value, const char* option) {
  if (value.empty()) throw InputError(std::string("missing ") + option, "command line");
}

}  // namespace safed::cli
