#include "tiltopt/opt/verification.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace tiltopt::opt {
namespace {

std::vector<std::string> ObjectiveMetrics(const ProblemSpec& spec) {
  std::vector<std::string> out;
  for (const ObjectiveTerm& t : spec.objective) {
    if (std::find(out.begin(), out.end(), t.metric) == out.end()) out.push_back(t.metric);
  }
  return out;
}

using Runs = std::vector<std::vector<TiltrotorProblem::SampleRun>>;  // [scenario][sample]

// The column of `metric` in SampleRun::metric_values.
size_t MetricColumn(const std::string& metric) {
  const std::vector<std::string> all = ProblemMetricNames();
  return std::find(all.begin(), all.end(), metric) - all.begin();
}

// Sum over the scenarios of scenario weight * the metric in `column`, for sample i.
double WeightedMetric(const ProblemSpec& spec, const Runs& runs, int i, size_t column) {
  double v = 0.0;
  for (size_t s = 0; s < runs.size(); ++s) {
    v += spec.scenarios[s].weight * runs[s][i].metric_values[column];
  }
  return v;
}

// "ok", or the first failing scenario's status and name, for sample i.
std::string StatusOf(const ProblemSpec& spec, const Runs& runs, int i) {
  for (size_t s = 0; s < runs.size(); ++s) {
    if (runs[s][i].status != "ok") return runs[s][i].status + " (" + spec.scenarios[s].name + ")";
  }
  return "ok";
}

HeldOutPoint Summarize(const ProblemSpec& spec, const Runs& runs) {
  const std::vector<std::string> metrics = ObjectiveMetrics(spec);
  std::vector<size_t> columns;
  for (const std::string& m : metrics) columns.push_back(MetricColumn(m));
  const int samples = spec.uncertainty.samples;
  HeldOutPoint p;
  std::vector<std::vector<double>> values(metrics.size());
  for (int i = 1; i <= samples; ++i) {  // index 0 is the nominal plant: not held out
    bool ok = true;
    for (const auto& scenario_runs : runs) {
      const std::string& status = scenario_runs[i].status;
      if (status == "ok") continue;
      if (ok) {
        auto it = std::find_if(p.failures.begin(), p.failures.end(),
                               [&](const auto& f) { return f.first == status; });
        if (it == p.failures.end()) {
          p.failures.emplace_back(status, 1);
        } else {
          ++it->second;
        }
      }
      ok = false;
    }
    if (!ok) continue;
    ++p.ok;
    for (size_t m = 0; m < metrics.size(); ++m) {
      values[m].push_back(WeightedMetric(spec, runs, i, columns[m]));
    }
  }
  p.ok_fraction = samples > 0 ? static_cast<double>(p.ok) / samples : 0.0;
  for (size_t m = 0; m < metrics.size(); ++m) {
    HeldOutMetric h;
    h.metric = metrics[m];
    std::vector<double>& v = values[m];
    std::sort(v.begin(), v.end());
    if (v.empty()) {
      h.mean = h.p95 = h.max = std::numeric_limits<double>::quiet_NaN();
    } else {
      double sum = 0.0;
      for (double x : v) sum += x;
      h.mean = sum / static_cast<double>(v.size());
      h.p95 = Percentile(v, 0.95);
      h.max = v.back();
    }
    p.metrics.push_back(h);
  }
  return p;
}

// The nominal flights (sample 0) of one point as posed and refined.
IntegrationPoint CompareIntegration(const ProblemSpec& spec, const Runs& as_posed,
                                    const Runs& refined) {
  IntegrationPoint p;
  p.status_as_posed = StatusOf(spec, as_posed, 0);
  p.status_refined = StatusOf(spec, refined, 0);
  for (const std::string& metric : ObjectiveMetrics(spec)) {
    IntegrationMetric m;
    m.metric = metric;
    const size_t column = MetricColumn(metric);
    m.as_posed = WeightedMetric(spec, as_posed, 0, column);
    m.refined = WeightedMetric(spec, refined, 0, column);
    if (p.status_as_posed == "ok" && p.status_refined == "ok" && m.as_posed != 0.0) {
      p.worst_relative_difference =
          std::max(p.worst_relative_difference, std::abs(m.refined / m.as_posed - 1.0));
    }
    p.metrics.push_back(m);
  }
  return p;
}

// The problem's scenarios on the nominal plant alone, under the reference integrator.
TiltrotorProblem RefinedNominal(const ProblemSpec& posed, const IntegrationCheck& check, int jobs) {
  ProblemSpec spec = posed;
  spec.uncertainty.samples = 0;
  spec.constraints.run_ok = false;
  for (ScenarioSpec& s : spec.scenarios) {
    s.config.sim.integrator = check.integrator;
    s.config.sim.rtol = check.rtol;
    s.config.sim.atol = check.atol;
    s.config.sim.max_step = check.max_step;
  }
  TiltrotorProblem refined(spec);
  refined.set_jobs(jobs);
  return refined;
}

std::string Count(int n, int of) { return std::to_string(n) + " of " + std::to_string(of); }

std::string Percent(double fraction) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3g %%", 100.0 * fraction);
  return text;
}

// The reasons for Verification::warning, joined by "; " (empty: none).
std::string Warning(const Verification& v) {
  std::vector<std::string> reasons;
  if (v.best.ok_fraction < v.initial.ok_fraction) {
    reasons.push_back("the best point ends ok on fewer held-out plants (" +
                      Count(v.best.ok, v.samples) + ") than the initial point (" +
                      Count(v.initial.ok, v.samples) +
                      "): it is less robust than the design it replaces");
  }
  const IntegrationPoint& b = v.integration.best;
  const std::string under = " under " + v.integration.integrator +
                            ": the problem's integration error is part of its result (refine "
                            "sim.step, or use sim.integrator dopri5)";
  if (b.status_as_posed == "ok" && b.status_refined != "ok") {
    reasons.push_back("the best point's nominal flight ends " + b.status_refined + under);
  } else if (b.worst_relative_difference > kIntegrationWarnRelative) {
    reasons.push_back("the best point's objective metrics move by " +
                      Percent(b.worst_relative_difference) + under);
  }
  std::string out;
  for (const std::string& r : reasons) out += (out.empty() ? "" : "; ") + r;
  return out;
}

}  // namespace

double Percentile(const std::vector<double>& sorted, double q) {
  const double pos = q * static_cast<double>(sorted.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(pos));
  if (i + 1 >= sorted.size()) return sorted.back();
  return sorted[i] + (pos - static_cast<double>(i)) * (sorted[i + 1] - sorted[i]);
}

Verification VerifyOnHeldOutPlants(const TiltrotorProblem& problem, const UncertaintySpec& verify,
                                   const Eigen::VectorXd& x_initial, const Eigen::VectorXd& x_best,
                                   int jobs) {
  Verification v;
  v.samples = verify.samples;
  v.seed = verify.seed;
  v.distributions = verify.distributions;
  if (verify.samples <= 0) return v;
  ProblemSpec spec = problem.spec();
  spec.uncertainty = verify;
  spec.constraints.run_ok = false;  // the smooth health rows are not needed, only statuses
  TiltrotorProblem held_out(spec);
  held_out.set_jobs(jobs);
  held_out.set_stop(problem.stop());
  const Runs initial_runs = held_out.SampleRunsAt(x_initial);
  const Runs best_runs = held_out.SampleRunsAt(x_best);
  v.initial = Summarize(spec, initial_runs);
  v.best = Summarize(spec, best_runs);

  TiltrotorProblem refined = RefinedNominal(spec, v.integration, jobs);
  refined.set_stop(problem.stop());
  v.integration.initial = CompareIntegration(spec, initial_runs, refined.SampleRunsAt(x_initial));
  v.integration.best = CompareIntegration(spec, best_runs, refined.SampleRunsAt(x_best));
  v.warning = Warning(v);
  return v;
}

Verification VerifyAfterSolve(const TiltrotorProblem& problem, const UncertaintySpec& verify,
                              const Eigen::VectorXd& x, int jobs, SolverSummary* summary,
                              bool* interrupted, const std::function<void()>& flying) {
  const auto stopped = [&] {
    return problem.stop() != nullptr && problem.stop()->load(std::memory_order_relaxed);
  };
  const bool solver_interrupted = summary->status == TerminationStatus::kInterrupted;
  Verification v;
  if (!solver_interrupted && !stopped() && x.size() > 0 && verify.samples > 0) {
    if (flying) flying();
    v = VerifyOnHeldOutPlants(problem, verify, problem.initial_point(), x, jobs);
  }
  *interrupted = solver_interrupted || stopped();
  if (!*interrupted) return v;
  if (!solver_interrupted) {  // a stop the solver did not see (after or in its last evaluation)
    summary->status = TerminationStatus::kInterrupted;
    summary->message += "; interrupted after the solve (no held-out flights)";
  }
  return Verification();  // cut short, or not made: nothing to report
}

}  // namespace tiltopt::opt
