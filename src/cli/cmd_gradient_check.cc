// `tiltopt gradient-check [PROBLEM] [--set KEY=VALUE]... [--at initial|FILE.yaml]
// [--tolerance T]`: compares the problem's automatic-differentiation gradients with central
// differences at one point, per parameter for the objective and per constraint row.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "common.h"
#include "tiltopt/io/config_io.h"
#include "tiltopt/io/problem_io.h"
#include "tiltopt/opt/tiltrotor_problem.h"
#include "tiltopt/solvers/solvers.h"

namespace tiltopt::cli {
namespace {

struct GradientCheckOptions {
  std::string problem;
  std::vector<std::string> overrides;
  std::string at = "initial";
  double tolerance = 1e-4;
};

// The relative rounding noise of a value computed by one simulation, ~100 ulps (seen: the
// decoupling rows of the setpoint and circle flights, whose derivatives with respect to the
// position gains are ~1e-9, differ from their central differences by ~1 ulp of the value
// over h): a central difference over 2h cannot resolve derivatives closer than
// kValueNoise |value| / h.
constexpr double kValueNoise = 1e-14;

// The part of |ad - fd| beyond `resolution` (what the central difference resolves, above),
// over max(|fd|, 1e-8 * scale), scale the largest derivative magnitude of the row: relative
// where the derivative is sizeable, and a derivative that is zero up to rounding (next to
// others 1e8 times larger, or below the differences' resolution) is not blown up into a huge
// relative error.
double RelativeError(double ad, double fd, double scale, double resolution) {
  if (!std::isfinite(ad) || !std::isfinite(fd)) return opt::kInfinity;
  const double excess = std::max(0.0, std::abs(ad - fd) - resolution);
  const double denominator = std::max(std::abs(fd), 1e-8 * scale);
  if (denominator == 0.0) return excess == 0.0 ? 0.0 : opt::kInfinity;
  return excess / denominator;
}

int RunGradientCheck(const GradientCheckOptions& opts) {
  io::OptimizationProblem loaded;
  io::ConfigError error;
  if (!io::LoadProblem(opts.problem, opts.overrides, solvers::SolverCatalog(), &loaded, &error)) {
    PrintError(std::cerr, error.ToString());
    return kExitBadInput;
  }
  const opt::TiltrotorProblem problem(loaded.spec);
  const int n = problem.num_variables();
  Eigen::VectorXd values(n);
  std::string where = "the initial point";
  if (opts.at == "initial") {
    values = problem.ParameterValues(problem.initial_point());
  } else {
    Config config;
    if (!io::LoadConfig(opts.at, {}, &config, &error)) {
      PrintError(std::cerr, "--at: " + error.ToString());
      return kExitBadInput;
    }
    for (int i = 0; i < n; ++i) {
      const opt::ParameterSpec& p = loaded.spec.parameters[i];
      if (!io::ConfigParameterValue(config, p.paths.front(), &values[i])) {
        PrintError(std::cerr, "--at " + opts.at + ": no value at '" + p.paths.front() + "'");
        return kExitBadInput;
      }
      if (p.log_scale && !(values[i] > 0)) {
        PrintError(std::cerr, "--at " + opts.at + ": parameter '" + p.name +
                                  "' is log-scaled but its value is " + Fmt(values[i]));
        return kExitBadInput;
      }
    }
    where = opts.at;
  }
  const Eigen::VectorXd x = problem.SolverPoint(values);
  const opt::Evaluation ad = problem.Evaluate(x, true);
  const opt::Evaluation fd = problem.EvaluateFiniteDifference(x);
  std::printf("gradient check of %s at %s (AD vs central differences, step %s relative)\n",
              loaded.source.c_str(), where.c_str(),
              Fmt(loaded.spec.finite_difference_step, 3).c_str());
  std::printf("objective %s, status %s\n\n", Fmt(ad.objective, 10).c_str(), ad.status.c_str());
  if (!ad.ok || !fd.ok) {
    PrintError(std::cerr,
               "the evaluation failed (" + ad.status + "): no gradient to check at this point");
    return kExitFailed;
  }
  if (ad.objective_gradient.size() != n || fd.objective_gradient.size() != n) {
    PrintError(std::cerr, "the problem returned no gradient");
    return kExitFailed;
  }

  // Derivatives are shown per unit of the parameter (d/dp), undoing log scaling; the
  // relative errors are the same either way.
  const auto per_unit = [&](int j) {
    return loaded.spec.parameters[j].log_scale ? 1.0 / values[j] : 1.0;
  };
  // The resolution of a central difference of a value, in d/dp (per unit of the parameter,
  // as shown): its step is finite_difference_step * max(1, |x_j|).
  const auto resolution = [&](double value, int j) {
    const double h = loaded.spec.finite_difference_step * std::max(1.0, std::abs(x[j]));
    return kValueNoise * std::abs(value) / h * per_unit(j);
  };
  double worst = 0.0;
  double scale = 0.0;
  for (int j = 0; j < n; ++j) {
    scale = std::max({scale, std::abs(ad.objective_gradient[j] * per_unit(j)),
                      std::abs(fd.objective_gradient[j] * per_unit(j))});
  }
  std::printf("%-28s %14s %18s %18s %10s\n", "parameter", "value", "d objective/dp AD", "FD",
              "rel error");
  for (int j = 0; j < n; ++j) {
    const double a = ad.objective_gradient[j] * per_unit(j);
    const double f = fd.objective_gradient[j] * per_unit(j);
    const double rel = RelativeError(a, f, scale, resolution(ad.objective, j));
    worst = std::max(worst, rel);
    std::printf("%-28s %14s %18s %18s %10s%s\n", loaded.spec.parameters[j].name.c_str(),
                Fmt(values[j], 8).c_str(), Fmt(a, 10).c_str(), Fmt(f, 10).c_str(),
                Fmt(rel, 3).c_str(), rel < opts.tolerance ? "" : "  FAIL");
  }

  const std::vector<std::string> names = problem.constraint_names();
  const bool have_jacobians =
      ad.constraint_jacobian.rows() == static_cast<Eigen::Index>(names.size()) &&
      fd.constraint_jacobian.rows() == ad.constraint_jacobian.rows() &&
      ad.constraint_jacobian.cols() == n && fd.constraint_jacobian.cols() == n;
  if (!names.empty() && !have_jacobians) {
    PrintError(std::cerr, "the problem returned no constraint Jacobian");
    return kExitFailed;
  }
  if (!names.empty()) {
    std::printf("\n%-28s %14s %10s %-22s %16s %16s\n", "constraint", "value", "max rel",
                "worst parameter", "its AD", "FD");
    for (size_t i = 0; i < names.size(); ++i) {
      double row_scale = 0.0, row_worst = 0.0;
      int worst_j = 0;
      for (int j = 0; j < n; ++j) {
        row_scale = std::max({row_scale, std::abs(ad.constraint_jacobian(i, j) * per_unit(j)),
                              std::abs(fd.constraint_jacobian(i, j) * per_unit(j))});
      }
      for (int j = 0; j < n; ++j) {
        const double rel = RelativeError(ad.constraint_jacobian(i, j) * per_unit(j),
                                         fd.constraint_jacobian(i, j) * per_unit(j), row_scale,
                                         resolution(ad.constraints[i], j));
        if (rel > row_worst) {
          row_worst = rel;
          worst_j = j;
        }
      }
      worst = std::max(worst, row_worst);
      std::printf("%-28s %14s %10s %-22s %16s %16s%s\n", names[i].c_str(),
                  Fmt(ad.constraints[i], 8).c_str(), Fmt(row_worst, 3).c_str(),
                  row_worst > 0 ? loaded.spec.parameters[worst_j].name.c_str() : "-",
                  Fmt(ad.constraint_jacobian(i, worst_j) * per_unit(worst_j), 6).c_str(),
                  Fmt(fd.constraint_jacobian(i, worst_j) * per_unit(worst_j), 6).c_str(),
                  row_worst < opts.tolerance ? "" : "  FAIL");
    }
  }
  const bool pass = worst < opts.tolerance;
  std::printf("\nmax relative error %s (tolerance %s): %s\n", Fmt(worst, 3).c_str(),
              Fmt(opts.tolerance, 3).c_str(), pass ? "PASS" : "FAIL");
  return pass ? kExitOk : kExitFailed;
}

}  // namespace

void RegisterGradientCheck(CLI::App& app, CommandRunner* selected) {
  auto opts = std::make_shared<GradientCheckOptions>();
  CLI::App* sub = app.add_subcommand(
      "gradient-check",
      "Compare the automatic-differentiation gradients of a problem with central differences "
      "at one point");
  sub->add_option("problem", opts->problem,
                  "problem YAML file (default: the built-in problems/default.yaml)")
      ->type_name("PROBLEM");
  sub->add_option("--set", opts->overrides, "override one problem key by dot path; repeatable")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
  sub->add_option("--at", opts->at,
                  "the point: 'initial' (the problem's initial values) or a config YAML file "
                  "whose values at the parameter paths give it (e.g. an optimize best.yaml)")
      ->type_name("initial|FILE")
      ->capture_default_str();
  sub->add_option("--tolerance", opts->tolerance,
                  "largest accepted relative error |ad - fd| / max(|fd|, 1e-8 * row scale)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->footer(
      "Exit codes: 0 every relative error below the tolerance, 1 one is not (or the evaluation "
      "failed), 2 bad problem/usage.");
  sub->callback([opts, selected] { *selected = [opts] { return RunGradientCheck(*opts); }; });
}

}  // namespace tiltopt::cli
