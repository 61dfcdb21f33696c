// The analyses of `tiltopt sensitivity` (see sensitivity.h); the files are written by
// sensitivity_report.cc.
#include "tiltopt/study/sensitivity.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "tiltopt/core/batch.h"
#include "tiltopt/core/conditions.h"
#include "tiltopt/core/plant_batch.h"
#include "tiltopt/io/config_io.h"
#include "tiltopt/io/results.h"
#include "tiltopt/opt/derivative_check.h"
#include "tiltopt/opt/tiltrotor_problem.h"
#include "tiltopt/opt/verification.h"

namespace tiltopt::study {

// Batch results crossing between ranks (tiltopt/core/batch.h): every field.
void Transfer(Wire& w, SweepSample& s) {
  w(s.value)(s.status)(s.cause)(s.invertibility)(s.routh)(s.metrics);
}
void Transfer(Wire& w, Boundary& b) { w(b.found)(b.value)(b.margin)(b.cause); }
void Transfer(Wire& w, MonteCarloSample& s) { w(s.values)(s.status)(s.cause)(s.metrics); }

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Collects every double of a Config under its dot path ("vehicle.inertia[1]") by walking
// the same Serialize() methods the YAML loader walks, so the getter can never disagree with
// the loader about what a path names.
class NumberCollector {
 public:
  NumberCollector(std::map<std::string, double>* out, std::string prefix)
      : out_(out), prefix_(std::move(prefix)) {}

  void Visit(const char* name, double* v, const char* /*doc*/) { (*out_)[prefix_ + name] = *v; }
  void Visit(const char* /*name*/, int* /*v*/, const char* /*doc*/) {}
  void Visit(const char* /*name*/, bool* /*v*/, const char* /*doc*/) {}
  void Visit(const char* /*name*/, std::string* /*v*/, const char* /*doc*/) {}
  template <int N, int O, int MR, int MC>
  void Visit(const char* name, Eigen::Matrix<double, N, 1, O, MR, MC>* v, const char* /*doc*/) {
    for (int i = 0; i < v->size(); ++i) {
      (*out_)[prefix_ + name + "[" + std::to_string(i) + "]"] = (*v)[i];
    }
  }
  template <class V>
  void Visit(const char* name, std::optional<V>* v, const char* doc) {
    if (*v) Visit(name, &**v, doc);
  }
  void VisitChoice(const char* /*name*/, std::string* /*v*/,
                   const std::vector<std::string>& /*choices*/, const char* /*doc*/) {}
  template <class S>
  void VisitStruct(const char* name, S* sub) {
    NumberCollector c(out_, prefix_ + name + ".");
    sub->Serialize(&c);
  }

 private:
  std::map<std::string, double>* out_;
  std::string prefix_;
};

std::map<std::string, double> ConfigNumbers(const Config& config) {
  Config copy = config;
  if (!copy.gait.angles) {
    // What SetConfigParameter("gait.angles[i]") starts from when no angles are given.
    const double r = copy.gait.rho;
    copy.gait.angles = Eigen::Vector4d(-r, -r, r, r);
  }
  // An unset plant key is the vehicle's value (and SetConfigParameter starts from it).
  copy.plant.FillUnset(copy.vehicle);
  copy.gait.FillUnset();  // likewise the pattern's gait.amplitudes and gait.phases
  std::map<std::string, double> out;
  NumberCollector c(&out, "");
  copy.Serialize(&c);
  return out;
}

std::string Join(const std::vector<std::string>& v) {
  std::string out;
  for (const std::string& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

std::vector<std::string> GradientMetricNames() {
  std::vector<std::string> out;
  for (const std::string& m : opt::ProblemMetricNames()) {
    // A plain double in the run loop, and the time an indicator is on: no gradient by AD.
    if (m != "max_attitude" && m != "rotor_saturation_time") out.push_back(m);
  }
  return out;
}

// What fails in a config's conditions, as text ("" when (20) and (35)-(40) hold).
struct ConditionVerdict {
  bool invertibility = false, routh = false;
  std::string cause;
};

ConditionVerdict Conditions(const Config& config) {
  const CheckReport report = CheckConditions(config);
  ConditionVerdict v;
  v.invertibility = report.invertibility.holds;
  v.routh = true;
  for (const AxisStability& a : report.axes) v.routh = v.routh && a.holds;
  const std::vector<std::string> failed = io::FailedConditions(report);
  v.cause = Join(failed);
  return v;
}

// True when the loader's rules reject config; *s is then a summary of no run, its cause why.
bool Invalid(const Config& config, RunSummary* s) {
  std::string why;
  if (IsValid(config, &why)) return false;
  *s = RunSummary();
  s->cause = why;
  return true;
}

// Simulates a config (already with the parameter written in); "invalid" when the loader's
// rules reject it, so the sweep records it instead of simulating nonsense.
RunSummary SimulateChecked(const Config& config, const std::atomic<bool>* stop,
                           std::string* status) {
  RunSummary s;
  if (Invalid(config, &s)) {
    *status = "invalid";
    return s;
  }
  s = Simulate(config, nullptr, stop);
  *status = RunStatusName(s.status);
  return s;
}

// The usable parameter path nearest to a mistyped one (within a third of its length), or "".
std::string ClosestParameter(const Config& config, const std::string& key) {
  std::string best;
  size_t best_distance = key.size() / 3 + 1;
  for (const auto& [path, value] : ConfigNumbers(config)) {
    Config probe = config;
    if (!opt::SetConfigParameter(&probe, path, value)) continue;
    const size_t d = io::EditDistance(key, path);
    if (d < best_distance) {
      best_distance = d;
      best = path;
    }
  }
  return best;
}

}  // namespace

std::vector<std::string> SensitivityMetricNames() { return GradientMetricNames(); }

// ---- Options ----------------------------------------------------------------------------

std::vector<std::string> DefaultSensitivityParams(const Config& config) {
  std::vector<std::string> p = {"controller.attitude.k1[0]", "controller.attitude.k2[0]",
                                "controller.attitude.k3[0]", "controller.altitude.k1",
                                "controller.altitude.k2",    "controller.altitude.k3",
                                "controller.position.k1[0]", "controller.position.k2[0]"};
  if (config.gait.type != "fixed") {
    p.push_back("gait.amplitude");
    p.push_back("gait.period");
  }
  p.push_back("vehicle.mass");
  p.push_back("vehicle.thrust_coefficient");
  return p;
}

std::vector<std::string> DefaultSensitivityMetrics() {
  return {"sup_error", "ise", "iae", "final_error"};
}

std::vector<Distribution> DefaultDistributions() { return opt::DefaultPlantDistributions(); }

bool GetConfigParameter(const Config& config, const std::string& path, double* value) {
  const std::map<std::string, double> numbers = ConfigNumbers(config);
  if (auto it = numbers.find(path); it != numbers.end()) {
    *value = it->second;
    return true;
  }
  // A whole vector: every entry gets the same value when set, so it has one only if the
  // entries agree.
  auto first = numbers.find(path + "[0]");
  if (first == numbers.end()) return false;
  for (int i = 1;; ++i) {
    auto it = numbers.find(path + "[" + std::to_string(i) + "]");
    if (it == numbers.end()) break;
    if (it->second != first->second) return false;
  }
  *value = first->second;
  return true;
}

bool ResolveSensitivityOptions(const Config& config, SensitivityOptions* o, std::string* error) {
  if (o->params.empty()) o->params = DefaultSensitivityParams(config);
  if (o->metrics.empty()) o->metrics = DefaultSensitivityMetrics();
  if (o->objective.empty()) o->objective = o->metrics.front();
  if (o->distributions.empty()) o->distributions = DefaultDistributions();

  auto check_key = [&](const std::string& key, const std::string& what) {
    Config probe = config;
    double v = 0.0;
    if (!GetConfigParameter(config, key, &v) || !opt::SetConfigParameter(&probe, key, v)) {
      *error =
          what + ": '" + key +
          "' is not a numeric vehicle, plant, gait or controller key (a vector takes an index, "
          "e.g. controller.attitude.k1[0], unless its entries are equal)";
      const std::string near = ClosestParameter(config, key);
      if (!near.empty()) *error += "; did you mean '" + near + "'?";
      return false;
    }
    return true;
  };
  std::set<std::string> seen;
  for (const std::string& p : o->params) {
    if (!check_key(p, "--params")) return false;
    if (!seen.insert(p).second) {
      *error = "--params: '" + p + "' is given twice";
      return false;
    }
  }
  // One AD run carries at most 16 derivatives (TiltrotorProblem's widest Jet); beyond
  // that it would silently fall back to differences.
  if (o->params.size() > 16) {
    *error = "--params: at most 16 parameters (" + std::to_string(o->params.size()) + " given)";
    return false;
  }
  const std::vector<std::string> known = GradientMetricNames();
  auto check_metric = [&](const std::string& m, const std::string& what) {
    if (std::find(known.begin(), known.end(), m) == known.end()) {
      *error = what + ": unknown metric '" + m + "'; expected one of " + Join(known);
      return false;
    }
    return true;
  };
  seen.clear();
  for (const std::string& m : o->metrics) {
    if (!check_metric(m, "--metrics")) return false;
    if (!seen.insert(m).second) {
      *error = "--metrics: '" + m + "' is given twice";
      return false;
    }
  }
  if (std::find(o->metrics.begin(), o->metrics.end(), o->objective) == o->metrics.end()) {
    if (!check_metric(o->objective, "objective")) return false;
    o->metrics.push_back(o->objective);
  }
  seen.clear();
  for (const Distribution& d : o->distributions) {
    if (!check_key(d.key, "--dist")) return false;
    if (!seen.insert(d.key).second) {
      *error = "--dist: '" + d.key + "' is given twice";
      return false;
    }
  }
  if (!(o->span > 0.0) || !std::isfinite(o->span)) {
    *error = "--span: must be positive";
    return false;
  }
  if (o->sweep_points < 3 || o->sweep_points > SensitivityOptions::kMaxSweepPoints) {
    *error = "--points: 3 to " + std::to_string(SensitivityOptions::kMaxSweepPoints) + ", got " +
             std::to_string(o->sweep_points);
    return false;
  }
  if (o->mc_samples < 1 || o->mc_samples > SensitivityOptions::kMaxMonteCarloSamples) {
    *error = "--samples: 1 to " + std::to_string(SensitivityOptions::kMaxMonteCarloSamples) +
             ", got " + std::to_string(o->mc_samples);
    return false;
  }
  return true;
}

double SummaryMetric(const RunSummary& s, const std::string& m) {
  double value = kNaN;
  return io::SummaryMetricValue(s, m, &value) ? value : kNaN;
}

// ---- Local ------------------------------------------------------------------------------

namespace {

std::string ShortName(const std::string& path) {
  for (const char* prefix : {"controller.", "vehicle."}) {
    if (path.rfind(prefix, 0) == 0) return path.substr(std::string(prefix).size());
  }
  return path;
}

// "0.71 attitude.k1[0] - 0.70 attitude.k2[0]": the entries of a unit vector that carry
// most of it (|v_i| >= 0.1 max |v|, at most four), largest first.
std::string Combination(const Eigen::VectorXd& v, const std::vector<std::string>& names) {
  std::vector<int> order(v.size());
  for (int i = 0; i < v.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return std::abs(v[a]) > std::abs(v[b]); });
  const double top = v.size() > 0 ? std::abs(v[order[0]]) : 0.0;
  std::string out;
  for (size_t k = 0; k < order.size() && k < 4; ++k) {
    const double c = v[order[k]];
    if (std::abs(c) < 0.1 * top) break;
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2f", std::abs(c));
    out += (out.empty() ? (c < 0 ? "-" : "") : (c < 0 ? " - " : " + ")) + std::string(buf) + " " +
           ShortName(names[order[k]]);
  }
  return out;
}

// Parameters whose derivative AD on one fixed integration grid does not see (see the
// header): the period of the periodic gait, whose breakpoints are plain doubles. A cat
// trot's breakpoints k T/2 are carried as the scalar type, so AD is exact on its period.
bool DifferencedParameter(const Config& config, const std::string& param) {
  return param == "gait.period" && config.gait.type == "periodic";
}

}  // namespace

namespace {

// The problem behind ComputeLocal: the parameters at their nominal values (bounds +-50 %,
// unused), the objective, and one metric bound row per metric (row k of g is 0 - metric_k,
// so one AD run gives every metric's gradient); no other constraint.
opt::TiltrotorProblem LocalProblem(const Config& config, const SensitivityOptions& o,
                                   const Eigen::VectorXd& values) {
  opt::ProblemSpec spec;
  spec.scenarios.push_back({"config", config, 1.0});
  for (size_t j = 0; j < o.params.size(); ++j) {
    const double p = values[j];
    opt::ParameterSpec ps;
    ps.name = o.params[j];
    ps.paths = {o.params[j]};
    ps.lower = p == 0 ? p - 1 : std::min(0.5 * p, 1.5 * p);
    ps.upper = p == 0 ? p + 1 : std::max(0.5 * p, 1.5 * p);
    ps.initial = p;
    spec.parameters.push_back(ps);
  }
  spec.objective.push_back({o.objective, 1.0});
  spec.constraints.invertibility = false;
  spec.constraints.routh = false;
  spec.constraints.run_ok = false;
  for (const std::string& m : o.metrics) spec.constraints.metric_bounds.push_back({m, "", 0.0});
  return opt::TiltrotorProblem(spec);
}

// The difference steps of ComputeLocal at x: h_fd for the gradient check, h_hess for the
// Hessian. Relative to |p| itself: the problem's own max(1, |x|) would be far larger than
// K_f ~ 8e-6 or an inertia ~ 2e-3.
void LocalSteps(const Config& config, const SensitivityOptions& o, const Eigen::VectorXd& x,
                Eigen::VectorXd* h_fd, Eigen::VectorXd* h_hess) {
  const int n = static_cast<int>(x.size());
  h_fd->resize(n);
  h_hess->resize(n);
  for (int j = 0; j < n; ++j) {
    const double scale = x[j] == 0 ? 1.0 : std::abs(x[j]);
    (*h_fd)[j] = 1e-6 * scale;
    (*h_hess)[j] = 1e-4 * scale;
    // The periodic gait's period moves the integration breakpoints: tiny steps appear next
    // to each switch instant, a jitter of the metrics at the discretization error's level
    // (~1e-8 relative) that would swamp differences with small steps. Its gradient comes
    // from h = 1e-3 |T| (jitter / h ~ 1e-5 relative; measured against 1e-4: within 1 %),
    // checked and differenced for the Hessian with h = 3e-3 |T| (second differences need
    // the larger step; the metrics' curvature in T makes 1e-2 |T| 6 % off).
    if (DifferencedParameter(config, o.params[j])) {
      (*h_fd)[j] = 1e-3 * scale;
      (*h_hess)[j] = 3e-3 * scale;
    }
  }
}

// The evaluations ComputeLocal needs, independent, so in one batch: task 0 the AD run at x;
// 1..2n plain runs at x -+ h_fd e_j; 2n+1..4n AD runs at x -+ h_hess e_j (the Hessian).
// The accessors name them.
struct LocalRuns {
  std::vector<opt::Evaluation> ev;
  int n = 0;
  const opt::Evaluation& Nominal() const { return ev[0]; }
  const opt::Evaluation& FdMinus(int j) const { return ev[1 + 2 * j]; }
  const opt::Evaluation& FdPlus(int j) const { return ev[2 + 2 * j]; }
  const opt::Evaluation& HessMinus(int j) const { return ev[2 * n + 1 + 2 * j]; }
  const opt::Evaluation& HessPlus(int j) const { return ev[2 * n + 2 + 2 * j]; }
};

LocalRuns RunLocal(const opt::TiltrotorProblem& problem, const Eigen::VectorXd& x,
                   const Eigen::VectorXd& h_fd, const Eigen::VectorXd& h_hess, int jobs,
                   const SensitivityProgress& progress) {
  LocalRuns runs;
  runs.n = static_cast<int>(x.size());
  const int n = runs.n;
  runs.ev = RunBatch<opt::Evaluation>(
      1 + 4 * n, jobs,
      [&](int t) {
        Eigen::VectorXd xt = x;
        bool grad = true;
        if (t >= 1 && t <= 2 * n) {
          const int j = (t - 1) / 2;
          xt[j] += (t - 1) % 2 == 0 ? -h_fd[j] : h_fd[j];
          grad = false;
        } else if (t > 2 * n) {
          const int j = (t - 1 - 2 * n) / 2;
          xt[j] += (t - 1 - 2 * n) % 2 == 0 ? -h_hess[j] : h_hess[j];
        }
        return problem.Evaluate(xt, grad);
      },
      CountingFailures<opt::Evaluation>(progress, [](const opt::Evaluation& e) { return !e.ok; }));
  return runs;
}

// gradient_ad from the nominal AD run, gradient_fd from central differences, and in
// fd_resolution each entry's own spread: its distance from the central difference with
// h_hess (the Hessian's runs, whose metric values are the same simulation's) plus the
// rounding of a difference over h_fd (opt::kValueNoise); LocalErrorsAndElasticities widens
// it to the row's. The period of the periodic gait also places the integration breakpoints,
// which one AD run does not see (they are not carried as the scalar type): its gradient_ad
// column comes from differences with h_fd instead, checked against h_hess, and the report
// says so (by_differences).
void LocalGradients(const LocalRuns& runs, const Config& config, const SensitivityOptions& o,
                    const Eigen::VectorXd& h_fd, const Eigen::VectorXd& h_hess,
                    LocalSensitivity* r) {
  const int n = runs.n, nm = static_cast<int>(o.metrics.size());
  r->metric_values = -runs.Nominal().constraints.head(nm);  // metric rows: the only ones
  r->gradient_ad = -runs.Nominal().constraint_jacobian.topRows(nm);
  r->by_differences.assign(n, false);
  r->gradient_fd.resize(nm, n);
  r->fd_resolution.resize(nm, n);
  r->fd_steps = h_fd.transpose();
  auto difference = [&](const opt::Evaluation& em, const opt::Evaluation& ep, int k, double h) {
    return (em.ok && ep.ok) ? -(ep.constraints[k] - em.constraints[k]) / (2 * h) : kNaN;
  };
  for (int j = 0; j < n; ++j) {
    r->by_differences[j] = DifferencedParameter(config, o.params[j]);
    for (int k = 0; k < nm; ++k) {
      const double fd_small = difference(runs.FdMinus(j), runs.FdPlus(j), k, h_fd[j]);
      const double fd_large = difference(runs.HessMinus(j), runs.HessPlus(j), k, h_hess[j]);
      const double rounding = opt::kValueNoise * std::abs(r->metric_values[k]) / h_fd[j];
      if (r->by_differences[j]) {
        r->gradient_ad(k, j) = fd_small;
        r->gradient_fd(k, j) = fd_large;
        r->fd_resolution(k, j) = rounding;
      } else {
        r->gradient_fd(k, j) = fd_small;
        // A failed run at x +- h_hess leaves the rounding alone: the check as strict as it gets.
        r->fd_resolution(k, j) =
            rounding + (std::isfinite(fd_large) ? std::abs(fd_small - fd_large) : 0.0);
      }
    }
    if (r->by_differences[j]) r->fd_steps(0, j) = h_hess[j];
  }
}

// fd_resolution widened to its row's, then relative_error (see the header) and elasticity.
// With h = 1e-6 |p| a difference resolves the same in elasticity units (d/dp |p|) for every
// parameter: the simulation's own noise in the metric over 2e-6. So the row's median spread
// (in those units, over the AD columns) stands for every entry whose own is smaller; the
// median, not the largest, because one spread can be the larger step's alone (the paper's
// line flight, conventional decoupler, under dop853: K_f's spread on ise is 5 % of its
// derivative, which AD and the smaller step give alike to 1e-6). Under rk4 the spreads are
// the rounding, ~1e-8 |m|; an adaptive integrator's step choices jitter the metrics far
// more (the default config under dop853: spreads up to 5e-4 of the row's largest
// derivative), and an entry whose derivative is zero then differences to ~1e-7 where AD says
// 1e-11.
void LocalErrorsAndElasticities(const Eigen::VectorXd& x, LocalSensitivity* r) {
  const Eigen::Index n = x.size(), nm = r->gradient_ad.rows();
  r->relative_error.resize(nm, n);
  r->max_relative_error = Eigen::VectorXd::Zero(nm);
  r->elasticity.resize(nm, n);
  auto magnitude = [&](Eigen::Index j) { return x[j] == 0 ? 1.0 : std::abs(x[j]); };
  for (Eigen::Index k = 0; k < nm; ++k) {
    double scale = 0.0;
    std::vector<double> spreads;  // in elasticity units, the finite ones of the AD columns
    for (Eigen::Index j = 0; j < n; ++j) {
      scale = std::max(scale, std::abs(r->gradient_fd(k, j) * x[j]));
      const double spread = r->fd_resolution(k, j) * magnitude(j);
      if (!r->by_differences[j] && std::isfinite(spread)) spreads.push_back(spread);
    }
    double row_resolution = 0.0;
    if (!spreads.empty()) {
      const auto middle = spreads.begin() + spreads.size() / 2;
      std::nth_element(spreads.begin(), middle, spreads.end());
      row_resolution = *middle;
    }
    for (Eigen::Index j = 0; j < n; ++j) {
      const double p = magnitude(j);
      r->fd_resolution(k, j) = std::max(r->fd_resolution(k, j), row_resolution / p);
      const double ad = r->gradient_ad(k, j), fd = r->gradient_fd(k, j);
      // A failed difference run leaves the entry unchecked: NaN, which the row's largest
      // error then shows too.
      const double e = std::isfinite(ad) && std::isfinite(fd)
                           ? opt::RelativeError(ad * p, fd * p, scale, r->fd_resolution(k, j) * p)
                           : kNaN;
      r->relative_error(k, j) = e;
      if (!(e <= r->max_relative_error[k])) r->max_relative_error[k] = e;  // NaN propagates
      const double m = r->metric_values[k];
      r->elasticity(k, j) = m != 0 ? x[j] / m * ad : kNaN;
    }
  }
}

// The objective's Hessian: central differences of its AD gradient, symmetrized. A
// differenced parameter's gradient entry is not exact at x +- h e_i either: its row and
// column come from the other (exact) entries differenced along it, its diagonal from a
// second difference of the objective.
void LocalHessian(const LocalRuns& runs, const Eigen::VectorXd& h_hess, LocalSensitivity* r) {
  const int n = runs.n;
  r->hessian.resize(n, n);
  for (int j = 0; j < n; ++j) {
    const opt::Evaluation &em = runs.HessMinus(j), &ep = runs.HessPlus(j);
    r->hessian.col(j) =
        (em.ok && ep.ok)
            ? Eigen::VectorXd((ep.objective_gradient - em.objective_gradient) / (2 * h_hess[j]))
            : Eigen::VectorXd::Constant(n, kNaN);
  }
  r->hessian = (0.5 * (r->hessian + r->hessian.transpose())).eval();
  for (int d = 0; d < n; ++d) {
    if (!r->by_differences[d]) continue;
    const opt::Evaluation &em = runs.HessMinus(d), &ep = runs.HessPlus(d);
    const bool ok = em.ok && ep.ok;
    for (int i = 0; i < n; ++i) {
      if (i == d || r->by_differences[i]) continue;
      const double hid =
          ok ? (ep.objective_gradient[i] - em.objective_gradient[i]) / (2 * h_hess[d]) : kNaN;
      r->hessian(i, d) = r->hessian(d, i) = hid;
    }
    r->hessian(d, d) =
        ok ? (ep.objective - 2 * runs.Nominal().objective + em.objective) / (h_hess[d] * h_hess[d])
           : kNaN;
  }
}

// The eigen-decomposition of the Hessian scaled by the parameters (D H D, D = diag(p)).
void LocalEigenvectors(const Eigen::VectorXd& x, const SensitivityOptions& o, LocalSensitivity* r) {
  const Eigen::Index n = x.size();
  Eigen::VectorXd d(n);
  for (Eigen::Index j = 0; j < n; ++j) d[j] = x[j] == 0 ? 1.0 : x[j];
  r->scaled_hessian = d.asDiagonal() * r->hessian * d.asDiagonal();
  if (!r->scaled_hessian.allFinite()) return;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(r->scaled_hessian);
  r->eigenvalues = es.eigenvalues();
  r->eigenvectors = es.eigenvectors();
  const double top = r->eigenvalues.cwiseAbs().maxCoeff();
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Index big = 0;
    r->eigenvectors.col(i).cwiseAbs().maxCoeff(&big);
    if (r->eigenvectors(big, i) < 0) r->eigenvectors.col(i) *= -1.0;  // a fixed sign
    r->poorly_determined.push_back(std::abs(r->eigenvalues[i]) < 1e-3 * top);
    r->combinations.push_back(Combination(r->eigenvectors.col(i), o.params));
  }
}

}  // namespace

LocalSensitivity ComputeLocal(const Config& config, const SensitivityOptions& o,
                              const SensitivityProgress& progress) {
  LocalSensitivity r;
  r.params = o.params;
  r.metrics = o.metrics;
  r.objective = o.objective;
  r.values.resize(static_cast<Eigen::Index>(o.params.size()));
  for (size_t j = 0; j < o.params.size(); ++j) {
    GetConfigParameter(config, o.params[j], &r.values[j]);
  }
  const Eigen::VectorXd& x = r.values;
  opt::TiltrotorProblem problem = LocalProblem(config, o, x);
  problem.set_stop(o.stop);
  Eigen::VectorXd h_fd, h_hess;
  LocalSteps(config, o, x, &h_fd, &h_hess);
  const LocalRuns runs = RunLocal(problem, x, h_fd, h_hess, o.jobs, progress);
  r.status = runs.Nominal().status;
  r.ok = runs.Nominal().ok;
  if (!r.ok) return r;
  LocalGradients(runs, config, o, h_fd, h_hess, &r);
  LocalErrorsAndElasticities(x, &r);
  LocalHessian(runs, h_hess, &r);
  LocalEigenvectors(x, o, &r);
  return r;
}

// ---- One-at-a-time sweeps ---------------------------------------------------------------

namespace {

// One evaluated point of a sweep or bisection.
struct PointEval {
  bool run_ok = false, cond_ok = false;
  std::string run_cause, cond_cause;
  RunSummary summary;  // of the run, when one was made
};

// (20) and (35)-(40) of a point's config c into *pe (and *sample, when given).
void CheckPoint(const Config& c, PointEval* pe, SweepSample* sample) {
  const ConditionVerdict v = Conditions(c);
  pe->cond_ok = v.invertibility && v.routh;
  pe->cond_cause = v.cause;
  if (sample) {
    sample->invertibility = v.invertibility;
    sample->routh = v.routh;
  }
}

// A point's run, its summary s and status (SimulateChecked's), into *pe (and *sample).
void RecordPointRun(const RunSummary& s, const std::string& status, PointEval* pe,
                    SweepSample* sample) {
  pe->summary = s;
  pe->run_ok = status == "ok";
  pe->run_cause = status + (s.cause.empty() ? "" : " (" + s.cause + ")");
  if (sample) {
    sample->status = status;
    sample->cause = pe->run_ok ? "" : pe->run_cause;
  }
}

PointEval EvaluatePoint(const Config& base, const std::string& key, double value, bool run,
                        bool conditions, const std::atomic<bool>* stop, SweepSample* sample) {
  PointEval pe;
  Config c = base;
  opt::SetConfigParameter(&c, key, value);
  if (conditions) CheckPoint(c, &pe, sample);
  if (run) {
    std::string status;
    const RunSummary s = SimulateChecked(c, stop, &status);
    RecordPointRun(s, status, &pe, sample);
  }
  return pe;
}

// The swept samples *samples of one plant.* key under rk4 (CanBatchPlants), as EvaluatePoint
// gives each with run and conditions: the valid ones fly in lockstep, each with its plant.
std::vector<PointEval> EvaluatePlantPoints(const Config& base, const std::string& key,
                                           const std::atomic<bool>* stop,
                                           std::vector<SweepSample>* samples) {
  std::vector<PointEval> out(samples->size());
  std::vector<PlantConfig> plants;
  std::vector<size_t> flown;  // the samples behind plants
  for (size_t i = 0; i < samples->size(); ++i) {
    Config c = base;
    opt::SetConfigParameter(&c, key, (*samples)[i].value);
    CheckPoint(c, &out[i], &(*samples)[i]);
    RunSummary invalid;
    if (Invalid(c, &invalid)) {  // as SimulateChecked
      RecordPointRun(invalid, "invalid", &out[i], &(*samples)[i]);
      continue;
    }
    plants.push_back(c.plant);
    flown.push_back(i);
  }
  const std::vector<RunResult<double>> results = RunSampledPlants(base, plants, stop);
  for (size_t j = 0; j < flown.size(); ++j) {
    const RunSummary s = SummaryOf(results[j]);
    RecordPointRun(s, RunStatusName(s.status), &out[flown[j]], &(*samples)[flown[j]]);
  }
  return out;
}

// Swept samples [first, last) of s with their runs, conditions and metrics: in lockstep
// when last - first > 1 (EvaluatePlantPoints), else by EvaluatePoint.
std::vector<SweepSample> SweptSamples(const Config& config, const ParameterSweep& s, int first,
                                      int last, const SensitivityOptions& o) {
  std::vector<SweepSample> samples(s.samples.begin() + first, s.samples.begin() + last);
  std::vector<PointEval> evals;
  if (last - first > 1) {
    evals = EvaluatePlantPoints(config, s.param, o.stop, &samples);
  } else {
    evals.push_back(
        EvaluatePoint(config, s.param, samples[0].value, true, true, o.stop, &samples[0]));
  }
  for (size_t i = 0; i < samples.size(); ++i) {
    samples[i].metrics.assign(o.metrics.size(), kNaN);
    if (!evals[i].run_ok) continue;
    for (size_t k = 0; k < o.metrics.size(); ++k) {
      samples[i].metrics[k] = SummaryMetric(evals[i].summary, o.metrics[k]);
    }
  }
  return samples;
}

// The boundaries of one parameter in one direction (0 down, 1 up): walking outward from
// the nominal over the swept samples and bisecting the first bracket of each criterion.
struct BoundarySearch {
  char nominal_good = 0;
  Boundary run, conditions, any;
};

void Transfer(Wire& w, BoundarySearch& b) { w(b.nominal_good)(b.run)(b.conditions)(b.any); }

BoundarySearch SearchBoundaries(const Config& config, const ParameterSweep& s, int dir,
                                const std::atomic<bool>* stop) {
  BoundarySearch r;
  const PointEval nominal = EvaluatePoint(config, s.param, s.nominal, true, true, stop, nullptr);
  r.nominal_good = nominal.run_ok && nominal.cond_ok;
  std::vector<const SweepSample*> outward;
  for (const SweepSample& sample : s.samples) {
    if (dir == 1 ? sample.value > s.nominal : sample.value < s.nominal) outward.push_back(&sample);
  }
  if (dir == 0) std::reverse(outward.begin(), outward.end());
  const double scale = s.nominal == 0 ? 1.0 : std::abs(s.nominal);
  for (int criterion = 0; criterion < 2; ++criterion) {  // 0 run, 1 conditions
    Boundary& b = criterion == 0 ? r.run : r.conditions;
    const bool nominal_ok = criterion == 0 ? nominal.run_ok : nominal.cond_ok;
    if (!nominal_ok) {
      b.found = true;
      b.value = s.nominal;
      b.margin = 0.0;
      b.cause = "fails at the nominal value: " +
                (criterion == 0 ? nominal.run_cause : nominal.cond_cause);
      continue;
    }
    double good = s.nominal;
    const SweepSample* bad = nullptr;
    for (const SweepSample* sample : outward) {
      const bool ok =
          criterion == 0 ? sample->status == "ok" : sample->invertibility && sample->routh;
      if (!ok) {
        bad = sample;
        break;
      }
      good = sample->value;
    }
    if (!bad) continue;
    double bad_value = bad->value;
    std::string cause;
    {
      const PointEval pe =
          EvaluatePoint(config, s.param, bad_value, criterion == 0, criterion == 1, stop, nullptr);
      cause = criterion == 0 ? pe.run_cause : pe.cond_cause;
    }
    for (int it = 0; it < 20; ++it) {
      const double mid = 0.5 * (good + bad_value);
      const PointEval pe =
          EvaluatePoint(config, s.param, mid, criterion == 0, criterion == 1, stop, nullptr);
      if (criterion == 0 ? pe.run_ok : pe.cond_ok) {
        good = mid;
      } else {
        bad_value = mid;
        cause = criterion == 0 ? pe.run_cause : pe.cond_cause;
      }
    }
    b.found = true;
    b.value = 0.5 * (good + bad_value);
    b.margin = (b.value - s.nominal) / scale;
    b.cause = cause;
  }
  // The first failure of anything is the nearer of the two boundaries.
  const bool run_nearer = r.run.found && (!r.conditions.found ||
                                          std::abs(r.run.margin) <= std::abs(r.conditions.margin));
  r.any = run_nearer ? r.run : r.conditions;
  return r;
}

// Each parameter's nominal value and swept values (not yet run).
std::vector<ParameterSweep> SweepGrid(const Config& config, const SensitivityOptions& o) {
  std::vector<ParameterSweep> sweeps(o.params.size());
  for (size_t j = 0; j < o.params.size(); ++j) {
    ParameterSweep& s = sweeps[j];
    s.param = o.params[j];
    GetConfigParameter(config, s.param, &s.nominal);
    const double lo = s.nominal - o.span * std::abs(s.nominal);
    const double hi = s.nominal + o.span * std::abs(s.nominal);
    for (int i = 0; i < o.sweep_points; ++i) {
      // The last point exactly at hi, the grid free of accumulated rounding.
      const double v = i == o.sweep_points - 1
                           ? hi
                           : lo + (hi - lo) * static_cast<double>(i) / (o.sweep_points - 1);
      if (opt::MustBePositive(s.param) && !(v > 0)) continue;
      SweepSample sample;
      sample.value = v;
      s.samples.push_back(sample);
    }
  }
  return sweeps;
}

}  // namespace

std::vector<ParameterSweep> ComputeSweeps(const Config& config, const SensitivityOptions& o,
                                          const SensitivityProgress& progress) {
  const int np = static_cast<int>(o.params.size());
  std::vector<ParameterSweep> sweeps = SweepGrid(config, o);
  // Every parameter written at its nominal value, so that each stays there while another
  // moves, as in the local part's problem (LocalProblem): a plant.* parameter whose key was
  // unset (following its vehicle.* value) is pinned, and its vehicle.* key then moves the
  // controller's model alone.
  Config base = config;
  for (const ParameterSweep& s : sweeps) opt::SetConfigParameter(&base, s.param, s.nominal);
  // The swept points in parallel, a job each, or for a plant.* key under rk4 a job of up to
  // kPlantLanes consecutive points in lockstep: (param, first, last).
  std::vector<std::array<int, 3>> work;
  int points = 0;
  for (int j = 0; j < np; ++j) {
    const int n = static_cast<int>(sweeps[j].samples.size());
    const bool lockstep = o.batch_plants && CanBatchPlants(config, {sweeps[j].param});
    for (int i = 0; i < n; i += lockstep ? kPlantLanes : 1) {
      work.push_back({j, i, lockstep ? std::min(n, i + kPlantLanes) : i + 1});
    }
    points += n;
  }
  // The swept points first, then the boundary searches: one progress count.
  int failed = 0, offset = 0;
  auto report = [&](int done, bool good) {
    if (!good) ++failed;
    if (progress) progress(offset + done, failed);
  };
  // Points done, scaled across ranks as RunBatch scales its jobs (RunBatchInGroups' count).
  long long jobs_here = 0, points_here = 0;  // RunBatch calls on_done one at a time
  const std::vector<std::vector<SweepSample>> swept = RunBatch<std::vector<SweepSample>>(
      static_cast<int>(work.size()), o.jobs,
      [&](int w) { return SweptSamples(base, sweeps[work[w][0]], work[w][1], work[w][2], o); },
      std::function<void(int, const std::vector<SweepSample>&)>(
          [&](int jobs_done, const std::vector<SweepSample>& samples) {
            ++jobs_here;
            for (const SweepSample& sample : samples) {
              ++points_here;
              report(static_cast<int>(
                         std::min<long long>(points, points_here * jobs_done / jobs_here)),
                     sample.good());
            }
          }));
  for (size_t w = 0; w < work.size(); ++w) {
    std::copy(swept[w].begin(), swept[w].end(), sweeps[work[w][0]].samples.begin() + work[w][1]);
  }
  offset = points;

  // Boundaries: one task per (param, direction), each walking outward from the nominal
  // and bisecting the first bracket of each criterion.
  const std::vector<BoundarySearch> searches = RunBatch<BoundarySearch>(
      2 * np, o.jobs, [&](int t) { return SearchBoundaries(base, sweeps[t / 2], t % 2, o.stop); },
      std::function<void(int, const BoundarySearch&)>(
          [&](int done, const BoundarySearch&) { report(done, true); }));
  for (int t = 0; t < 2 * np; ++t) {
    ParameterSweep& s = sweeps[t / 2];
    const int dir = t % 2;
    const BoundarySearch& b = searches[t];
    s.nominal_good = b.nominal_good != 0;
    s.run[dir] = b.run;
    s.conditions[dir] = b.conditions;
    s.any[dir] = b.any;
  }
  return sweeps;
}

// ---- Monte Carlo ------------------------------------------------------------------------

std::string DrawnModel(const std::vector<std::string>& keys) {
  bool plant = false, other = false;
  for (const std::string& k : keys) {
    (k.rfind("plant.", 0) == 0 ? plant : other) = true;
  }
  if (plant && !other) return "plant";
  bool vehicle = false;
  for (const std::string& k : keys) vehicle = vehicle || k.rfind("vehicle.", 0) == 0;
  if (!plant && vehicle) return "vehicle";
  return "mixed";
}

namespace {

// Monte Carlo sample i's drawn values, written into *c (config with them); the sample is
// `invalid` (and not to be run) when a draw found no valid value or the loader rejects *c.
MonteCarloSample DrawnSample(const Config& config, const SensitivityOptions& o,
                             const std::vector<double>& nominal, int i, Config* c) {
  MonteCarloSample sample;
  sample.values = opt::DrawSample(o.distributions, nominal, o.seed, i);
  sample.metrics.assign(o.metrics.size(), kNaN);
  *c = config;
  for (size_t k = 0; k < o.distributions.size(); ++k) {
    if (std::isnan(sample.values[k])) {  // no valid value within DrawSample's attempts
      sample.status = sample.cause = "invalid";
      return sample;
    }
    opt::SetConfigParameter(c, o.distributions[k].key, sample.values[k]);
  }
  if (!IsValid(*c)) sample.status = sample.cause = "invalid";
  return sample;
}

// The outcome of a sample's run.
void RecordRun(const RunSummary& s, const SensitivityOptions& o, MonteCarloSample* sample) {
  sample->status = RunStatusName(s.status);
  sample->cause = FailureCause(s.status, s.cause);
  if (sample->status != "ok") return;
  for (size_t k = 0; k < o.metrics.size(); ++k) sample->metrics[k] = SummaryMetric(s, o.metrics[k]);
}

// Monte Carlo sample i: its drawn values, and the run of the config with them.
MonteCarloSample RunSample(const Config& config, const SensitivityOptions& o,
                           const std::vector<double>& nominal, int i) {
  Config c;
  MonteCarloSample sample = DrawnSample(config, o, nominal, i, &c);
  if (sample.status.empty()) RecordRun(Simulate(c, nullptr, o.stop), o, &sample);
  return sample;
}

// Samples [first, last) of a Monte Carlo whose samples differ in the plant alone
// (CanBatchPlants): the valid ones run in lockstep, each with its own plant.
std::vector<MonteCarloSample> RunSampleGroup(const Config& config, const SensitivityOptions& o,
                                             const std::vector<double>& nominal, int first,
                                             int last) {
  std::vector<MonteCarloSample> samples;
  std::vector<PlantConfig> plants;
  std::vector<size_t> run;  // the samples behind plants
  for (int i = first; i < last; ++i) {
    Config c;
    samples.push_back(DrawnSample(config, o, nominal, i, &c));
    if (!samples.back().status.empty()) continue;
    plants.push_back(c.plant);
    run.push_back(samples.size() - 1);
  }
  const std::vector<RunResult<double>> results = RunSampledPlants(config, plants, o.stop);
  for (size_t j = 0; j < run.size(); ++j) RecordRun(SummaryOf(results[j]), o, &samples[run[j]]);
  return samples;
}

// The counts per status, and the failed samples per cause, most frequent first.
void CountOutcomes(MonteCarloResult* r) {
  for (const MonteCarloSample& s : r->samples) {
    if (s.status == "ok") ++r->ok;
    if (s.status == "diverged") ++r->diverged;
    if (s.status == "singular") ++r->singular;
    if (s.status == "invalid") ++r->invalid;
    if (s.status == "ok") continue;
    auto it =
        std::find_if(r->causes.begin(), r->causes.end(),
                     [&](const std::pair<std::string, int>& c) { return c.first == s.cause; });
    if (it == r->causes.end()) {
      r->causes.emplace_back(s.cause, 1);
    } else {
      ++it->second;
    }
  }
  std::stable_sort(r->causes.begin(), r->causes.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
}

// Metric k over the ok samples.
MetricStats StatsOfMetric(const std::vector<MonteCarloSample>& samples, size_t k) {
  std::vector<double> v;
  for (const MonteCarloSample& s : samples) {
    if (s.status == "ok") v.push_back(s.metrics[k]);
  }
  std::sort(v.begin(), v.end());
  MetricStats st;
  st.count = static_cast<int>(v.size());
  if (v.empty()) {
    st.mean = st.std = st.min = st.p5 = st.p50 = st.p95 = st.max = kNaN;
    return st;
  }
  double sum = 0.0;
  for (double x : v) sum += x;
  st.mean = sum / v.size();
  double ss = 0.0;
  for (double x : v) ss += (x - st.mean) * (x - st.mean);
  st.std = v.size() > 1 ? std::sqrt(ss / (v.size() - 1)) : 0.0;
  st.min = v.front();
  st.p5 = opt::Percentile(v, 0.05);
  st.p50 = opt::Percentile(v, 0.5);
  st.p95 = opt::Percentile(v, 0.95);
  st.max = v.back();
  return st;
}

}  // namespace

MonteCarloResult ComputeMonteCarlo(const Config& config, const SensitivityOptions& o,
                                   const SensitivityProgress& progress) {
  MonteCarloResult r;
  r.metrics = o.metrics;
  std::vector<double> nominal(o.distributions.size(), 0.0);
  for (size_t k = 0; k < o.distributions.size(); ++k) {
    r.keys.push_back(o.distributions[k].key);
    GetConfigParameter(config, o.distributions[k].key, &nominal[k]);
  }
  const auto on_done = CountingFailures<MonteCarloSample>(
      progress, [](const MonteCarloSample& s) { return s.status != "ok"; });
  // Once stopped, the samples left are not even drawn.
  const auto stopped = [&o] { return o.stop != nullptr && o.stop->load(); };
  MonteCarloSample interrupted;
  interrupted.status = interrupted.cause = "interrupted";
  if (o.batch_plants && CanBatchPlants(config, r.keys)) {
    r.samples = RunBatchInGroups<MonteCarloSample>(
        o.mc_samples, kPlantLanes, o.jobs,
        [&](int first, int last) {
          return stopped() ? std::vector<MonteCarloSample>(last - first, interrupted)
                           : RunSampleGroup(config, o, nominal, first, last);
        },
        on_done);
  } else {
    r.samples = RunBatch<MonteCarloSample>(
        o.mc_samples, o.jobs,
        [&](int i) { return stopped() ? interrupted : RunSample(config, o, nominal, i); }, on_done);
  }
  CountOutcomes(&r);
  for (size_t k = 0; k < o.metrics.size(); ++k) r.stats.push_back(StatsOfMetric(r.samples, k));
  return r;
}

}  // namespace tiltopt::study
