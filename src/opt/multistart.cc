#include "tiltopt/opt/multistart.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <numeric>
#include <random>

#include "tiltopt/core/batch.h"

namespace tiltopt::opt {
namespace {

// std::uniform_*_distribution are implementation-defined; these conversions of the
// (standard-specified) mt19937_64 stream are not, so a seed gives the same points everywhere.
double Uniform01(std::mt19937_64* rng) {
  return static_cast<double>((*rng)() >> 11) * 0x1.0p-53;  // [0, 1), 53 random bits
}

uint64_t UniformBelow(std::mt19937_64* rng, uint64_t n) {
  // Rejection sampling: plain modulo would favour small values.
  const uint64_t limit =
      std::numeric_limits<uint64_t>::max() - std::numeric_limits<uint64_t>::max() % n;
  uint64_t r;
  do {
    r = (*rng)();
  } while (r >= limit);
  return r % n;
}

// One start's outcome, as it travels between ranks.
struct StartRun {
  char skipped = 0;  // the stop flag was up before this start began
  SolverSummary summary;
  std::vector<EvaluationRecord> history;
};

void Transfer(Wire& w, StartRun& r) { w(r.skipped)(r.summary)(r.history); }

}  // namespace

std::vector<Eigen::VectorXd> LatinHypercube(int n, const Eigen::VectorXd& lower,
                                            const Eigen::VectorXd& upper, uint64_t seed) {
  std::vector<Eigen::VectorXd> points(std::max(n, 0), Eigen::VectorXd(lower.size()));
  if (n <= 0) return points;
  std::mt19937_64 rng(seed);
  std::vector<int> strata(n);
  for (Eigen::Index d = 0; d < lower.size(); ++d) {
    std::iota(strata.begin(), strata.end(), 0);
    for (int i = n - 1; i > 0; --i) {  // Fisher-Yates
      std::swap(strata[i], strata[UniformBelow(&rng, static_cast<uint64_t>(i) + 1)]);
    }
    const double width = (upper[d] - lower[d]) / n;
    for (int i = 0; i < n; ++i) {
      const double v = lower[d] + (strata[i] + Uniform01(&rng)) * width;
      points[i][d] = std::clamp(v, lower[d], upper[d]);  // rounding at the top stratum
    }
  }
  return points;
}

std::vector<Eigen::VectorXd> MultiStartPoints(const Problem& problem, const Eigen::VectorXd& x0,
                                              int starts, uint64_t seed) {
  std::vector<Eigen::VectorXd> points = {x0};
  if (starts <= 1) return points;
  Eigen::VectorXd lower = problem.lower_bounds(), upper = problem.upper_bounds();
  for (Eigen::Index d = 0; d < x0.size(); ++d) {
    const double span = std::max(1.0, std::abs(x0[d]));
    if (!std::isfinite(lower[d])) lower[d] = std::min(x0[d], upper[d]) - span;
    if (!std::isfinite(upper[d])) upper[d] = std::max(x0[d], lower[d]) + span;
  }
  for (Eigen::VectorXd& p : LatinHypercube(starts - 1, lower, upper, seed)) {
    points.push_back(std::move(p));
  }
  return points;
}

void Transfer(Wire& w, EvaluationRecord& r) {
  w(r.start)(r.x)(r.objective)(r.constraints)(r.ok)(r.status);
}

bool BetterStart(const SolverSummary& a, const SolverSummary& b) {
  const bool a_has = a.best_x.size() > 0 && std::isfinite(a.best_objective);
  const bool b_has = b.best_x.size() > 0 && std::isfinite(b.best_objective);
  if (a_has != b_has) return a_has;
  if (!a_has) return false;
  if (a.feasible != b.feasible) return a.feasible;
  if (a.feasible) return a.best_objective < b.best_objective;
  return a.best_violation < b.best_violation ||
         (a.best_violation == b.best_violation && a.best_objective < b.best_objective);
}

MultiStartResult RunMultiStart(const Problem& problem, const Solver& solver,
                               const SolverOptions& options, int starts, int jobs,
                               const MultiStartObserver& observer, const Eigen::VectorXd* x0) {
  const auto begin = std::chrono::steady_clock::now();
  starts = std::max(starts, 1);
  MultiStartResult result;
  const Eigen::VectorXd initial = x0 != nullptr ? *x0 : problem.initial_point();
  result.start_points = MultiStartPoints(problem, initial, starts, options.seed);
  std::mutex observer_mutex;
  std::vector<StartRun> runs = RunBatch<StartRun>(starts, jobs, [&](int k) {
    StartRun run;
    if (options.stop != nullptr && options.stop->load()) {
      run.skipped = 1;
      return run;
    }
    SolverOptions o = options;
    o.seed = options.seed + static_cast<uint64_t>(k);
    const EvaluationObserver record = [&, k](const Eigen::VectorXd& x, const Evaluation& e) {
      run.history.push_back({k, x, e.objective, e.constraints, e.ok, e.status});
      if (observer) {
        std::lock_guard<std::mutex> lock(observer_mutex);
        observer(k, x, e);
      }
    };
    run.summary = solver.Solve(problem, o, record, &result.start_points[k]);
    return run;
  });
  result.starts.resize(starts);
  std::vector<std::vector<EvaluationRecord>> histories(starts);
  std::vector<char> skipped(starts, 0);
  for (int k = 0; k < starts; ++k) {
    skipped[k] = runs[k].skipped;
    result.starts[k] = std::move(runs[k].summary);
    histories[k] = std::move(runs[k].history);
  }

  SolverSummary& s = result.summary;
  bool interrupted = false;
  for (int k = 0; k < starts; ++k) {
    if (skipped[k]) {
      result.starts[k].solver = solver.name();
      result.starts[k].algorithm = options.algorithm;
      result.starts[k].status = TerminationStatus::kInterrupted;
      result.starts[k].message = "not started: stopped before this start";
    }
    if (k > 0 && BetterStart(result.starts[k], result.starts[result.best_start])) {
      result.best_start = k;
    }
    interrupted = interrupted || result.starts[k].status == TerminationStatus::kInterrupted;
    result.history.insert(result.history.end(), histories[k].begin(), histories[k].end());
  }
  s = result.starts[result.best_start];
  if (starts > 1) {
    s.message = "best of " + std::to_string(starts) + " starts: start " +
                std::to_string(result.best_start) + ": " + s.message;
  }
  s.evaluations = s.gradient_evaluations = s.iterations = 0;
  for (const SolverSummary& one : result.starts) {
    s.evaluations += one.evaluations;
    s.gradient_evaluations += one.gradient_evaluations;
    s.iterations += one.iterations;
  }
  s.initial_objective = result.starts[0].initial_objective;
  if (interrupted) s.status = TerminationStatus::kInterrupted;
  s.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
  if (s.solver.empty()) s.solver = solver.name();
  if (s.algorithm.empty()) s.algorithm = options.algorithm;
  return result;
}

int EvaluationJobs(int jobs, int starts) {
  const int threads = EffectiveJobs(jobs, 1 << 20);
  return std::max(1, threads / std::min(std::max(starts, 1), threads));
}

}  // namespace tiltopt::opt
