// Multi-start: the same solver run from several starting points, in parallel, best kept.
//
// Start 0 is the given initial point (the problem's own, as the problem author meant it);
// starts 1..N-1 are a seeded Latin hypercube over the solver-space bounds (so log-scaled
// parameters are sampled uniformly in log space). Each start is a complete Solve() with
// seed = options.seed + start index. Starts run on tiltopt::RunBatch (threads, and ranks under
// MPI); every start keeps its own evaluation history, and histories are concatenated in start
// order, so the result and the history are identical for any number of threads.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "tiltopt/opt/problem.h"

namespace tiltopt::opt {

// `n` points in the box [lower, upper] (both finite, lower < upper per dimension): for
// every dimension, exactly one point in each of the n equal strata, placed uniformly at
// random inside its stratum, strata assigned by a random permutation. Reproducible from
// `seed` on every platform (the generator and the conversions are our own).
std::vector<Eigen::VectorXd> LatinHypercube(int n, const Eigen::VectorXd& lower,
                                            const Eigen::VectorXd& upper, uint64_t seed);

// The starting points of a multi-start: `x0` first, then starts - 1 Latin hypercube points
// over the problem's bounds. An infinite bound is replaced by x0 -+ max(1, |x0|) so that
// the box stays finite.
std::vector<Eigen::VectorXd> MultiStartPoints(const Problem& problem, const Eigen::VectorXd& x0,
                                              int starts, uint64_t seed);

// One evaluation a solver made, in the order it made them within its start.
struct EvaluationRecord {
  int start = 0;
  Eigen::VectorXd x;  // solver space
  double objective = 0.0;
  Eigen::VectorXd constraints;  // g(x)
  bool ok = true;
  std::string status;
};
void Transfer(Wire& w, EvaluationRecord& r);  // every field, for batches across ranks

struct MultiStartResult {
  // The combined summary: the best start's best point, objective, status and message;
  // evaluations, gradient evaluations and iterations summed over the starts; wall time of
  // the whole run; initial_objective that of start 0. Status kInterrupted if any start was
  // interrupted (or never ran because the stop flag was raised).
  SolverSummary summary;
  int best_start = 0;
  std::vector<Eigen::VectorXd> start_points;
  std::vector<SolverSummary> starts;      // per start, in start order
  std::vector<EvaluationRecord> history;  // every evaluation, start 0's first
};

// Called after every evaluation of any start, serialized across threads (never
// concurrently), e.g. for a progress display. Its order across starts depends on timing.
using MultiStartObserver =
    std::function<void(int start, const Eigen::VectorXd& x, const Evaluation& e)>;

// Runs `starts` (>= 1) solves on `jobs` threads (<= 0: all cores). The problem's Evaluate()
// must be safe to call concurrently. `x0` null: problem.initial_point().
MultiStartResult RunMultiStart(const Problem& problem, const Solver& solver,
                               const SolverOptions& options, int starts, int jobs,
                               const MultiStartObserver& observer = nullptr,
                               const Eigen::VectorXd* x0 = nullptr);

// The threads each start's evaluations get (a problem's set_jobs: its scenarios x sampled
// plants) when `starts` starts share `jobs` threads (<= 0: all cores): what the starts
// leave over, at least one.
int EvaluationJobs(int jobs, int starts);

// The best-of rule across starts (as BestPointTracker within one): a feasible best point
// beats an infeasible one; among feasible ones the lower objective wins, among infeasible
// ones the lower violation. True when `a` is strictly better than `b` (so ties keep the
// earlier start). A summary without a point is worse than any with one.
bool BetterStart(const SolverSummary& a, const SolverSummary& b);

}  // namespace tiltopt::opt
