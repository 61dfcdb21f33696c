// Tests of the Ipopt back-end on problems with known optima.
#ifdef TILTOPT_HAVE_IPOPT

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <thread>
#include <vector>

#include "support/analytic_problems.h"
#include "support/test_util.h"
#include "tiltopt/solvers/solvers.h"

namespace tiltopt::solvers {
namespace {

using opt::TerminationStatus;
using testing::Hs071;
using testing::Rosenbrock;
using testing::StopRaisingRosenbrock;

opt::SolverOptions TightOptions() {
  opt::SolverOptions options;
  options.algorithm = "ipopt";
  options.ftol_rel = 1e-9;
  options.constraint_tol = 1e-8;
  options.max_evaluations = 1000;
  return options;
}

TEST(IpoptSolverTest, NameAndAlgorithms) {
  auto solver = MakeIpoptSolver();
  EXPECT_EQ(solver->name(), "ipopt");
  EXPECT_EQ(solver->algorithms(), std::vector<std::string>{"ipopt"});
}

TEST(IpoptSolverTest, Hs071ReachesKnownOptimum) {
  Hs071 problem;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(problem, TightOptions());
  ASSERT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  EXPECT_EQ(s.solver, "ipopt");
  ASSERT_EQ(s.best_x.size(), 4);
  for (int j = 0; j < 4; ++j) EXPECT_NEAR(s.best_x[j], testing::kHs071Optimum[j], 1e-5) << j;
  EXPECT_NEAR(s.best_objective, testing::kHs071Objective, 1e-6 * testing::kHs071Objective);
  EXPECT_TRUE(s.feasible);
  // Both constraints active: the product at its lower bound, the sphere equality.
  EXPECT_NEAR(s.best_constraints[0], 25.0, 1e-6);
  EXPECT_NEAR(s.best_constraints[1], 40.0, 1e-6);
  EXPECT_GT(s.iterations, 0);
  // f at the first evaluation: the start (1, 5, 5, 1) pushed into the box by Ipopt's
  // bound_push; it is infeasible, so below the optimum.
  EXPECT_NEAR(s.initial_objective, 16.0, 0.5);
}

TEST(IpoptSolverTest, DiskRosenbrockReachesKnownOptimum) {
  Rosenbrock problem(/*disk=*/true);
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(problem, TightOptions());
  ASSERT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  EXPECT_NEAR(s.best_x[0], 0.786415, 1e-5);
  EXPECT_NEAR(s.best_x[1], 0.617698, 1e-5);
  EXPECT_NEAR(s.best_objective, 0.045674, 1e-5);
  EXPECT_NEAR(s.best_constraints[0], 1.0, 1e-6);  // the disk constraint is active
  EXPECT_TRUE(s.feasible);
}

TEST(IpoptSolverTest, UnconstrainedRosenbrockReachesOneOne) {
  Rosenbrock problem;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(problem, TightOptions());
  ASSERT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  EXPECT_NEAR(s.best_x[0], 1.0, 1e-5);
  EXPECT_NEAR(s.best_x[1], 1.0, 1e-5);
  EXPECT_NEAR(s.initial_objective, 24.2, 1e-9);  // f(-1.2, 1), inside the bounds
}

TEST(IpoptSolverTest, StartPointArgumentIsUsedAndClippedIntoBounds) {
  Rosenbrock problem;
  const Eigen::VectorXd x0 = testing::Vec({10.0, 0.5});  // x beyond the upper bound 3
  bool first = true;
  Eigen::VectorXd first_x;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(
      problem, TightOptions(),
      [&](const Eigen::VectorXd& x, const opt::Evaluation&) {
        if (first) first_x = x;
        first = false;
      },
      &x0);
  ASSERT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  ASSERT_EQ(first_x.size(), 2);
  // Clipped to 3, then pushed slightly inside by Ipopt's bound_push.
  EXPECT_LE(first_x[0], 3.0);
  EXPECT_GT(first_x[0], 2.9);
  EXPECT_EQ(first_x[1], 0.5);
  EXPECT_NEAR(s.best_x[0], 1.0, 1e-5);
}

TEST(IpoptSolverTest, StopFlagRaisedByObserverInterrupts) {
  Rosenbrock problem(/*disk=*/true);
  std::atomic<bool> stop{false};
  opt::SolverOptions options = TightOptions();
  options.stop = &stop;
  int seen = 0;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(
      problem, options, [&](const Eigen::VectorXd&, const opt::Evaluation&) {
        if (++seen == 5) stop = true;
      });
  EXPECT_EQ(s.status, TerminationStatus::kInterrupted) << s.message;
  EXPECT_EQ(s.evaluations, 5);  // no evaluation after the flag went up
  EXPECT_EQ(seen, 5);
  ASSERT_EQ(s.best_x.size(), 2);
  EXPECT_TRUE(std::isfinite(s.best_objective));
}

// A stop raised during an evaluation (a signal while its simulations ran): that evaluation
// is dropped, neither the best point nor seen by the observer.
TEST(IpoptSolverTest, AnEvaluationDuringWhichTheStopWasRaisedIsDropped) {
  std::atomic<bool> stop{false};
  StopRaisingRosenbrock problem(&stop, 6, /*disk=*/true);
  opt::SolverOptions options = TightOptions();
  options.stop = &stop;
  int seen = 0;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(
      problem, options, [&](const Eigen::VectorXd&, const opt::Evaluation&) { ++seen; });
  EXPECT_EQ(s.status, TerminationStatus::kInterrupted) << s.message;
  EXPECT_EQ(s.evaluations, 6);
  EXPECT_EQ(seen, 5);
  EXPECT_NE(s.best_objective, -1e9);
  EXPECT_TRUE(std::isfinite(s.best_objective));
}

TEST(IpoptSolverTest, StopFlagRaisedBeforeSolveEvaluatesNothing) {
  Rosenbrock problem;
  std::atomic<bool> stop{true};
  opt::SolverOptions options = TightOptions();
  options.stop = &stop;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(problem, options);
  EXPECT_EQ(s.status, TerminationStatus::kInterrupted) << s.message;
  EXPECT_EQ(s.evaluations, 0);
}

TEST(IpoptSolverTest, EvaluationLimit) {
  Rosenbrock problem;
  opt::SolverOptions options = TightOptions();
  options.max_evaluations = 12;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(problem, options);
  EXPECT_EQ(s.status, TerminationStatus::kMaxEvaluations) << s.message;
  EXPECT_EQ(s.evaluations, 12);  // never more: evaluations past the limit are refused
  EXPECT_EQ(problem.evaluations.load(), s.evaluations);
  ASSERT_EQ(s.best_x.size(), 2);
  EXPECT_LE(s.best_objective, s.initial_objective);
}

// Ipopt's acceptable-level termination (the acceptable_* options). With tol = ftol_rel =
// 1e-30, far below double rounding, Rosenbrock's "desired" test never passes, so Ipopt can
// only end through the acceptable heuristic (or give up). Ipopt's documented rule
// (IpOptErrorConvCheck.cpp): it stops after acceptable_iter successive iterates that meet
// every acceptable tolerance, and the check does not change the iterates. So a stricter
// acceptable tolerance never stops earlier, and with acceptable_iter = 0 (the heuristic
// off) it cannot end at the acceptable level at all. The objective bounds follow from
// f - f* ~ |grad f|^2 / (2 lambda_min) near (1, 1), lambda_min = 0.4 the smallest
// eigenvalue of Rosenbrock's Hessian there.
TEST(IpoptSolverTest, AcceptableLevelIsItsOwnStatusAndFollowsTheOptions) {
  opt::SolverOptions options = TightOptions();
  options.ftol_rel = 1e-30;
  options.max_evaluations = 300;
  options.acceptable_tol = 1e-2;
  options.acceptable_iter = 2;
  const auto solve = [](const opt::SolverOptions& o) {
    Rosenbrock problem;
    return MakeIpoptSolver()->Solve(problem, o);
  };
  const opt::SolverSummary loose = solve(options);
  ASSERT_EQ(loose.status, TerminationStatus::kAcceptable) << loose.message;
  EXPECT_EQ(loose.message, "Solved_To_Acceptable_Level");
  EXPECT_STREQ(opt::TerminationStatusName(loose.status), "converged_acceptable");
  // A scaled optimality error of 1e-2 (the objective is scaled by Ipopt's gradient-based
  // scaling, 100 / 215.6 at the start): |grad f| <= 2.2e-2, f <= 6e-4; 1e-3 allowed.
  EXPECT_LE(loose.best_objective, 1e-3);

  // A stricter acceptable tolerance stops later, still at the acceptable level: the unscaled
  // dual infeasibility below 1e-8 as well (f <= 1.3e-16; 1e-12 allowed), or the relative
  // objective change below 1e-12.
  const auto stricter = [&](double opt::SolverOptions::*tolerance, double value) {
    opt::SolverOptions o = options;
    o.*tolerance = value;
    const opt::SolverSummary s = solve(o);
    EXPECT_EQ(s.status, TerminationStatus::kAcceptable) << s.message;
    EXPECT_GT(s.evaluations, loose.evaluations);
    return s;
  };
  EXPECT_LE(stricter(&opt::SolverOptions::acceptable_dual_inf_tol, 1e-8).best_objective, 1e-12);
  stricter(&opt::SolverOptions::acceptable_obj_change_tol, 1e-12);

  opt::SolverOptions off = options;
  off.acceptable_iter = 0;
  const opt::SolverSummary never = solve(off);
  EXPECT_NE(never.status, TerminationStatus::kAcceptable) << never.message;
  EXPECT_GT(never.evaluations, loose.evaluations);
}

TEST(IpoptSolverTest, InvalidAcceptableOptionFails) {
  Rosenbrock problem;
  opt::SolverOptions options = TightOptions();
  options.acceptable_tol = -1;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(problem, options);
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("acceptable_tol = -1"), std::string::npos) << s.message;
  EXPECT_EQ(problem.evaluations.load(), 0);
}

TEST(IpoptSolverTest, TimeLimit) {
  // A slow problem: every evaluation takes 20 ms, the limit is 0.1 s.
  class SlowRosenbrock : public Rosenbrock {
   public:
    opt::Evaluation Evaluate(const Eigen::VectorXd& x, bool gradients) const override {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      return Rosenbrock::Evaluate(x, gradients);
    }
  } problem;
  opt::SolverOptions options = TightOptions();
  options.max_time_s = 0.1;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(problem, options);
  EXPECT_EQ(s.status, TerminationStatus::kMaxTime) << s.message;
  EXPECT_LE(s.evaluations, 6);
  EXPECT_LT(s.wall_time_s, 1.0);
  EXPECT_EQ(s.best_x.size(), 2);
}

TEST(IpoptSolverTest, ProblemWithoutGradientsFails) {
  class NoGradients : public Rosenbrock {
   public:
    bool has_gradients() const override { return false; }
  } problem;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(problem, TightOptions());
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("gradients"), std::string::npos) << s.message;
  EXPECT_EQ(s.evaluations, 0);
}

TEST(IpoptSolverTest, UnknownAlgorithmFailsListingValidNames) {
  Rosenbrock problem;
  opt::SolverOptions options = TightOptions();
  options.algorithm = "slsqp";
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(problem, options);
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("slsqp"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("ipopt"), std::string::npos) << s.message;
  options.algorithm = "";  // empty: the default
  EXPECT_EQ(MakeIpoptSolver()->Solve(problem, options).status, TerminationStatus::kConverged);
}

// Evaluate() throws after a few calls (the contract says it must not; the adapter must
// still not let the exception through Ipopt).
class ThrowingRosenbrock : public Rosenbrock {
 public:
  explicit ThrowingRosenbrock(int throw_at) : throw_at_(throw_at) {}
  opt::Evaluation Evaluate(const Eigen::VectorXd& x, bool gradients) const override {
    if (evaluations.load() + 1 >= throw_at_) {
      ++evaluations;
      throw std::runtime_error("simulation exploded");
    }
    return Rosenbrock::Evaluate(x, gradients);
  }

 private:
  int throw_at_;
};

TEST(IpoptSolverTest, ThrowingEvaluateFailsWithMessage) {
  for (int throw_at : {1, 4}) {
    ThrowingRosenbrock problem(throw_at);
    const opt::SolverSummary s = MakeIpoptSolver()->Solve(problem, TightOptions());
    EXPECT_EQ(s.status, TerminationStatus::kFailure) << throw_at;
    EXPECT_NE(s.message.find("simulation exploded"), std::string::npos) << s.message;
    EXPECT_EQ(s.evaluations, throw_at);  // nothing evaluated after the exception
    EXPECT_EQ(s.best_x.size() > 0, throw_at > 1);
  }
}

TEST(IpoptSolverTest, ThrowingObserverFailsWithMessage) {
  Rosenbrock problem;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(
      problem, TightOptions(), [](const Eigen::VectorXd&, const opt::Evaluation& e) {
        if (e.objective < 10) throw std::runtime_error("observer failed");
      });
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("observer failed"), std::string::npos) << s.message;
}

// Non-finite values at trial points make Ipopt back off; a failed evaluation with finite
// penalties is passed through.
TEST(IpoptSolverTest, NonFiniteAndFailedEvaluationsAreSurvived) {
  class Guarded : public Rosenbrock {
   public:
    opt::Evaluation Evaluate(const Eigen::VectorXd& x, bool gradients) const override {
      opt::Evaluation e = Rosenbrock::Evaluate(x, gradients);
      if (x[0] > 2.5) {  // "diverged": NaN (Ipopt's first trial step from (-1.2, 1) lands here)
        e.objective = std::nan("");
        e.ok = false;
      } else if (x[0] < -1.25) {  // "failed" with a finite penalty (and its gradient)
        e.objective += 1e3;
        e.ok = false;
      }
      return e;
    }
  } problem;
  int non_finite = 0;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(
      problem, TightOptions(), [&](const Eigen::VectorXd&, const opt::Evaluation& e) {
        if (!std::isfinite(e.objective)) ++non_finite;
      });
  ASSERT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  EXPECT_GE(non_finite, 1);
  EXPECT_NEAR(s.best_x[0], 1.0, 1e-5);
  EXPECT_NEAR(s.best_x[1], 1.0, 1e-5);
}

TEST(IpoptSolverTest, NonFiniteStartFails) {
  class NanEverywhere : public Rosenbrock {
   public:
    opt::Evaluation Evaluate(const Eigen::VectorXd& x, bool gradients) const override {
      opt::Evaluation e = Rosenbrock::Evaluate(x, gradients);
      e.objective = std::nan("");
      return e;
    }
  } problem;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(problem, TightOptions());
  EXPECT_EQ(s.status, TerminationStatus::kFailure) << s.message;
  EXPECT_EQ(s.evaluations, 1);
}

TEST(IpoptSolverTest, EachPointIsEvaluatedOnce) {
  Hs071 problem;
  int observed = 0;
  const opt::SolverSummary s = MakeIpoptSolver()->Solve(
      problem, TightOptions(), [&](const Eigen::VectorXd&, const opt::Evaluation&) { ++observed; });
  ASSERT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  EXPECT_EQ(problem.evaluations.load(), s.evaluations);
  EXPECT_EQ(observed, s.evaluations);
  EXPECT_EQ(s.gradient_evaluations, s.evaluations);
  // f, grad f, g and dg/dx are all needed at every iterate: without the cache that would be
  // at least 4 evaluations per iteration.
  EXPECT_LT(s.evaluations, 2 * (s.iterations + 1));
}

TEST(IpoptSolverTest, DeterministicAndIgnoresIpoptOptFile) {
  Hs071 problem;
  const opt::SolverSummary a = MakeIpoptSolver()->Solve(problem, TightOptions());
  // An ipopt.opt in the working directory would change the result if it were read. (Each
  // TEST runs in its own process under ctest, so changing directory is harmless.)
  testing::TempDir dir("tiltopt-ipopt");
  ASSERT_TRUE(testing::WriteFile(dir.Path("ipopt.opt"), "max_iter 1\ntol 0.5\n"));
  char cwd[4096];
  ASSERT_NE(getcwd(cwd, sizeof cwd), nullptr);
  ASSERT_EQ(chdir(dir.path().c_str()), 0);
  const opt::SolverSummary b = MakeIpoptSolver()->Solve(problem, TightOptions());
  ASSERT_EQ(chdir(cwd), 0);
  EXPECT_EQ(b.status, TerminationStatus::kConverged) << b.message;
  EXPECT_EQ(a.best_x, b.best_x);
  EXPECT_EQ(a.evaluations, b.evaluations);
  EXPECT_EQ(a.iterations, b.iterations);
}

struct RunResult {
  TerminationStatus status;
  Eigen::VectorXd best_x;
  double best_objective;
  int evaluations;
  int iterations;
};

RunResult RunOnce(int which) {
  opt::SolverOptions options = TightOptions();
  opt::SolverSummary s;
  if (which % 3 == 0) {
    Hs071 problem;
    s = MakeIpoptSolver()->Solve(problem, options);
  } else {
    Rosenbrock problem(/*disk=*/which % 3 == 1);
    s = MakeIpoptSolver()->Solve(problem, options);
  }
  return {s.status, s.best_x, s.best_objective, s.evaluations, s.iterations};
}

// Multi-start runs Solve() in several threads at once: separate IpoptApplication and MUMPS
// instances must neither crash nor influence each other.
TEST(IpoptSolverTest, ConcurrentSolvesMatchSerial) {
  constexpr int kRuns = 24;
  constexpr int kThreads = 4;
  std::vector<RunResult> serial;
  for (int i = 0; i < kRuns; ++i) serial.push_back(RunOnce(i));
  std::vector<RunResult> parallel(kRuns);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([t, &parallel] {
      for (int i = t; i < kRuns; i += kThreads) parallel[i] = RunOnce(i);
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (int i = 0; i < kRuns; ++i) {
    EXPECT_EQ(serial[i].status, TerminationStatus::kConverged) << i;
    EXPECT_EQ(parallel[i].status, serial[i].status) << i;
    EXPECT_EQ(parallel[i].best_x, serial[i].best_x) << i;
    EXPECT_EQ(parallel[i].best_objective, serial[i].best_objective) << i;
    EXPECT_EQ(parallel[i].evaluations, serial[i].evaluations) << i;
    EXPECT_EQ(parallel[i].iterations, serial[i].iterations) << i;
  }
}

}  // namespace
}  // namespace tiltopt::solvers

#endif  // TILTOPT_HAVE_IPOPT
