#include "tiltopt/io/optimize_results.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "tiltopt/io/config_io.h"
#include "tiltopt/io/results.h"

namespace tiltopt::io {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;  // keys in the order written

// JSON has no NaN or infinity: those are null.
Json Num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

std::string Number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string ObjectiveText(const opt::ProblemSpec& spec) {
  std::string text;
  for (const opt::ObjectiveTerm& t : spec.objective) {
    text += (text.empty() ? "" : " + ") + Number(t.weight) + " " + t.metric;
  }
  if (spec.scenarios.size() > 1) text = "sum over scenarios of weight * (" + text + ")";
  return text;
}

std::string Header(const OptimizationProblem& loaded, const opt::MultiStartResult& result,
                   const std::string& scenario, const std::string& file) {
  const opt::SolverSummary& s = result.summary;
  std::ostringstream h;
  h << "written by tiltopt " << TiltoptVersion() << " optimize: the best point found\n"
    << "problem: " << loaded.source << " (scenario " << scenario << ")\n"
    << "objective: " << ObjectiveText(loaded.spec) << " = " << Number(s.best_objective)
    << " (initial " << Number(s.initial_objective) << ")\n"
    << "status: " << opt::TerminationStatusName(s.status) << ", "
    << (s.feasible ? "feasible" : "infeasible") << "; solver " << s.solver << " " << s.algorithm
    << ", " << s.evaluations << " evaluations\n"
    << "rerun with: tiltopt simulate " << file;
  return h.str();
}

// convergence.png: per start, the best feasible objective so far against the evaluation
// number within that start.
PlotStatus WriteConvergencePlot(const std::string& dir, const opt::TiltrotorProblem& problem,
                                const opt::MultiStartResult& result, double tol,
                                std::string* note) {
  const std::string png = (fs::path(dir) / kConvergencePlotFile).string();
  const Eigen::VectorXd lower = problem.constraint_lower_bounds();
  const Eigen::VectorXd upper = problem.constraint_upper_bounds();
  std::ostringstream data;
  std::vector<int> blocks;  // start of each drawn block
  bool positive = true;
  const int starts = static_cast<int>(result.starts.size());
  for (int k = 0; k < starts; ++k) {
    std::ostringstream rows;
    double best = opt::kInfinity;
    int n = 0, drawn = 0;
    for (const opt::EvaluationRecord& r : result.history) {
      if (r.start != k) continue;
      ++n;
      const bool feasible = r.ok && opt::ConstraintViolation(r.constraints, lower, upper) <= tol;
      if (feasible && std::isfinite(r.objective) && r.objective < best) best = r.objective;
      if (!std::isfinite(best)) continue;
      positive = positive && best > 0;
      rows << n << " " << Number(best) << "\n";
      ++drawn;
    }
    if (drawn == 0) continue;
    if (!blocks.empty()) data << "\n\n";
    data << rows.str();
    blocks.push_back(k);
  }
  if (blocks.empty()) {
    *note = "no feasible evaluation; " + png + " not written";
    return PlotStatus::kFailed;
  }
  const std::string data_path = TempPathFor((fs::path(dir) / "convergence.dat").string());
  std::string error;
  if (!WriteFileAtomic(data_path, data.str(), &error)) {
    *note = "cannot write the plot data: " + error;
    return PlotStatus::kFailed;
  }
  std::ostringstream gp;
  gp << "set title "
     << GnuplotQuote("best feasible objective so far (" + ObjectiveText(problem.spec()) + ")")
     << "\nset grid\nset xlabel 'evaluation (within its start)'\nset ylabel 'objective'\n"
     << "set key below\n";
  if (positive) gp << "set logscale y\n";
  gp << "plot ";
  for (size_t b = 0; b < blocks.size(); ++b) {
    gp << (b > 0 ? ", \\\n     " : "") << GnuplotQuote(data_path) << " index " << b
       << " using 1:2 with steps lw 1.5 title "
       << GnuplotQuote("start " + std::to_string(blocks[b]) +
                       (blocks[b] == result.best_start ? " (best)" : ""));
  }
  gp << "\n";
  const PlotStatus status = RenderGnuplot(png, gp.str(), 1000, 600, note);
  std::remove(data_path.c_str());
  return status;
}

}  // namespace

std::string BestScenarioFile(const std::string& scenario) { return "best_" + scenario + ".yaml"; }

std::vector<std::string> OptimizeResultFiles(const opt::ProblemSpec& spec) {
  std::vector<std::string> files = {kBestConfigFile, kHistoryFile, kOptimizeSummaryFile,
                                    kConvergencePlotFile};
  if (spec.scenarios.size() > 1) {
    for (const opt::ScenarioSpec& s : spec.scenarios) files.push_back(BestScenarioFile(s.name));
  }
  return files;
}

Eigen::VectorXd ReportedPoint(const opt::MultiStartResult& result) {
  if (result.summary.best_x.size() > 0) return result.summary.best_x;
  return result.start_points.empty() ? Eigen::VectorXd() : result.start_points.front();
}

std::string HistoryCsv(const opt::TiltrotorProblem& problem, const opt::MultiStartResult& result) {
  std::string out = "evaluation,start";
  for (const std::string& n : problem.variable_names()) out += "," + CsvField(n);
  out += ",objective";
  for (const std::string& n : problem.constraint_names()) out += "," + CsvField(n);
  out += ",ok,status\n";
  long evaluation = 0;
  for (const opt::EvaluationRecord& r : result.history) {
    out += std::to_string(++evaluation) + "," + std::to_string(r.start);
    const Eigen::VectorXd values = problem.ParameterValues(r.x);
    for (Eigen::Index i = 0; i < values.size(); ++i) out += "," + Number(values[i]);
    out += "," + Number(r.objective);
    for (Eigen::Index i = 0; i < r.constraints.size(); ++i) out += "," + Number(r.constraints[i]);
    out += std::string(",") + (r.ok ? "true" : "false") + "," + CsvField(r.status) + "\n";
  }
  return out;
}

namespace {

Json UncertaintyJson(const opt::UncertaintySpec& u, bool with_aggregate) {
  Json j;
  j["samples"] = u.samples;
  j["seed"] = u.seed;
  if (with_aggregate) j["aggregate"] = u.aggregate.text;
  Json d = Json::object();
  for (const opt::Distribution& dist : u.distributions) d[dist.key] = dist.spec;
  j["distributions"] = d;
  return j;
}

Json HeldOutJson(const opt::HeldOutPoint& p) {
  Json j;
  j["ok"] = p.ok;
  j["ok_fraction"] = Num(p.ok_fraction);
  for (const opt::HeldOutMetric& m : p.metrics) {
    j[m.metric] = {{"mean", Num(m.mean)}, {"p95", Num(m.p95)}, {"max", Num(m.max)}};
  }
  Json failures = Json::object();
  for (const auto& [status, count] : p.failures) failures[status] = count;
  j["failures"] = failures;
  return j;
}

Json IntegrationJson(const opt::IntegrationPoint& p) {
  Json j;
  j["status_as_posed"] = p.status_as_posed;
  j["status"] = p.status_refined;
  for (const opt::IntegrationMetric& m : p.metrics) {
    j[m.metric] = {{"as_posed", Num(m.as_posed)}, {"refined", Num(m.refined)}};
  }
  j["worst_relative_difference"] = Num(p.worst_relative_difference);
  return j;
}

Json VerificationJson(const opt::Verification& v) {
  opt::UncertaintySpec u;
  u.samples = v.samples;
  u.seed = v.seed;
  u.distributions = v.distributions;
  Json j = UncertaintyJson(u, false);
  if (v.samples > 0) {
    j["initial"] = HeldOutJson(v.initial);
    j["best"] = HeldOutJson(v.best);
    const opt::IntegrationCheck& c = v.integration;
    j["integration"] = {{"integrator", c.integrator},
                        {"rtol", Num(c.rtol)},
                        {"atol", Num(c.atol)},
                        {"initial", IntegrationJson(c.initial)},
                        {"best", IntegrationJson(c.best)}};
  }
  j["warning"] = v.warning.empty() ? Json(nullptr) : Json(v.warning);
  return j;
}

}  // namespace

std::string OptimizeSummaryJson(const OptimizationProblem& loaded,
                                const opt::TiltrotorProblem& problem,
                                const opt::MultiStartResult& result,
                                const std::vector<RunSummary>& at_best,
                                const opt::Verification* verification) {
  const opt::SolverSummary& s = result.summary;
  Json j;
  j["problem"] = loaded.source;
  j["solver"] = s.solver;
  j["algorithm"] = s.algorithm;
  j["status"] = opt::TerminationStatusName(s.status);
  j["message"] = s.message;
  j["evaluations"] = s.evaluations;
  j["gradient_evaluations"] = s.gradient_evaluations;
  j["iterations"] = s.iterations;
  j["wall_time_s"] = Num(s.wall_time_s);
  j["starts"] = static_cast<int>(result.starts.size());
  j["best_start"] = result.best_start;
  j["seed"] = loaded.solver.seed;
  j["initial_objective"] = Num(s.initial_objective);
  j["best_objective"] = Num(s.best_objective);
  j["feasible"] = s.feasible;
  j["best_violation"] = Num(s.best_violation);
  const Eigen::VectorXd x = ReportedPoint(result);
  const std::vector<std::string> names = problem.variable_names();
  Json parameters = Json::object();
  if (x.size() == static_cast<Eigen::Index>(names.size())) {
    const Eigen::VectorXd values = problem.ParameterValues(x);
    for (size_t i = 0; i < names.size(); ++i) parameters[names[i]] = Num(values[i]);
  }
  j["parameters"] = parameters;
  Json initial = Json::object();
  for (const opt::ParameterSpec& p : problem.spec().parameters) initial[p.name] = Num(p.initial);
  j["initial_parameters"] = initial;
  const std::vector<std::string> cnames = problem.constraint_names();
  const Eigen::VectorXd lower = problem.constraint_lower_bounds();
  const Eigen::VectorXd upper = problem.constraint_upper_bounds();
  Json constraints = Json::object(), bounds = Json::object();
  for (size_t i = 0; i < cnames.size(); ++i) {
    const bool have = static_cast<Eigen::Index>(i) < s.best_constraints.size();
    constraints[cnames[i]] = have ? Num(s.best_constraints[i]) : Json(nullptr);
    bounds[cnames[i]] = Json::array({Num(lower[i]), Num(upper[i])});
  }
  j["constraints"] = constraints;
  j["constraint_bounds"] = bounds;
  Json scenarios = Json::object();
  for (size_t i = 0; i < at_best.size() && i < problem.spec().scenarios.size(); ++i) {
    const RunSummary& r = at_best[i];
    // An interrupted run's report flight stopped where the signal found it (often at t = 0):
    // its metrics say nothing of the design (`tiltopt simulate best.yaml` gives them).
    const bool flown = r.status != RunStatus::kInterrupted;
    const auto metric = [&](double v) { return flown ? Num(v) : Json(nullptr); };
    Json m;
    m["status"] = RunStatusName(r.status);
    m["t_end"] = Num(r.t_end);
    m["sup_error"] = metric(r.sup_error);
    m["soft_sup_error"] = metric(r.soft_sup_error);
    m["ise"] = metric(r.ise);
    m["iae"] = metric(r.iae);
    m["effort"] = metric(r.effort);
    m["final_error"] = metric(r.final_error.norm());
    m["min_decoupling_margin"] = metric(r.min_decoupling_margin);
    m["max_rotor_speed"] = metric(r.max_rotor_speed);
    m["max_tilt_rate"] = metric(r.max_tilt_rate);
    m["rotor_saturation_time"] = metric(r.rotor_saturation_time);
    m["max_rotor_acceleration"] = metric(r.max_rotor_acceleration);
    scenarios[problem.spec().scenarios[i].name] = m;
  }
  j["scenarios"] = scenarios;
  Json starts = Json::array();
  for (size_t k = 0; k < result.starts.size(); ++k) {
    const opt::SolverSummary& one = result.starts[k];
    starts.push_back({{"status", opt::TerminationStatusName(one.status)},
                      {"message", one.message},
                      {"evaluations", one.evaluations},
                      {"initial_objective", Num(one.initial_objective)},
                      {"best_objective", Num(one.best_objective)},
                      {"feasible", one.feasible}});
  }
  j["per_start"] = starts;
  j["uncertainty"] = UncertaintyJson(problem.spec().uncertainty, true);
  if (verification != nullptr) j["verification"] = VerificationJson(*verification);
  j["tiltopt_version"] = TiltoptVersion();
  return j.dump(2, ' ', false, Json::error_handler_t::replace) + "\n";
}

bool WriteOptimizeResults(const std::string& dir, const OptimizationProblem& loaded,
                          const opt::TiltrotorProblem& problem, const opt::MultiStartResult& result,
                          const std::vector<RunSummary>& at_best, std::vector<std::string>* written,
                          std::string* plot_note, std::string* error,
                          const opt::Verification* verification) {
  const fs::path d(dir);
  const Eigen::VectorXd x = ReportedPoint(result);
  const std::vector<Config> configs = x.size() > 0 ? problem.ConfigsAt(x) : std::vector<Config>();
  const std::vector<opt::ScenarioSpec>& scenarios = problem.spec().scenarios;
  bool ok = true;
  std::string first_error;
  const auto record = [&](bool done, const std::string& name, const std::string& why) {
    if (done) {
      written->push_back(name);
    } else if (ok) {
      ok = false;
      first_error = why;
    }
  };
  std::string why;
  if (!configs.empty()) {
    record(WriteConfigYamlFile((d / kBestConfigFile).string(), configs[0],
                               Header(loaded, result, scenarios[0].name, kBestConfigFile), &why),
           kBestConfigFile, why);
    if (scenarios.size() > 1) {
      for (size_t i = 0; i < scenarios.size() && i < configs.size(); ++i) {
        const std::string name = BestScenarioFile(scenarios[i].name);
        record(WriteConfigYamlFile((d / name).string(), configs[i],
                                   Header(loaded, result, scenarios[i].name, name), &why),
               name, why);
      }
    }
  }
  record(WriteFileAtomic((d / kHistoryFile).string(), HistoryCsv(problem, result), &why),
         kHistoryFile, why);
  record(WriteFileAtomic((d / kOptimizeSummaryFile).string(),
                         OptimizeSummaryJson(loaded, problem, result, at_best, verification), &why),
         kOptimizeSummaryFile, why);
  std::string note;
  if (WriteConvergencePlot(dir, problem, result, loaded.solver.constraint_tol, &note) ==
      PlotStatus::kWritten) {
    written->push_back(kConvergencePlotFile);
  } else {
    *plot_note = note;
  }
  if (!ok) *error = first_error;
  return ok;
}

}  // namespace tiltopt::io
