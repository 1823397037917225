// Registration of the CLI's subcommands. Each Register* function adds one command group to
// the app; its callbacks throw safed::InputError (exit 2) or safed::CheckRefused (exit 3).
#pragma once

#include <CLI/CLI.hpp>

namespace safed::cli {

void RegisterDataCommands(CLI::App& app);       // safed data generate|inspect, safed systems
void RegisterModelCommands(CLI::App& app);      // safed model inspect
void RegisterEvtCommands(CLI::App& app);        // safed evt fit
void RegisterCertCommands(CLI::App& app);       // safed key generate, safed cert verify|show
void RegisterCertifyCommand(CLI::App& app);     // safed certify
void RegisterTrainCommand(CLI::App& app);       // safed train (libtorch builds; else exit 2)
void RegisterPlanCommands(CLI::App& app);       // safed plan, safed plan check
void RegisterExecuteCommand(CLI::App& app);     // safed execute (src/execute)
void RegisterExperimentCommand(CLI::App& app);  // safed experiment (src/experiment)

}  // namespace safed::cli
