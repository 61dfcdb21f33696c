// Multi-start: the Latin hypercube, the best-of rule across starts, and results that do not
// depend on the number of threads.
#include "tiltopt/opt/multistart.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <set>

#include "support/analytic_problems.h"
#if TILTOPT_HAVE_NLOPT
#include "tiltopt/solvers/solvers.h"
#endif

namespace tiltopt::opt {
namespace {

using tiltopt::testing::Rosenbrock;

TEST(Multistart, LatinHypercubeOnePointPerStratum) {
  const Eigen::VectorXd lower = testing::Vec({-2, 0, 10}), upper = testing::Vec({3, 1e-3, 20});
  const int n = 17;
  const std::vector<Eigen::VectorXd> points = LatinHypercube(n, lower, upper, 42);
  ASSERT_EQ(points.size(), static_cast<size_t>(n));
  for (int d = 0; d < 3; ++d) {
    std::set<int> strata;
    for (const Eigen::VectorXd& p : points) {
      ASSERT_EQ(p.size(), 3);
      EXPECT_GE(p[d], lower[d]);
      EXPECT_LE(p[d], upper[d]);
      const int stratum =
          static_cast<int>(std::floor((p[d] - lower[d]) / (upper[d] - lower[d]) * n));
      strata.insert(std::min(stratum, n - 1));
    }
    EXPECT_EQ(strata.size(), static_cast<size_t>(n)) << "dimension " << d;
  }
}

TEST(Multistart, LatinHypercubeIsSeeded) {
  const Eigen::VectorXd lower = testing::Vec({0, 0}), upper = testing::Vec({1, 1});
  const auto a = LatinHypercube(8, lower, upper, 7);
  const auto b = LatinHypercube(8, lower, upper, 7);
  const auto c = LatinHypercube(8, lower, upper, 8);
  bool differs = false;
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i], b[i]);  // bit for bit
    differs = differs || a[i] != c[i];
  }
  EXPECT_TRUE(differs);
  // Not all points on one diagonal: the permutations of the dimensions are independent.
  bool same_order = true;
  for (size_t i = 0; i < a.size(); ++i) {
    same_order = same_order && std::floor(a[i][0] * 8) == std::floor(a[i][1] * 8);
  }
  EXPECT_FALSE(same_order);
}

TEST(Multistart, StartPointsBeginWithTheInitialPoint) {
  const Rosenbrock problem;
  const Eigen::VectorXd x0 = problem.initial_point();
  const auto points = MultiStartPoints(problem, x0, 4, 3);
  ASSERT_EQ(points.size(), 4u);
  EXPECT_EQ(points[0], x0);
  const auto lhs = LatinHypercube(3, problem.lower_bounds(), problem.upper_bounds(), 3);
  for (int i = 1; i < 4; ++i) EXPECT_EQ(points[i], lhs[i - 1]);
}

// A deterministic derivative-free solver for the tests (not a back-end): a compass search
// with a step that halves on failure, seeded jitter of the first step, reporting through
// BestPointTracker like the real back-ends.
class CompassSolver : public Solver {
 public:
  std::string name() const override { return "compass"; }
  std::vector<std::string> algorithms() const override { return {"compass"}; }
  SolverSummary Solve(const Problem& problem, const SolverOptions& options,
                      const EvaluationObserver& observer,
                      const Eigen::VectorXd* x0) const override {
    SolverSummary s;
    s.solver = name();
    s.algorithm = "compass";
    BestPointTracker tracker(problem, options.constraint_tol);
    Eigen::VectorXd x = x0 ? *x0 : problem.initial_point();
    const Eigen::VectorXd lo = problem.lower_bounds(), hi = problem.upper_bounds();
    auto eval = [&](const Eigen::VectorXd& p) {
      const Evaluation e = problem.Evaluate(p, false);
      ++s.evaluations;
      tracker.Offer(p, e);
      if (observer) observer(p, e);
      return e.objective;
    };
    double fx = eval(x);
    s.initial_objective = fx;
    double step = 0.5 + 0.01 * static_cast<double>(options.seed % 7);
    s.status = TerminationStatus::kMaxEvaluations;
    while (s.evaluations < options.max_evaluations) {
      if (options.stop && options.stop->load()) {
        s.status = TerminationStatus::kInterrupted;
        break;
      }
      bool improved = false;
      for (int d = 0; d < x.size() && !improved && s.evaluations < options.max_evaluations; ++d) {
        for (double sign : {1.0, -1.0}) {
          if (s.evaluations >= options.max_evaluations) break;
          Eigen::VectorXd y = x;
          y[d] = std::clamp(y[d] + sign * step, lo[d], hi[d]);
          const double fy = eval(y);
          if (fy < fx) {
            x = y;
            fx = fy;
            improved = true;
            break;
          }
        }
      }
      if (!improved) step /= 2;
      if (step < 1e-9) {
        s.status = TerminationStatus::kConverged;
        break;
      }
    }
    tracker.FillSummary(&s);
    return s;
  }
};

void ExpectSameResult(const MultiStartResult& a, const MultiStartResult& b) {
  EXPECT_EQ(a.best_start, b.best_start);
  EXPECT_EQ(a.summary.best_x, b.summary.best_x);
  EXPECT_EQ(a.summary.best_objective, b.summary.best_objective);
  EXPECT_EQ(a.summary.evaluations, b.summary.evaluations);
  EXPECT_EQ(a.summary.status, b.summary.status);
  ASSERT_EQ(a.history.size(), b.history.size());
  for (size_t i = 0; i < a.history.size(); ++i) {
    EXPECT_EQ(a.history[i].start, b.history[i].start) << i;
    EXPECT_EQ(a.history[i].x, b.history[i].x) << i;
    EXPECT_EQ(a.history[i].objective, b.history[i].objective) << i;
  }
}

TEST(Multistart, OneOrTwoThreadsGiveTheSameResult) {
  const Rosenbrock problem(/*disk=*/true);
  const CompassSolver solver;
  SolverOptions options;
  options.max_evaluations = 300;
  options.seed = 5;
  const MultiStartResult one = RunMultiStart(problem, solver, options, 4, 1);
  const MultiStartResult two = RunMultiStart(problem, solver, options, 4, 2);
  ExpectSameResult(one, two);
  int total = 0;
  for (const SolverSummary& s : one.starts) total += s.evaluations;
  EXPECT_EQ(one.summary.evaluations, total);
  EXPECT_LE(total, 4 * 300);
  // Histories are in start order, each start's evaluations in the order it made them.
  ASSERT_EQ(one.history.size(), static_cast<size_t>(total));
  for (size_t i = 1; i < one.history.size(); ++i) {
    EXPECT_LE(one.history[i - 1].start, one.history[i].start);
  }
  EXPECT_EQ(one.history.front().x, problem.initial_point());
  EXPECT_EQ(one.summary.initial_objective, one.starts[0].initial_objective);
}

TEST(Multistart, KeepsTheBestStart) {
  const Rosenbrock problem(/*disk=*/true);
  const CompassSolver solver;
  SolverOptions options;
  options.max_evaluations = 200;
  const MultiStartResult r = RunMultiStart(problem, solver, options, 5, 2);
  ASSERT_EQ(r.starts.size(), 5u);
  for (size_t k = 0; k < r.starts.size(); ++k) {
    EXPECT_FALSE(BetterStart(r.starts[k], r.starts[r.best_start])) << k;
  }
  EXPECT_EQ(r.summary.best_x, r.starts[r.best_start].best_x);
  EXPECT_TRUE(r.summary.feasible);
}

TEST(Multistart, BestOfRule) {
  SolverSummary feasible_high, feasible_low, infeasible_low_violation, infeasible, none;
  feasible_high.best_x = feasible_low.best_x = infeasible_low_violation.best_x = infeasible.best_x =
      Eigen::VectorXd::Zero(1);
  feasible_high.feasible = feasible_low.feasible = true;
  feasible_high.best_objective = 2;
  feasible_low.best_objective = 1;
  infeasible_low_violation.best_objective = -5;
  infeasible_low_violation.best_violation = 0.1;
  infeasible.best_objective = -10;
  infeasible.best_violation = 0.2;
  EXPECT_TRUE(BetterStart(feasible_low, feasible_high));
  EXPECT_FALSE(BetterStart(feasible_high, feasible_low));
  EXPECT_TRUE(BetterStart(feasible_high, infeasible_low_violation));  // feasible first
  EXPECT_TRUE(BetterStart(infeasible_low_violation, infeasible));     // then violation
  EXPECT_TRUE(BetterStart(infeasible, none));                         // any point beats none
  EXPECT_FALSE(BetterStart(feasible_low, feasible_low));              // ties: earlier start
}

// A solver whose every start ends at the same objective: ties go to the lowest start index.
class ConstantSolver : public Solver {
 public:
  std::string name() const override { return "constant"; }
  std::vector<std::string> algorithms() const override { return {"constant"}; }
  SolverSummary Solve(const Problem&, const SolverOptions& options, const EvaluationObserver&,
                      const Eigen::VectorXd* x0) const override {
    SolverSummary s;
    s.status = TerminationStatus::kConverged;
    s.best_x = *x0;
    s.best_objective = options.seed >= 2 ? 1.0 : 3.0;  // starts 1 and 2 (seed 1) tie at 1.0
    s.feasible = true;
    s.evaluations = 1;
    return s;
  }
};

TEST(Multistart, TiesGoToTheLowerStartIndex) {
  const Rosenbrock problem;
  SolverOptions options;
  options.seed = 1;
  const MultiStartResult r = RunMultiStart(problem, ConstantSolver(), options, 4, 2);
  EXPECT_EQ(r.best_start, 1);
  EXPECT_EQ(r.summary.best_objective, 1.0);
  EXPECT_EQ(r.summary.evaluations, 4);
}

TEST(Multistart, StopFlagSkipsStartsAndReportsInterrupted) {
  const Rosenbrock problem;
  std::atomic<bool> stop{true};
  SolverOptions options;
  options.stop = &stop;
  const MultiStartResult r = RunMultiStart(problem, CompassSolver(), options, 3, 1);
  EXPECT_EQ(r.summary.status, TerminationStatus::kInterrupted);
  EXPECT_TRUE(r.history.empty());
}

#if TILTOPT_HAVE_NLOPT
TEST(Multistart, NloptCobylaIsThreadCountIndependent) {
  const Rosenbrock problem(/*disk=*/true);
  const auto solver = solvers::MakeNloptSolver();
  SolverOptions options;
  options.algorithm = "cobyla";
  options.max_evaluations = 400;
  options.seed = 3;
  const MultiStartResult one = RunMultiStart(problem, *solver, options, 3, 1);
  const MultiStartResult two = RunMultiStart(problem, *solver, options, 3, 2);
  ExpectSameResult(one, two);
  // The disk-constrained optimum 0.045674 (tests/support/analytic_problems.h), to 1e-3.
  EXPECT_NEAR(one.summary.best_objective, 0.045674, 1e-3);
  EXPECT_TRUE(one.summary.feasible);
}
#endif

}  // namespace
}  // namespace tiltopt::opt
