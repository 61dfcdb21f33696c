// `tiltopt simulate [CONFIG] [--set KEY=VALUE]... [--out DIR] [--force]`: one flight,
// written to DIR as summary.json, config.yaml, trajectory.csv and plot.png.
#include <filesystem>
#include <iostream>
#include <memory>
#include <set>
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

int RunSimulate(const SimulateOptions& opts) {
  // Nothing touches the disk until the config is known to be good.
  Config config;
  if (!LoadConfigOrReport(opts.config, &config, std::cerr)) return kExitBadInput;

  // From here on SIGINT/SIGTERM stop the run (status interrupted); its results are still
  // written, and further signals wait until they are. (Installed before the output
  // directory is touched, so that nothing there can be left by a signal.)
  InterruptGuard interrupt;
  std::string error;
  if (const int code = PrepareOutputDirOrReport(opts.out, opts.force, {}, std::cerr);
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

  bool io_ok = true;
  std::set<std::string> written;
  auto record = [&](bool ok, const char* name) {
    if (ok) {
      written.insert(name);
    } else {
      PrintError(std::cerr, error);
      io_ok = false;
    }
  };
  record(io::WriteSummary(opts.out, summary, &error), io::kSummaryFile);
  record(io::WriteConfigYaml(opts.out, config,
                             std::string("written by tiltopt ") + io::TiltoptVersion() +
                                 " simulate; rerun with: tiltopt simulate config.yaml",
                             &error),
         io::kConfigFile);

  std::string plot_data;
  if (config.output.trajectory) {
    const bool ok = trajectory.Commit(&error);
    record(ok, io::kTrajectoryFile);
    if (ok) plot_data = (std::filesystem::path(opts.out) / io::kTrajectoryFile).string();
  } else if (stream && trajectory.Close(&error)) {
    plot_data = trajectory.temp_path();
  }

  std::string plot_note;
  if (config.output.plot) {
    std::string note;
    if (plot_data.empty() && want_plot) {
      PrintWarning(std::cerr, "no trajectory to plot; plot.png not written");
    } else {
      // plot.png is a convenience: failing to draw it never fails the run.
      switch (io::WritePlot(opts.out, plot_data, PlotTitle(config, summary), &note)) {
        case io::PlotStatus::kWritten:
          written.insert(io::kPlotFile);
          break;
        case io::PlotStatus::kSkipped:
          plot_note = note;  // no gnuplot is a normal set-up, not worth a warning
          break;
        case io::PlotStatus::kFailed:
          PrintWarning(std::cerr, note);
          break;
      }
    }
  }
  if (!config.output.trajectory) trajectory.Discard();

  // With --force, results of an earlier run that this run did not rewrite (say, its
  // trajectory.csv when this one has output.trajectory false) would be mistaken for ours.
  if (io_ok) {
    for (const std::string& name : io::ResultFileNames()) {
      if (written.count(name) == 0) {
        std::error_code ec;
        std::filesystem::remove(std::filesystem::path(opts.out) / name, ec);
      }
    }
  }

  std::string files;
  for (const std::string& name : io::ResultFileNames()) {
    if (written.count(name) != 0) files += (files.empty() ? "" : ", ") + name;
  }
  PrintSummary(config, summary, opts.out, files, plot_note);

  if (summary.status != RunStatus::kOk) {
    std::cerr << "tiltopt: run " << RunStatusName(summary.status)
              << " at t = " << Fmt(summary.t_end) << " s: " << summary.cause << "\n";
  }
  // Unwritten results outrank a failed run: the caller cannot inspect what is not there.
  if (!io_ok) return kExitIoError;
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
