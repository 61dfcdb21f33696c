// `tiltopt sensitivity [CONFIG] [--set K=V]... [--params K,...] [--metrics M,...] [--span F]
// [--points N] [--samples N] [--seed S] [--dist KEY=SPEC]... [--jobs N] [--out DIR] [--force]
// [--no-local] [--no-sweeps] [--no-mc]`: how fragile a design is (see study/sensitivity.h).
#include <chrono>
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
#include "tiltopt/study/sensitivity.h"

namespace tiltopt::cli {
namespace {

struct SensitivityCommandOptions {
  ConfigOptions config;
  std::vector<std::string> params, metrics, dists;
  std::string objective;
  double span = 0.5;
  int points = 21;
  int samples = 200;
  uint64_t seed = 1;
  int jobs = 0;
  std::string out = "results/sensitivity";
  bool force = false, no_local = false, no_sweeps = false, no_mc = false;
};

// The analysis options from the command line and the config; false (the message printed)
// on bad input.
bool ResolveOptions(const SensitivityCommandOptions& opts, const Config& config,
                    study::SensitivityOptions* o) {
  o->params = opts.params;
  o->metrics = opts.metrics;
  o->objective = opts.objective;
  o->span = opts.span;
  o->sweep_points = opts.points;
  o->mc_samples = opts.samples;
  o->seed = opts.seed;
  o->jobs = opts.jobs;
  std::string error;
  for (const std::string& text : opts.dists) {
    study::Distribution d;
    if (!study::ParseDistribution(text, &d, &error)) {
      PrintError(std::cerr, "--dist: " + error);
      return false;
    }
    o->distributions.push_back(d);
  }
  if (!study::ResolveSensitivityOptions(config, o, &error)) {
    PrintError(std::cerr, error);
    return false;
  }
  return true;
}

// Every file a report writes, fixed or per parameter and metric, and those an earlier run
// recorded (a report for other parameters): none is overwritten, or left to pass for ours,
// without --force. With --force they are removed first: a stale sweep_*.png of a parameter
// not analysed now would pass for this report's.
int PrepareOutput(const SensitivityCommandOptions& opts) {
  const std::vector<std::string> files =
      io::WithEarlierResults(opts.out, study::SensitivityResultFiles());
  if (const int code = PrepareOutputDirOrReport(opts.out, opts.force, files, std::cerr);
      code != kExitOk) {
    return code;
  }
  if (opts.force && IsRootProcess()) io::RemoveStaleResults(opts.out, files, {});
  return kExitOk;
}

// The parts of the analysis the options ask for, each with its progress line.
struct Analyses {
  Analyses() = default;
  Analyses(const Analyses&) = delete;  // results points into this object
  Analyses& operator=(const Analyses&) = delete;
  study::LocalSensitivity local;
  std::vector<study::ParameterSweep> sweeps;
  study::MonteCarloResult mc;
  study::SensitivityResults results;  // points into the three above
};

void RunAnalyses(const SensitivityCommandOptions& opts, const Config& config,
                 const study::SensitivityOptions& o, Analyses* a) {
  const int np = static_cast<int>(o.params.size());
  if (!opts.no_local) {
    ProgressLine progress("local", "runs", 1 + 4 * np);
    a->local = study::ComputeLocal(config, o, [&](int d, int f) { progress.Update(d, f); });
    progress.Finish();
    a->results.local = &a->local;
  }
  if (!opts.no_sweeps) {
    // Points dropped for positive-only keys make the total an upper bound.
    ProgressLine progress("sweeps", "points", np * o.sweep_points + 2 * np);
    a->sweeps = study::ComputeSweeps(config, o, [&](int d, int f) { progress.Update(d, f); });
    progress.Finish();
    a->results.sweeps = &a->sweeps;
  }
  if (!opts.no_mc) {
    ProgressLine progress("monte carlo", "samples", o.mc_samples);
    a->mc = study::ComputeMonteCarlo(config, o, [&](int d, int f) { progress.Update(d, f); });
    progress.Finish();
    a->results.monte_carlo = &a->mc;
  }
}

void PrintSummaryLine(const std::string& out, int np, double wall, const Analyses& a,
                      size_t written) {
  std::cout << "sensitivity of " << np << (np == 1 ? " parameter" : " parameters") << " in "
            << Fmt(wall, 3) << " s";
  if (a.results.local) {
    std::cout << "; local: "
              << (a.local.ok ? "nominal run ok" : "nominal run " + a.local.status + ", skipped");
  }
  if (a.results.monte_carlo) {
    std::cout << "; monte carlo: " << a.mc.ok << " ok, " << a.mc.diverged << " diverged, "
              << a.mc.singular << " singular of " << a.mc.samples.size();
  }
  std::cout << "; wrote " << out << "/" << study::kSensitivityReport << " and " << written - 1
            << " more files\n";
}

int RunSensitivityCommand(const SensitivityCommandOptions& opts) {
  // Everything is validated before the output directory is touched.
  Config config;
  if (!LoadConfigOrReport(opts.config, &config, std::cerr)) return kExitBadInput;
  study::SensitivityOptions o;
  if (!ResolveOptions(opts, config, &o)) return kExitBadInput;
  // A signal ends the runs at once, and the command writes nothing; one while the report is
  // written waits until it is (see signals.h).
  InterruptGuard interrupt;
  o.stop = InterruptGuard::flag();
  if (const int code = PrepareOutput(opts); code != kExitOk) return code;

  const auto start = std::chrono::steady_clock::now();
  Analyses a;
  RunAnalyses(opts, config, o, &a);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (InterruptGuard::interrupted()) return InterruptGuard::exit_code();
  if (!IsRootProcess()) return kExitOk;  // rank 0 writes and reports for all ranks

  std::vector<std::string> written, notes;
  std::string error;
  if (!study::WriteSensitivityReport(opts.out, config, o, a.results, &written, &notes, &error)) {
    PrintError(std::cerr, error);
    return kExitIoError;
  }
  RecordResults(opts.out, written);
  PrintSummaryLine(opts.out, static_cast<int>(o.params.size()), wall, a, written.size());
  for (const std::string& n : notes) std::cout << "plot: " << n << "\n";
  if (InterruptGuard::interrupted()) return InterruptGuard::exit_code();
  return kExitOk;
}

}  // namespace

void RegisterSensitivity(CLI::App& app, CommandRunner* selected) {
  auto opts = std::make_shared<SensitivityCommandOptions>();
  CLI::App* sub = app.add_subcommand(
      "sensitivity",
      "How fragile a design is: AD gradients, elasticities and the Hessian's poorly "
      "determined directions; one-at-a-time sweeps with stability and invertibility margins; "
      "Monte Carlo over uncertain plant parameters (the controller keeps its model); writes "
      "REPORT.md, CSVs and plots");
  AddConfigOptions(sub, &opts->config);
  AddListOption(sub, "--params", &opts->params,
                "parameters as config dot paths, comma-separated (default: the attitude, "
                "altitude and position gains, gait amplitude and period unless fixed, "
                "vehicle.mass, vehicle.thrust_coefficient)")
      ->type_name("KEY,...");
  std::string others;
  for (const std::string& m : study::SensitivityMetricNames()) {
    if (m != "sup_error" && m != "ise" && m != "iae" && m != "final_error") {
      others += (others.empty() ? "" : ", ") + m;
    }
  }
  AddListOption(
      sub, "--metrics", &opts->metrics,
      "metrics, comma-separated (default sup_error,ise,iae,final_error; also " + others + ")")
      ->type_name("NAME,...");
  sub->add_option("--objective", opts->objective,
                  "metric whose Hessian is decomposed (default: the first metric)")
      ->type_name("NAME");
  sub->add_option("--span", opts->span, "sweep span, a fraction of each value")
      ->type_name("F")
      ->capture_default_str();
  sub->add_option("--points", opts->points, "points per one-at-a-time sweep")
      ->type_name("N")
      ->capture_default_str();
  sub->add_option("--samples", opts->samples, "Monte Carlo samples")
      ->type_name("N")
      ->capture_default_str();
  sub->add_option("--seed", opts->seed, "Monte Carlo seed")
      ->type_name("S")
      ->check(Count("a seed >= 0", 19))
      ->capture_default_str();
  sub->add_option("--dist", opts->dists,
                  "distribution of an uncertain parameter: KEY=normal:MEAN:SD, "
                  "KEY=uniform:LO:HI or KEY=normal_rel:SD_FRACTION; repeatable, replaces the "
                  "default (normal_rel:0.05 on plant.mass, plant.inertia[0..2], "
                  "plant.thrust_coefficient, plant.drag_coefficient and plant.arm_length: the "
                  "flown vehicle, not the controller's model)")
      ->type_name("KEY=SPEC")
      ->allow_extra_args(false);
  sub->add_option("--jobs,-j", opts->jobs, "parallel runs (0: one per hardware thread)")
      ->type_name("N")
      ->check(JobsCount())
      ->capture_default_str();
  sub->add_option("--out,-o", opts->out, "output directory (created if missing)")
      ->type_name("DIR")
      ->capture_default_str();
  sub->add_flag("--force,-f", opts->force, "overwrite a report already in the output directory");
  sub->add_flag("--no-local", opts->no_local, "skip gradients, elasticities and the Hessian");
  sub->add_flag("--no-sweeps", opts->no_sweeps, "skip the one-at-a-time sweeps and margins");
  sub->add_flag("--no-mc", opts->no_mc, "skip the Monte Carlo");
  sub->footer(
      "Exit codes: 0 the report was written (whatever the margins or failed samples), 2 bad "
      "config, --params, --metrics, --dist or usage, or a report already in DIR without "
      "--force (nothing written), 3 I/O error writing results, 130/143 interrupted by "
      "SIGINT/SIGTERM (nothing written).");
  sub->callback([opts, selected] { *selected = [opts] { return RunSensitivityCommand(*opts); }; });
}

}  // namespace tiltopt::cli
