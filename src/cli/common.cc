#include "common.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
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

// Held from PrepareOutputDirOrReport to ReleaseOutputDir or the end of the process (one
// output directory per command); the kernel drops its lock when the process exits, however
// it exits.
io::OutputDirClaim g_output_dir;

int Report(io::OutputDirStatus status, const std::string& error, std::ostream& err) {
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

int PrepareHere(const std::string& dir, bool force, const std::vector<std::string>& result_files,
                std::ostream& err) {
  std::string error;
  return Report(g_output_dir.Claim(dir, force, result_files, &error), error, err);
}

}  // namespace

int PrepareOutputDirOrReport(const std::string& dir, bool force,
                             const std::vector<std::string>& result_files, std::ostream& err) {
  // In a distributed run rank 0 alone looks at, locks and creates DIR, and decides for all.
  return FromRoot(IsRootProcess() ? PrepareHere(dir, force, result_files, err) : kExitOk);
}

void ReleaseOutputDir() { g_output_dir.Release(); }

CLI::Validator Count(const std::string& expected, size_t max_digits) {
  return CLI::Validator(
      [expected, max_digits](std::string& text) -> std::string {
        const bool digits = !text.empty() && text.size() <= max_digits &&
                            text.find_first_not_of("0123456789") == std::string::npos;
        return digits ? "" : "expected " + expected + ", got '" + text + "'";
      },
      "N >= 0");
}

CLI::Validator JobsCount() { return Count("0 (one per core) or a number of threads"); }

CLI::Validator PositiveFinite() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        double value = 0.0;
        const bool number = CLI::detail::lexical_cast(text, value);
        return number && value > 0.0 && std::isfinite(value)
                   ? ""
                   : "expected a positive number, got '" + text + "'";
      },
      "T > 0");
}

void RecordResults(const std::string& dir, const std::vector<std::string>& written) {
  std::string error;
  if (!io::WriteResultManifest(dir, written, &error)) PrintWarning(std::cerr, error);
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

void ResultLog::Record(bool ok, const std::string& name, const std::string& error) {
  if (ok) {
    written_.insert(name);
  } else {
    PrintError(std::cerr, error);
    ok_ = false;
  }
}

void ResultLog::RecordPlot(io::PlotStatus status, const std::string& name,
                           const std::string& note) {
  switch (status) {
    case io::PlotStatus::kWritten:
      written_.insert(name);
      break;
    case io::PlotStatus::kSkipped:
      plot_note_ = note;
      break;
    case io::PlotStatus::kFailed:
      PrintWarning(std::cerr, note);
      break;
  }
}

void ResultLog::Finish() const {
  if (!ok_) return;
  std::vector<std::string> written;
  for (const std::string& name : names_) {
    if (written_.count(name) != 0) written.push_back(name);
  }
  io::RemoveStaleResults(dir_, names_, written);
  RecordResults(dir_, written);
}

std::string ResultLog::WrittenList() const {
  std::string files;
  for (const std::string& name : names_) {
    if (written_.count(name) != 0) files += (files.empty() ? "" : ", ") + name;
  }
  return files;
}

}  // namespace tiltopt::cli
