// safed: certifies learned robot dynamics models and their controllers (see README.md).
//
// Exit codes: 0 success; 2 bad usage or bad input; 3 a check refused; 1 an unexpected error.
// Every error is one line on stderr: "safed: error: <what>: <where>".
#include <cstdio>
#include <exception>

#include "cli/commands.h"
#include "common/error.h"
#include "verify/evt/gev_fit.h"

namespace {

// Messages quote caller data (names, JSON members, file names): escaped for the terminal.
int Error(const std::string& what, const std::string& where, int code) {
  std::fprintf(stderr, "safed: error: %s: %s\n", safed::EscapeForTerminal(what).c_str(),
               safed::EscapeForTerminal(where).c_str());
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  safed::evt::QuietSolverWarnings();
  CLI::App app{
      "safed: statistical safety certificates for learned stochastic dynamics (SAFED), and "
      "planning only with certified models"};
  app.set_version_flag("--version", "safed " SAFED_VERSION);
  app.require_subcommand(1);
  app.fallthrough(false);
  safed::cli::RegisterDataCommands(app);
  safed::cli::RegisterModelCommands(app);
  safed::cli::RegisterEvtCommands(app);
  safed::cli::RegisterCertCommands(app);
  safed::cli::RegisterCertifyCommand(app);
  safed::cli::RegisterTrainCommand(app);
  safed::cli::RegisterPlanCommands(app);
  safed::cli::RegisterExecuteCommand(app);
  safed::cli::RegisterExperimentCommand(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {
    return app.exit(e);  // --help, --version
  } catch (const CLI::ParseError& e) {
    return Error(e.what(), "command line (see safed --help)", 2);
  } catch (const safed::InputError& e) {
    return Error(e.problem(), e.location(), 2);
  } catch (const safed::CheckRefused& e) {
    std::fprintf(stderr, "safed: error: %s\n", safed::EscapeForTerminal(e.what()).c_str());
    return 3;
  } catch (const std::exception& e) {
    return Error(e.what(), "unexpected failure", 1);
  }
  return 0;
}
