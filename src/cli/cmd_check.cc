// `tiltopt check [CONFIG] [--set KEY=VALUE]... [--json]`: the paper's invertibility
// condition (20) over the gait's tilt range and Routh-Hurwitz (35)-(40) per axis.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "commands.h"
#include "common.h"
#include "tiltopt/core/conditions.h"
#include "tiltopt/io/results.h"

namespace tiltopt::cli {
namespace {

struct CheckOptions {
  ConfigOptions config;
  bool json = false;
};

const char* Verdict(bool holds) { return holds ? "PASS" : "FAIL"; }

void PrintTable(const CheckReport& r, bool plant_differs) {
  const InvertibilityReport& inv = r.invertibility;
  std::printf("judged on the controller's model (vehicle.*)%s\n\n",
              plant_differs ? "; the plant: block (the simulated vehicle, servos, rotor limits) "
                              "differs from it and is not judged here"
                            : "");
  const Eigen::Vector4d& a = inv.alpha_at_min;
  // Explicit fixed angles and the periodic gait have no rho.
  const std::string rho = std::isnan(inv.rho_at_min) ? "" : "rho " + Fmt(inv.rho_at_min, 4) + ", ";
  const std::string where = rho + "alpha (" + Fmt(a[0], 4) + ", " + Fmt(a[1], 4) + ", " +
                            Fmt(a[2], 4) + ", " + Fmt(a[3], 4) + ")";
  std::printf("condition (20): invertibility of the decoupling matrix over the gait\n");
  std::printf("  %-12s %-44s %-10s %s\n", "normalized", "where", "margin", "holds");
  std::printf("  %-12s %-44s %-10s %s\n", Fmt(inv.min_normalized, 6).c_str(), where.c_str(),
              Fmt(inv.margin, 4).c_str(), Verdict(inv.holds));
  if (inv.sign_change) {
    std::printf("  the value changes sign over the gait: it passes through zero\n");
  }
  std::printf(
      "  normalized: |det| of the decoupling matrix over its untilted value (the run's\n"
      "  decoupling margin at hover), against sim.min_decoupling_margin; the paper's (20)\n"
      "  value there %s (4 untilted); %d tilt sample%s over the gait\n",
      Fmt(inv.value_at_min, 6).c_str(), inv.samples, inv.samples == 1 ? "" : "s");
  std::printf("  gait tilt rate: sup |alpha_i'| = %s rad/s%s\n\n", Fmt(r.max_tilt_rate, 6).c_str(),
              std::isfinite(r.max_tilt_rate) ? "" : " (the schedule jumps)");

  std::printf("Routh-Hurwitz, closed-loop characteristic polynomial per axis\n");
  for (const AxisStability& axis : r.axes) {
    std::printf("%-9s %s   [%s]\n", axis.axis.c_str(),
                io::FormatPolynomial(axis.coefficients).c_str(), Verdict(axis.holds));
    std::printf("          poles: %s\n", io::FormatPoles(axis.poles).c_str());
    for (const RouthInequality& q : axis.inequalities) {
      std::printf("          %-28s %14s  %s\n", q.name.c_str(), Fmt(q.value, 6).c_str(),
                  Verdict(q.holds));
    }
  }
  std::printf("\n");
  const std::vector<std::string> failed = io::FailedConditions(r);
  if (r.all_hold && failed.empty()) {
    std::printf("all conditions hold\n");
    return;
  }
  std::string line;
  for (const std::string& f : failed) line += (line.empty() ? "" : ", ") + f;
  std::printf("FAILED: %s\n", line.c_str());
}

int RunCheck(const CheckOptions& opts) {
  Config config;
  if (!LoadConfigOrReport(opts.config, &config, std::cerr)) return kExitBadInput;
  const CheckReport report = CheckConditions(config);
  if (opts.json) {
    std::cout << io::CheckReportToJson(report, !config.plant.IsIdeal());
  } else {
    PrintTable(report, !config.plant.IsIdeal());
  }
  std::cout.flush();
  return report.all_hold ? kExitOk : kExitFailed;
}

}  // namespace

void RegisterCheck(CLI::App& app, CommandRunner* selected) {
  auto opts = std::make_shared<CheckOptions>();
  CLI::App* sub =
      app.add_subcommand("check",
                         "Check the invertibility condition (20) and the Routh-Hurwitz conditions "
                         "(35)-(40) for a config");
  AddConfigOptions(sub, &opts->config);
  sub->add_flag("--json", opts->json, "print the report as one JSON object instead of a table");
  sub->footer("Exit codes: 0 all conditions hold, 1 a condition fails, 2 bad config/usage.");
  sub->callback([opts, selected] { *selected = [opts] { return RunCheck(*opts); }; });
}

}  // namespace tiltopt::cli
