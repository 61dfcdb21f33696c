#include "tiltopt/opt/verification.h"

#include <algorithm>
#include <cmath>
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

HeldOutPoint Summarize(const TiltrotorProblem& held_out, const Eigen::VectorXd& x) {
  const ProblemSpec& spec = held_out.spec();
  const std::vector<std::vector<TiltrotorProblem::SampleRun>> runs = held_out.SampleRunsAt(x);
  const std::vector<std::string> all = ProblemMetricNames();
  const std::vector<std::string> metrics = ObjectiveMetrics(spec);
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
      const size_t column = std::find(all.begin(), all.end(), metrics[m]) - all.begin();
      double v = 0.0;
      for (size_t s = 0; s < runs.size(); ++s) {
        v += spec.scenarios[s].weight * runs[s][i].metric_values[column];
      }
      values[m].push_back(v);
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
  v.initial = Summarize(held_out, x_initial);
  v.best = Summarize(held_out, x_best);
  if (v.best.ok_fraction < v.initial.ok_fraction) {
    v.warning = "the best point ends ok on fewer held-out plants (" + std::to_string(v.best.ok) +
                " of " + std::to_string(v.samples) + ") than the initial point (" +
                std::to_string(v.initial.ok) + " of " + std::to_string(v.samples) +
                "): it is less robust than the design it replaces";
  }
  return v;
}

}  // namespace tiltopt::opt
