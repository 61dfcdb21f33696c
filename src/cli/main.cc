// tiltopt: the command-line front end (see `tiltopt --help`).
#include <CLI/CLI.hpp>
#include <exception>
#include <filesystem>
#include <iostream>
#include <string>

#include "commands.h"
#include "common.h"
#include "tiltopt/core/batch.h"
#include "tiltopt/io/results.h"
#include "tiltopt/study/mpi_session.h"

namespace {

constexpr char kFooter[] =
    "Exit codes:\n"
    "  0  success\n"
    "  1  the run failed (diverged or singular; results are still written) or a\n"
    "     condition does not hold (check)\n"
    "  2  bad input: config file, --set override, usage, or an output directory that\n"
    "     already holds results (pass --force)\n"
    "  3  I/O error writing results\n"
    "  130/143  interrupted by SIGINT/SIGTERM: simulate and optimize write what they have\n"
    "     (status interrupted), sweep, sensitivity and reproduce write nothing\n"
    "     (and remove the output directory they made)\n"
    "\n"
    "Run 'tiltopt SUBCOMMAND --help' for the options of each subcommand.";

int Main(int argc, char** argv, tiltopt::study::MpiSession* session) {
  using namespace tiltopt::cli;
  CLI::App app{"tiltopt: tilt-rotor quadrotor simulation, stability conditions and results",
               "tiltopt"};
  app.set_version_flag("--version", std::string("tiltopt ") + tiltopt::io::TiltoptVersion());
  app.require_subcommand(1);
  app.footer(kFooter);

  CommandRunner selected;
  RegisterSimulate(app, &selected);
  RegisterCheck(app, &selected);
  RegisterReproduce(app, &selected);
  RegisterSweep(app, &selected);
  RegisterOptimize(app, &selected);
  RegisterGradientCheck(app, &selected);
  RegisterSensitivity(app, &selected);

  // An unknown word where the subcommand goes: say which (CLI11 says only that one is
  // required).
  std::string names;
  bool known = false;
  for (const CLI::App* sub : app.get_subcommands({})) {
    names += (names.empty() ? "" : ", ") + sub->get_name();
    known = known || (argc > 1 && sub->get_name() == argv[1]);
  }
  if (argc > 1 && argv[1][0] != '-' && !known) {
    std::cerr << "tiltopt: error: unknown command '" << argv[1] << "' (commands: " << names
              << ")\n";
    return kExitBadInput;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version arrive here as "errors" with exit code 0; everything else is a
    // usage error, which we report with one exit code (CLI11's own codes vary by error).
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitBadInput;
  }
  if (!selected) return kExitBadInput;  // unreachable with require_subcommand(1)
  // Under mpirun/srun the batch commands share their work over the ranks; any other
  // command is one run, made by rank 0 alone.
  bool distributed = false;
  for (const char* name : {"sweep", "reproduce", "sensitivity", "optimize"}) {
    distributed = distributed || app.got_subcommand(name);
  }
  if (distributed) {
    session->Distribute();
  } else if (session->rank() != 0) {
    return kExitOk;
  }
  const int code = selected();
  return tiltopt::FromRoot(code);  // every rank exits with rank 0's code
}

}  // namespace

int main(int argc, char** argv) {
  tiltopt::study::MpiSession session(&argc, &argv);
  // A fault in a run is a result, not an exception; what arrives here is unexpected.
  // Filesystem trouble means results could not be written (3); anything else is blamed on
  // the input (2), the documented catch-all.
  // Whatever the command's outcome, a directory it made and wrote nothing into goes.
  struct ReleaseAtExit {
    ~ReleaseAtExit() { tiltopt::cli::ReleaseOutputDir(); }
  } release;
  try {
    return Main(argc, argv, &session);
  } catch (const std::filesystem::filesystem_error& e) {
    std::cerr << "tiltopt: error: " << e.what() << "\n";
    return tiltopt::cli::kExitIoError;
  } catch (const std::ios_base::failure& e) {
    std::cerr << "tiltopt: error: " << e.what() << "\n";
    return tiltopt::cli::kExitIoError;
  } catch (const std::exception& e) {
    std::cerr << "tiltopt: error: " << e.what() << "\n";
    return tiltopt::cli::kExitBadInput;
  }
}
