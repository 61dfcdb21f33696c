#include "common.h"

#include <cstdio>
#include <ostream>

#include "tiltopt/core/batch.h"
#include "tiltopt/io/config_io.h"
#include "tiltopt/io/results.h"

namespace tiltopt::cli {

void AddConfigOptions(CLI::App* app, ConfigOptions* options) {
  app->add_option("config", options->path,
                  "YAML config file (default: the built-in defaults, the paper's values)")
      ->type_name("CONFIG");
  // allow_extra_args(false): each --set takes exactly one KEY=VALUE, so a positional
  // CONFIG after it is not swallowed; the option may be repeated.
  app->add_option(
         "--set", options->overrides,
         "override one config key after loading, e.g. --set gait.type=cat_trot_continuous or "
         "--set controller.attitude.k1=[60,60,60]; repeatable, applied in order")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
}

bool LoadConfigOrReport(const ConfigOptions& options, Config* config, std::ostream& err) {
  io::ConfigError error;
  if (!io::LoadConfig(options.path, options.overrides, config, &error)) {
    PrintError(err, error.ToString());
    return false;
  }
  return true;
}

namespace {

int PrepareHere(const std::string& dir, bool force, const std::vector<std::string>& result_files,
                std::ostream& err) {
  std::string error;
  const io::OutputDirStatus status = result_files.empty()
                                         ? io::PrepareOutputDir(dir, force, &error)
                                         : io::PrepareOutputDir(dir, force, result_files, &error);
  switch (status) {
    case io::OutputDirStatus::kReady:
      return kExitOk;
    case io::OutputDirStatus::kRefused:
      PrintError(err, error);
      return kExitBadInput;
    case io::OutputDirStatus::kFailed:
      PrintError(err, error);
      return kExitIoError;
  }
  return kExitIoError;
}

}  // namespace

int PrepareOutputDirOrReport(const std::string& dir, bool force,
                             const std::vector<std::string>& result_files, std::ostream& err) {
  // In a distributed run rank 0 alone looks at and creates DIR, and decides for all.
  return FromRoot(IsRootProcess() ? PrepareHere(dir, force, result_files, err) : kExitOk);
}

void PrintError(std::ostream& err, const std::string& message) {
  err << "tiltopt: error: " << message << "\n";
}

void PrintWarning(std::ostream& err, const std::string& message) {
  err << "tiltopt: warning: " << message << "\n";
}

std::string Fmt(double v, int precision) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", precision, v);
  return buf;
}

}  // namespace tiltopt::cli
