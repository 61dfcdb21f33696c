// `tiltopt sweep [CONFIG] [--set KEY=VALUE]... --param KEY=SPEC... [--metric NAME]...
// [--out DIR] [--jobs N] [--force]`: the full grid of the swept parameters, simulated in
// parallel, written to DIR as sweep.csv, config.yaml and one PNG per requested metric.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "common.h"
#include "progress.h"
#include "signals.h"
#include "tiltopt/core/batch.h"
#include "tiltopt/io/results.h"
#include "tiltopt/study/sweep.h"

namespace tiltopt::cli {
namespace {

constexpr char kSweepCsv[] = "sweep.csv";
constexpr char kDefaultPlotMetric[] = "sup_error";

struct SweepOptions {
  ConfigOptions config;
  std::vector<std::string> params;   // "KEY=SPEC", as typed
  std::vector<std::string> metrics;  // metrics to plot (empty: sup_error)
  std::string out = "results/sweep";
  int jobs = 0;
  bool force = false;
};

// Every file a sweep may write: their presence refuses DIR without --force, and with
// --force the ones this sweep did not rewrite are removed (a stale plot of another metric
// would pass for this sweep's).
std::vector<std::string> SweepResultFiles() {
  std::vector<std::string> files = {kSweepCsv, io::kConfigFile};
  for (const std::string& c : study::SweepMetricColumns(study::SweepMetricNames())) {
    files.push_back(study::SweepPlotFile(c));
  }
  return files;
}

// The swept parameters as typed (`--param KEY=SPEC`); false after printing the error.
bool ParseParams(const SweepOptions& opts, std::vector<study::SweepParameter>* params) {
  for (const std::string& text : opts.params) {
    study::SweepParameter p;
    std::string error;
    if (!study::ParseSweepParameter(text, &p, &error)) {
      PrintError(std::cerr, "--param: " + error);
      return false;
    }
    params->push_back(std::move(p));
  }
  return true;
}

// The metrics to plot, each once (sup_error when none is named); false after printing the
// error.
bool ParsePlotMetrics(const SweepOptions& opts, std::vector<std::string>* plot_metrics) {
  for (const std::string& m : opts.metrics) {
    if (!study::IsSweepMetric(m)) {
      std::string names;
      for (const std::string& n : study::SweepMetricNames())
        names += (names.empty() ? "" : ", ") + n;
      PrintError(std::cerr, "--metric: unknown metric '" + m + "'; expected one of " + names +
                                " (or final_error_x, final_error_y, final_error_z)");
      return false;
    }
    if (std::find(plot_metrics->begin(), plot_metrics->end(), m) == plot_metrics->end()) {
      plot_metrics->push_back(m);
    }
  }
  if (plot_metrics->empty()) plot_metrics->push_back(kDefaultPlotMetric);
  return true;
}

// sweep.csv holds every deterministic metric, plus any other one asked for (wall_time_s,
// which then makes the file differ from run to run).
std::vector<std::string> CsvMetrics(const std::vector<std::string>& plot_metrics) {
  std::vector<std::string> csv_metrics = study::DefaultSweepMetrics();
  for (const std::string& m : plot_metrics) {
    const std::vector<std::string> have = study::SweepMetricColumns(csv_metrics);
    for (const std::string& column : study::SweepMetricColumns({m})) {
      if (std::find(have.begin(), have.end(), column) == have.end()) {
        csv_metrics.push_back(m);
        break;
      }
    }
  }
  return csv_metrics;
}

// sweep.csv, config.yaml and the plots into opts.out; with every write ok, the result files
// of an earlier sweep that this one did not rewrite are removed.
ResultLog WriteSweepResults(const SweepOptions& opts, const Config& base,
                            const std::vector<study::SweepParameter>& params,
                            const std::vector<study::SweepPoint>& points,
                            const std::vector<std::string>& plot_metrics) {
  ResultLog log(opts.out, io::WithEarlierResults(opts.out, SweepResultFiles()));
  std::string error;
  namespace fs = std::filesystem;
  log.Record(io::WriteFileAtomic((fs::path(opts.out) / kSweepCsv).string(),
                                 study::SweepCsv(params, points, CsvMetrics(plot_metrics)), &error),
             kSweepCsv, error);
  std::string header = std::string("written by tiltopt ") + io::TiltoptVersion() +
                       " sweep: the base config, before the swept parameters\n";
  for (size_t k = 0; k < params.size(); ++k) {
    header += "--param " + opts.params[k] + " (" + std::to_string(params[k].values.size()) +
              (params[k].values.size() == 1 ? " value)\n" : " values)\n");
  }
  log.Record(io::WriteConfigYaml(opts.out, base, header, &error), io::kConfigFile, error);
  if (base.output.plot) {
    for (const std::string& column : study::SweepMetricColumns(plot_metrics)) {
      std::string note;
      log.RecordPlot(study::WriteSweepPlot(opts.out, params, points, column, &note),
                     study::SweepPlotFile(column), note);
    }
  }
  log.Finish();
  return log;
}

// The console summary: the points by status, the swept keys, the files written.
void PrintSweepSummary(const SweepOptions& opts, const std::vector<study::SweepParameter>& params,
                       const std::vector<study::SweepPoint>& points, double wall,
                       const ResultLog& written) {
  int ok = 0, diverged = 0, singular = 0, step_limit = 0;
  for (const study::SweepPoint& p : points) {
    switch (p.summary.status) {
      case RunStatus::kOk:
        ++ok;
        break;
      case RunStatus::kDiverged:
        ++diverged;
        break;
      case RunStatus::kSingular:
        ++singular;
        break;
      case RunStatus::kStepLimit:
      case RunStatus::kInterrupted:
        ++step_limit;
        break;
    }
  }
  std::string keys;
  for (const study::SweepParameter& p : params) {
    keys += (keys.empty() ? "" : " x ") + p.key + " (" + std::to_string(p.values.size()) + ")";
  }
  const int total = static_cast<int>(points.size());
  const int threads = EffectiveJobs(opts.jobs, total);
  std::cout << "swept " << total << (total == 1 ? " point" : " points") << " over " << keys
            << " on " << threads << (threads == 1 ? " thread" : " threads") << " in "
            << Fmt(wall, 3) << " s: " << ok << " ok, " << diverged << " diverged, " << singular
            << " singular"
            << (step_limit > 0 ? ", " + std::to_string(step_limit) + " at sim.max_steps" : "")
            << "; wrote " << opts.out << " (" << written.WrittenList() << ")\n";
  if (!written.plot_note().empty()) std::cout << "plot: " << written.plot_note() << "\n";
}

int RunSweepCommand(const SweepOptions& opts) {
  // Nothing touches the disk until the base config, every --param, every --metric and
  // every point of the grid are known to be good.
  Config base;
  if (!LoadConfigOrReport(opts.config, &base, std::cerr)) return kExitBadInput;
  std::vector<study::SweepParameter> params;
  std::vector<std::string> plot_metrics;
  if (!ParseParams(opts, &params) || !ParsePlotMetrics(opts, &plot_metrics)) {
    return kExitBadInput;
  }
  std::vector<study::SweepPoint> points;
  io::ConfigError config_error;
  if (!study::ExpandSweep(opts.config.path, opts.config.overrides, params, &points,
                          &config_error)) {
    PrintError(std::cerr, study::DescribeSweepError(config_error, params));
    return kExitBadInput;
  }
  // A signal ends the runs at once, and the sweep writes nothing; one while the results are
  // written waits until they are (see signals.h).
  InterruptGuard interrupt;
  if (const int code = PrepareOutputDirOrReport(
          opts.out, opts.force, io::WithEarlierResults(opts.out, SweepResultFiles()), std::cerr);
      code != kExitOk) {
    return code;
  }

  const auto start = std::chrono::steady_clock::now();
  {
    ProgressLine progress("sweep", "points", static_cast<int>(points.size()));
    // Points in lockstep have no wall time of their own: a sweep that reports it runs each
    // point by itself.
    const std::vector<std::string> csv = CsvMetrics(plot_metrics);
    const bool timed = std::find(csv.begin(), csv.end(), "wall_time_s") != csv.end();
    study::RunSweep(
        &points, opts.jobs, [&progress](int done, int failed) { progress.Update(done, failed); },
        InterruptGuard::flag(), !timed);
    progress.Finish();
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (InterruptGuard::interrupted()) return InterruptGuard::exit_code();
  if (!IsRootProcess()) return kExitOk;  // rank 0 writes and reports for all ranks

  const ResultLog written = WriteSweepResults(opts, base, params, points, plot_metrics);
  PrintSweepSummary(opts, params, points, wall, written);
  if (written.ok() && InterruptGuard::interrupted()) return InterruptGuard::exit_code();
  return written.ok() ? kExitOk : kExitIoError;
}

}  // namespace

void RegisterSweep(CLI::App& app, CommandRunner* selected) {
  auto opts = std::make_shared<SweepOptions>();
  CLI::App* sub = app.add_subcommand(
      "sweep",
      "Simulate the full grid of one or more swept config keys in parallel and write "
      "sweep.csv, config.yaml and a plot per metric to the output directory");
  AddConfigOptions(sub, &opts->config);
  sub->add_option("--param,-p", opts->params,
                  "a swept key and its values: a list (--param gait.period=0.5,1,2, "
                  "--param controller.decoupler=conventional,modified, "
                  "--param controller.attitude.k1=[60,60,60],[30,30,30]) or a range "
                  "START:STEP:STOP with the stop included (--param gait.period=0.5:0.5:6); "
                  "repeatable, several make a full grid (the first varies slowest)")
      ->type_name("KEY=SPEC")
      ->allow_extra_args(false)
      ->required();
  sub->add_option("--metric,-m", opts->metrics,
                  "plot this summary.json metric against the first swept key, one curve per "
                  "value of the others (default sup_error); repeatable")
      ->type_name("NAME")
      ->allow_extra_args(false);
  sub->add_option("--out,-o", opts->out, "output directory (created if missing)")
      ->type_name("DIR")
      ->capture_default_str();
  sub->add_option("--jobs,-j", opts->jobs, "parallel runs (0: one per hardware thread)")
      ->type_name("N")
      ->check(JobsCount())
      ->capture_default_str();
  sub->add_flag("--force,-f", opts->force, "overwrite results already in the output directory");
  sub->footer(
      "sweep.csv has one row per point: the swept values, status (ok, diverged, singular, "
      "step_limit) and the summary.json metrics (the tracking metrics nan where a point did "
      "not end ok); it is identical, byte for byte, for any --jobs. A failed point is a row, "
      "not a failure.\n"
      "Exit codes: 0 the sweep completed (even with failed points), 2 bad config, --param, "
      "--metric or usage, or refused output directory, 3 I/O error writing results, 130/143 "
      "interrupted by SIGINT/SIGTERM (nothing written).");
  sub->callback([opts, selected] { *selected = [opts] { return RunSweepCommand(*opts); }; });
}

}  // namespace tiltopt::cli
