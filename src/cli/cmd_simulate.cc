// `tiltopt simulate [CONFIG] [--set KEY=VALUE]... [--out DIR] [--force]`: one flight,
// written to DIR as summary.json, config.yaml, trajectory.csv and plot.png.
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include "commands.h"
#include "common.h"
#include "signals.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/io/results.h"

namespace tiltopt::cli {
namespace {

struct SimulateOptions {
  ConfigOptions config;
  std::string out = "results/simulate";
  bool force = false;
};

std::string PlotTitle(const Config& c, const RunSummary& s) {
  std::string gait = c.gait.type;
  if (c.gait.type == "fixed") {
    gait += c.gait.angles ? " (explicit angles)" : " (rho " + Fmt(c.gait.rho, 4) + ")";
  } else {
    gait += " (amplitude " + Fmt(c.gait.amplitude, 4) + ", T " + Fmt(c.gait.period, 4) + " s)";
  }
  std::string title = "gait " + gait + ", " + c.controller.decoupler + " decoupler, " +
                      c.reference.type + " reference: " + RunStatusName(s.status);
  if (s.status != RunStatus::kOk) title += " at t = " + Fmt(s.t_end, 4) + " s";
  return title;
}

void PrintSummary(const Config& c, const RunSummary& s, const std::string& dir,
                  const std::string& written, const std::string& plot_note) {
  const Eigen::Vector3d& e = s.final_error;
  std::cout << "status                 " << RunStatusName(s.status) << "\n";
  if (!s.cause.empty()) std::cout << "cause                  " << s.cause << "\n";
  std::cout << "t_end                  " << Fmt(s.t_end) << " s (duration " << Fmt(c.sim.duration)
            << " s)\n"
            << "final error            [" << Fmt(e[0], 4) << ", " << Fmt(e[1], 4) << ", "
            << Fmt(e[2], 4) << "] m\n"
            << "sup error              " << Fmt(s.sup_error, 4)
            << " m (t >= " << Fmt(c.sim.settle_time) << " s"
            << (s.t_end < c.sim.settle_time ? "; empty window, the run ended earlier" : "") << ")\n"
            << "min decoupling margin  " << Fmt(s.min_decoupling_margin, 4) << "\n"
            << "wall time              " << Fmt(s.wall_time_s, 3) << " s (" << s.steps
            << " steps)\n"
            << "output                 " << dir << " (" << written << ")\n";
  if (!plot_note.empty()) std::cout << "plot                   " << plot_note << "\n";
}

// summary.json, config.yaml, the trajectory (committed from its temporary, or dropped
// after plotting without output.trajectory) and plot.png into `dir`. `streamed`: the run
// wrote its trajectory to `trajectory`.
ResultLog WriteSimulateResults(const std::string& dir, const Config& config,
                               const RunSummary& summary, bool streamed,
                               io::TrajectoryWriter* trajectory) {
  ResultLog log(dir, io::WithEarlierResults(dir, io::ResultFileNames()));
  std::string error;
  log.Record(io::WriteSummary(dir, summary, &error), io::kSummaryFile, error);
  log.Record(io::WriteConfigYaml(dir, config,
                                 std::string("written by tiltopt ") + io::TiltoptVersion() +
                                     " simulate; rerun with: tiltopt simulate config.yaml",
                                 &error),
             io::kConfigFile, error);
  std::string plot_data;
  if (config.output.trajectory) {
    const bool ok = trajectory->Commit(&error);
    log.Record(ok, io::kTrajectoryFile, error);
    if (ok) plot_data = (std::filesystem::path(dir) / io::kTrajectoryFile).string();
  } else if (streamed && trajectory->Close(&error)) {
    plot_data = trajectory->temp_path();
  }
  if (config.output.plot) {
    if (plot_data.empty() && !io::FindGnuplot().empty()) {
      PrintWarning(std::cerr, "no trajectory to plot; plot.png not written");
    } else {
      std::string note;
      log.RecordPlot(io::WritePlot(dir, plot_data, PlotTitle(config, summary), &note),
                     io::kPlotFile, note);
    }
  }
  if (!config.output.trajectory) trajectory->Discard();
  log.Finish();
  return log;
}

int RunSimulate(const SimulateOptions& opts) {
  // Nothing touches the disk until the config is known to be good.
  Config config;
  if (!LoadConfigOrReport(opts.config, &config, std::cerr)) return kExitBadInput;

  // From here on SIGINT/SIGTERM stop the run (status interrupted); its results are still
  // written, and further signals wait until they are. (Installed before the output
  // directory is touched, so that nothing there can be left by a signal.)
  InterruptGuard interrupt;
  std::string error;
  if (const int code = PrepareOutputDirOrReport(
          opts.out, opts.force, io::WithEarlierResults(opts.out, io::ResultFileNames()), std::cerr);
      code != kExitOk) {
    return code;
  }

  // The plot is drawn from the trajectory, so stream it to a temporary file whenever either
  // is wanted; without output.trajectory the temporary is dropped after plotting.
  const bool want_plot = config.output.plot && !io::FindGnuplot().empty();
  io::TrajectoryWriter trajectory;
  const bool stream = config.output.trajectory || want_plot;
  if (stream && !trajectory.Open(opts.out, &error)) {
    PrintError(std::cerr, error);
    return kExitIoError;
  }
  TrajectorySink sink;
  if (stream) sink = [&trajectory](const TrajectorySample& s) { trajectory.Append(s); };

  const RunSummary summary = Simulate(config, sink, InterruptGuard::flag());

  if (summary.trajectory_truncated) {
    PrintWarning(std::cerr, "the trajectory stops at output.max_rows (" +
                                std::to_string(config.output.max_rows) +
                                " rows), its last row at t_end; raise output.interval or "
                                "output.max_rows");
  }
  const ResultLog written = WriteSimulateResults(opts.out, config, summary, stream, &trajectory);
  PrintSummary(config, summary, opts.out, written.WrittenList(), written.plot_note());

  if (summary.status != RunStatus::kOk) {
    std::cerr << "tiltopt: run " << RunStatusName(summary.status)
              << " at t = " << Fmt(summary.t_end) << " s: " << summary.cause << "\n";
  }
  // Unwritten results outrank a failed run: the caller cannot inspect what is not there.
  if (!written.ok()) return kExitIoError;
  if (InterruptGuard::interrupted()) return InterruptGuard::exit_code();
  return summary.status == RunStatus::kOk ? kExitOk : kExitFailed;
}

}  // namespace

void RegisterSimulate(CLI::App& app, CommandRunner* selected) {
  auto opts = std::make_shared<SimulateOptions>();
  CLI::App* sub =
      app.add_subcommand("simulate",
                         "Simulate one flight and write summary.json, config.yaml, trajectory.csv "
                         "and plot.png to the output directory");
  AddConfigOptions(sub, &opts->config);
  sub->add_option("--out,-o", opts->out, "output directory (created if missing)")
      ->type_name("DIR")
      ->capture_default_str();
  sub->add_flag("--force,-f", opts->force, "overwrite results already in the output directory");
  sub->footer(
      "Exit codes: 0 ok, 1 the run diverged, went singular or reached sim.max_steps (results "
      "still written), 2 bad config/usage or refused output directory, 3 I/O error writing "
      "results, 130/143 interrupted by SIGINT/SIGTERM (results written up to there, status "
      "interrupted).");
  sub->callback([opts, selected] { *selected = [opts] { return RunSimulate(*opts); }; });
}

}  // namespace tiltopt::cli
