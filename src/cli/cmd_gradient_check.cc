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
#include "tiltopt/opt/derivative_check.h"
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

// The parameter values of the config at `--at` into *values; false after printing why.
bool ValuesFromConfig(const GradientCheckOptions& opts, const opt::ProblemSpec& spec,
                      Eigen::VectorXd* values) {
  Config config;
  io::ConfigError error;
  if (!io::LoadConfig(opts.at, {}, &config, &error)) {
    PrintError(std::cerr, "--at: " + error.ToString());
    return false;
  }
  for (Eigen::Index i = 0; i < values->size(); ++i) {
    const opt::ParameterSpec& p = spec.parameters[i];
    if (!io::ConfigParameterValue(config, p.paths.front(), &(*values)[i])) {
      PrintError(std::cerr, "--at " + opts.at + ": no value at '" + p.paths.front() + "'");
      return false;
    }
    if (p.log_scale && !((*values)[i] > 0)) {
      PrintError(std::cerr, "--at " + opts.at + ": parameter '" + p.name +
                                "' is log-scaled but its value is " + Fmt((*values)[i]));
      return false;
    }
  }
  return true;
}

// How the tables compare derivatives: per unit of the parameter (d/dp), undoing log
// scaling (the relative errors are the same either way).
struct Comparison {
  const opt::ProblemSpec& spec;
  const Eigen::VectorXd& values;  // the parameters
  const Eigen::VectorXd& x;       // the solver's point
  double tolerance;

  double PerUnit(int j) const { return spec.parameters[j].log_scale ? 1.0 / values[j] : 1.0; }
  // The resolution of a central difference of `value`, in d/dp: its step is
  // finite_difference_step * max(1, |x_j|).
  double Resolution(double value, int j) const {
    const double h = spec.finite_difference_step * std::max(1.0, std::abs(x[j]));
    return opt::kValueNoise * std::abs(value) / h * PerUnit(j);
  }
  // The relative error of each entry of an AD row against its FD row (d/dp), on the row's
  // scale; the largest, and where, into *worst / *worst_j.
  Eigen::VectorXd RowErrors(const Eigen::VectorXd& ad, const Eigen::VectorXd& fd, double value,
                            double* worst, int* worst_j) const {
    double scale = 0.0;
    for (int j = 0; j < ad.size(); ++j) {
      scale = std::max({scale, std::abs(ad[j] * PerUnit(j)), std::abs(fd[j] * PerUnit(j))});
    }
    Eigen::VectorXd rel(ad.size());
    *worst = 0.0;
    *worst_j = 0;
    for (int j = 0; j < ad.size(); ++j) {
      rel[j] =
          opt::RelativeError(ad[j] * PerUnit(j), fd[j] * PerUnit(j), scale, Resolution(value, j));
      if (rel[j] > *worst) {
        *worst = rel[j];
        *worst_j = j;
      }
    }
    return rel;
  }
};

// The objective gradient's table; returns its largest relative error.
double PrintObjectiveTable(const Comparison& c, const opt::Evaluation& ad,
                           const opt::Evaluation& fd) {
  double worst = 0.0;
  int worst_j = 0;
  const Eigen::VectorXd rel =
      c.RowErrors(ad.objective_gradient, fd.objective_gradient, ad.objective, &worst, &worst_j);
  std::printf("%-28s %14s %18s %18s %10s\n", "parameter", "value", "d objective/dp AD", "FD",
              "rel error");
  for (int j = 0; j < rel.size(); ++j) {
    std::printf("%-28s %14s %18s %18s %10s%s\n", c.spec.parameters[j].name.c_str(),
                Fmt(c.values[j], 8).c_str(),
                Fmt(ad.objective_gradient[j] * c.PerUnit(j), 10).c_str(),
                Fmt(fd.objective_gradient[j] * c.PerUnit(j), 10).c_str(), Fmt(rel[j], 3).c_str(),
                rel[j] < c.tolerance ? "" : "  FAIL");
  }
  return worst;
}

// The constraint Jacobian's table, a row per constraint; returns its largest relative error.
double PrintConstraintTable(const Comparison& c, const std::vector<std::string>& names,
                            const opt::Evaluation& ad, const opt::Evaluation& fd) {
  std::printf("\n%-28s %14s %10s %-22s %16s %16s\n", "constraint", "value", "max rel",
              "worst parameter", "its AD", "FD");
  double worst = 0.0;
  for (size_t i = 0; i < names.size(); ++i) {
    double row_worst = 0.0;
    int j = 0;
    c.RowErrors(ad.constraint_jacobian.row(i).transpose(),
                fd.constraint_jacobian.row(i).transpose(), ad.constraints[i], &row_worst, &j);
    worst = std::max(worst, row_worst);
    std::printf("%-28s %14s %10s %-22s %16s %16s%s\n", names[i].c_str(),
                Fmt(ad.constraints[i], 8).c_str(), Fmt(row_worst, 3).c_str(),
                row_worst > 0 ? c.spec.parameters[j].name.c_str() : "-",
                Fmt(ad.constraint_jacobian(i, j) * c.PerUnit(j), 6).c_str(),
                Fmt(fd.constraint_jacobian(i, j) * c.PerUnit(j), 6).c_str(),
                row_worst < c.tolerance ? "" : "  FAIL");
  }
  return worst;
}

// The scenarios that integrate with an adaptive pair, named for a note: their step sequence
// moves with the parameters, so a central difference carries jumps at the tolerance level
// and AD differentiates the steps taken (problems/README.md, "Fixed steps").
std::string AdaptiveScenarios(const opt::ProblemSpec& spec) {
  std::string names;
  for (const opt::ScenarioSpec& s : spec.scenarios) {
    if (s.config.sim.integrator == "rk4") continue;
    names += (names.empty() ? "'" : ", '") + s.name + "' (" + s.config.sim.integrator + ")";
  }
  return names;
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
  Eigen::VectorXd values = problem.ParameterValues(problem.initial_point());
  const bool at_initial = opts.at == "initial";
  if (!at_initial && !ValuesFromConfig(opts, loaded.spec, &values)) return kExitBadInput;
  const Eigen::VectorXd x = problem.SolverPoint(values);
  const opt::Evaluation ad = problem.Evaluate(x, true);
  const opt::Evaluation fd = problem.EvaluateFiniteDifference(x);
  std::printf("gradient check of %s at %s (AD vs central differences, step %s relative)\n",
              loaded.source.c_str(), at_initial ? "the initial point" : opts.at.c_str(),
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
  const std::vector<std::string> names = problem.constraint_names();
  const bool have_jacobians =
      ad.constraint_jacobian.rows() == static_cast<Eigen::Index>(names.size()) &&
      fd.constraint_jacobian.rows() == ad.constraint_jacobian.rows() &&
      ad.constraint_jacobian.cols() == n && fd.constraint_jacobian.cols() == n;
  if (!names.empty() && !have_jacobians) {
    PrintError(std::cerr, "the problem returned no constraint Jacobian");
    return kExitFailed;
  }

  const Comparison comparison{loaded.spec, values, x, opts.tolerance};
  double worst = PrintObjectiveTable(comparison, ad, fd);
  if (!names.empty()) worst = std::max(worst, PrintConstraintTable(comparison, names, ad, fd));
  const bool pass = worst < opts.tolerance;
  std::printf("\nmax relative error %s (tolerance %s): %s\n", Fmt(worst, 3).c_str(),
              Fmt(opts.tolerance, 3).c_str(), pass ? "PASS" : "FAIL");
  const std::string adaptive = AdaptiveScenarios(loaded.spec);
  if (!adaptive.empty()) {
    std::printf(
        "note: scenario %s integrates with adaptive steps, which move with the parameters: "
        "its central differences jump at the tolerance level and AD differentiates the steps "
        "taken, so the two need not agree; the shipped problems set sim.integrator: rk4 "
        "(problems/README.md, \"Fixed steps\")\n",
        adaptive.c_str());
  }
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
                  "largest accepted relative error max(0, |ad - fd| - r) / max(|fd|, 1e-8 * row "
                  "scale), r = 1e-14 |value| / h the central difference's rounding")
      ->check(PositiveFinite())
      ->capture_default_str();
  sub->footer(
      "Exit codes: 0 every relative error below the tolerance, 1 one is not (or the evaluation "
      "failed), 2 bad problem/usage.");
  sub->callback([opts, selected] { *selected = [opts] { return RunGradientCheck(*opts); }; });
}

}  // namespace tiltopt::cli
