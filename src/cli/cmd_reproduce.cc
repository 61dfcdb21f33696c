// `tiltopt reproduce [--out DIR] [--force] [--configs DIR] [--periods LIST] [--set ...]`:
// every experiment of sections 6-7, the paper's claims checked, figures and REPORT.md.
#include <algorithm>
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
#include "tiltopt/study/reproduce.h"

namespace tiltopt::cli {
namespace {

struct ReproduceCliOptions {
  study::ReproduceOptions run;
  std::string out = "results/paper";
  bool force = false;
};

// The files a reproduction may write, and those an earlier run recorded in `dir`.
std::vector<std::string> ReproduceFiles(const std::string& dir) {
  std::vector<std::string> names = {"REPORT.md"};
  for (int f = 4; f <= 14; ++f) {
    names.push_back("fig" + std::to_string(f) + ".csv");
    names.push_back("fig" + std::to_string(f) + ".png");
  }
  return io::WithEarlierResults(dir, names);
}

// The `names` present in `dir`, "a, b, c".
std::string ExistingList(const std::string& dir, const std::vector<std::string>& names) {
  std::string list;
  std::error_code ec;
  for (const std::string& name : names) {
    if (std::filesystem::exists(std::filesystem::path(dir) / name, ec)) {
      list += (list.empty() ? "" : ", ") + name;
    }
  }
  return list;
}

int RunReproduce(ReproduceCliOptions opts) {
  for (double p : opts.run.periods) {
    if (!(p > 0.0)) {
      PrintError(std::cerr, "--periods: every period must be positive, got " + Fmt(p));
      return kExitBadInput;
    }
  }
  std::vector<std::string>& refs = opts.run.references;  // "line,line" runs the line once
  for (auto it = refs.begin(); it != refs.end(); ++it)
    refs.erase(std::remove(it + 1, refs.end(), *it), refs.end());
  // Refuse before running anything when earlier results would be overwritten; the folder
  // itself is made only once every config has loaded and every run is done.
  const std::filesystem::path report = std::filesystem::path(opts.out) / "REPORT.md";
  const std::vector<std::string> names = ReproduceFiles(opts.out);
  const std::string existing = opts.force ? "" : ExistingList(opts.out, names);
  if (FromRoot(!existing.empty()) != 0) {
    PrintError(std::cerr,
               "results exist in " + opts.out + " (" + existing + "); pass --force to overwrite");
    return kExitBadInput;
  }

  study::Reproduction r;
  io::ConfigError error;
  int failed = 0;
  // The total is known once the configs are loaded; the first callback sizes the line.
  std::unique_ptr<ProgressLine> progress;
  const bool ok = study::Reproduce(opts.run, &r, &error, [&](int done, int total) {
    if (!progress) progress = std::make_unique<ProgressLine>("reproduce", "runs", total);
    progress->Update(done, failed);
  });
  if (progress) progress->Finish();
  if (!ok) {
    PrintError(std::cerr, error.ToString());
    return kExitBadInput;
  }
  if (!IsRootProcess()) return kExitOk;  // rank 0 writes and reports for all ranks

  std::string write_error;
  // A signal while the report is written waits until it is (see signals.h).
  InterruptGuard interrupt;
  if (const int code = PrepareOutputDirOrReport(opts.out, opts.force, names, std::cerr);
      code != kExitOk) {
    return code;
  }
  // With --force, an earlier run's figures that this one does not draw (its other reference)
  // would pass for this report's.
  io::RemoveStaleResults(opts.out, names, {});
  std::vector<std::string> warnings;
  if (!study::WriteReproduction(r, opts.out, &write_error, &warnings)) {
    PrintError(std::cerr, write_error);
    return kExitIoError;
  }
  std::vector<std::string> written;
  for (const std::string& name : names) {
    if (std::filesystem::exists(std::filesystem::path(opts.out) / name)) written.push_back(name);
  }
  RecordResults(opts.out, written);
  for (const std::string& w : warnings) PrintWarning(std::cerr, w);

  int holding = 0;
  for (const study::Claim& c : r.claims) holding += c.holds ? 1 : 0;
  std::cout << "reproduced " << r.runs << " runs in " << Fmt(r.wall_time_s, 3) << " s\n";
  for (const study::Claim& c : r.claims) {
    std::cout << "claim " << c.number << ": " << (c.holds ? "holds        " : "does not hold")
              << "  " << c.text << "\n";
  }
  std::cout << holding << " of " << r.claims.size() << " claims hold under these settings\n"
            << "report  " << report.string() << "\n";
  if (InterruptGuard::interrupted()) return InterruptGuard::exit_code();
  // A claim that does not hold is a finding, not a failure of the command.
  return kExitOk;
}

}  // namespace

void RegisterReproduce(CLI::App& app, CommandRunner* selected) {
  auto opts = std::make_shared<ReproduceCliOptions>();
  CLI::App* sub = app.add_subcommand(
      "reproduce",
      "Regenerate every experiment of the paper (Figs. 4-14) from configs/paper/, check its "
      "claims, and write CSVs, PNGs and REPORT.md");
  sub->add_option("--out,-o", opts->out, "output directory")
      ->type_name("DIR")
      ->capture_default_str();
  sub->add_flag("--force,-f", opts->force, "overwrite an earlier report in the output directory");
  sub->add_option("--configs", opts->run.configs_dir, "folder of the paper configs")
      ->type_name("DIR")
      ->capture_default_str();
  AddListOption(sub, "--periods", &opts->run.periods,
                "gait periods of Figs. 8-9 and 13-14 [s], comma separated");
  AddListOption(sub, "--reference", &opts->run.references,
                "dynamic experiments to run: line, circle (comma separated)", {"line", "circle"});
  sub->add_option("--set", opts->run.overrides,
                  "override a config key in every experiment, e.g. "
                  "--set controller.attitude.k1=[30,30,30]; repeatable")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
  sub->add_option("--jobs,-j", opts->run.jobs, "parallel runs (0: all cores)")
      ->type_name("N")
      ->check(JobsCount())
      ->capture_default_str();
  sub->footer(
      "Exit codes: 0 the report was written (whether or not each claim holds), 2 bad "
      "config/usage or an existing report without --force, 3 I/O error writing results, "
      "130/143 interrupted by SIGINT/SIGTERM (nothing written).");
  sub->callback([opts, selected] { *selected = [opts] { return RunReproduce(*opts); }; });
}

}  // namespace tiltopt::cli
