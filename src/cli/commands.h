// The subcommands of `tiltopt`, one per src/cli/cmd_NAME.cc.
//
// Each RegisterNAME() adds its subcommand and options to `app`; when that subcommand is
// selected on the command line, its parse callback stores what to run in *selected, and
// main() runs it after parsing.
#pragma once

#include <CLI/CLI.hpp>

#include "common.h"

namespace tiltopt::cli {

void RegisterSimulate(CLI::App& app, CommandRunner* selected);       // cmd_simulate.cc
void RegisterCheck(CLI::App& app, CommandRunner* selected);          // cmd_check.cc
void RegisterReproduce(CLI::App& app, CommandRunner* selected);      // cmd_reproduce.cc
void RegisterSweep(CLI::App& app, CommandRunner* selected);          // cmd_sweep.cc
void RegisterOptimize(CLI::App& app, CommandRunner* selected);       // cmd_optimize.cc
void RegisterGradientCheck(CLI::App& app, CommandRunner* selected);  // cmd_gradient_check.cc
void RegisterSensitivity(CLI::App& app, CommandRunner* selected);    // cmd_sensitivity.cc

}  // namespace tiltopt::cli
