// The Ceres back-end on analytic least-squares problems with known optima.
#ifdef TILTOPT_HAVE_CERES

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "support/analytic_problems.h"
#include "tiltopt/opt/problem.h"
#include "tiltopt/solvers/solvers.h"

namespace tiltopt::solvers {
namespace {

using opt::TerminationStatus;
using testing::Rosenbrock;
using testing::StopRaisingRosenbrock;

// Tight tolerances so that convergence, not a tolerance, decides the accuracy checked.
opt::SolverOptions TightOptions(const std::string& algorithm) {
  opt::SolverOptions o;
  o.algorithm = algorithm;
  o.ftol_rel = 1e-14;
  o.xtol_rel = 1e-14;
  o.max_evaluations = 1000;
  return o;
}

// Rosenbrock's residuals that throw from the `throw_at`-th evaluation on (1-based).
class ThrowingRosenbrock : public Rosenbrock {
 public:
  explicit ThrowingRosenbrock(int throw_at) : throw_at_(throw_at) {}
  bool EvaluateResiduals(const Eigen::VectorXd& x, Eigen::VectorXd* r,
                         Eigen::MatrixXd* jacobian) const override {
    if (++calls_ >= throw_at_) throw std::runtime_error("simulation exploded");
    return Rosenbrock::EvaluateResiduals(x, r, jacobian);
  }

 private:
  int throw_at_;
  mutable std::atomic<int> calls_{0};
};

// Rosenbrock whose residual evaluation always fails (a simulation that diverges).
class FailingRosenbrock : public Rosenbrock {
 public:
  bool EvaluateResiduals(const Eigen::VectorXd&, Eigen::VectorXd*,
                         Eigen::MatrixXd*) const override {
    return false;
  }
};

// Rosenbrock without a least-squares form.
class NoResiduals : public Rosenbrock {
 public:
  int num_residuals() const override { return 0; }
};

// r = (10 (y - x), 1 - x) on [-5, 2] x [-10, 10]: minimum 0 at (1, 1), inside the box. From
// (2, 5) the gradient first pushes x out through its upper bound, and only once y has
// followed (y = 2) does it point back inside: x must be held at the bound, then released.
class LinearValley : public Rosenbrock {
 public:
  Eigen::VectorXd lower_bounds() const override { return testing::Vec({-5, -10}); }
  Eigen::VectorXd upper_bounds() const override { return testing::Vec({2, 10}); }
  Eigen::VectorXd initial_point() const override { return testing::Vec({2, 5}); }
  bool EvaluateResiduals(const Eigen::VectorXd& v, Eigen::VectorXd* r,
                         Eigen::MatrixXd* jacobian) const override {
    *r = testing::Vec({10 * (v[1] - v[0]), 1 - v[0]});
    if (jacobian) {
      *jacobian = Eigen::Matrix2d();
      *jacobian << -10, 10, -1, 0;
    }
    return true;
  }
};

// Rosenbrock's residuals, 20 ms each.
class SlowRosenbrock : public Rosenbrock {
 public:
  bool EvaluateResiduals(const Eigen::VectorXd& x, Eigen::VectorXd* r,
                         Eigen::MatrixXd* jacobian) const override {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    return Rosenbrock::EvaluateResiduals(x, r, jacobian);
  }
};

class CeresRosenbrock : public ::testing::TestWithParam<std::string> {};

TEST_P(CeresRosenbrock, ConvergesToTheMinimum) {
  Rosenbrock problem;
  const auto solver = MakeCeresSolver();
  const opt::SolverSummary s = solver->Solve(problem, TightOptions(GetParam()));
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  EXPECT_EQ(s.solver, "ceres");
  EXPECT_EQ(s.algorithm, GetParam());
  ASSERT_EQ(s.best_x.size(), 2);
  EXPECT_NEAR(s.best_x[0], 1.0, 1e-6);
  EXPECT_NEAR(s.best_x[1], 1.0, 1e-6);
  EXPECT_LT(s.best_objective, 1e-12);
  // 1/2 |r(-1.2, 1)|^2 = 1/2 (4.4^2 + 2.2^2).
  EXPECT_NEAR(s.initial_objective, 0.5 * (4.4 * 4.4 + 2.2 * 2.2), 1e-12);
  EXPECT_TRUE(s.feasible);
  EXPECT_GT(s.evaluations, 0);
  EXPECT_GT(s.gradient_evaluations, 0);
  EXPECT_LE(s.gradient_evaluations, s.evaluations);
  EXPECT_GT(s.iterations, 0);
  EXPECT_EQ(s.evaluations, problem.evaluations.load());
}

TEST_P(CeresRosenbrock, StopsAtTheActiveUpperBound) {
  Rosenbrock problem(false, 0.5);
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, TightOptions(GetParam()));
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  ASSERT_EQ(s.best_x.size(), 2);
  EXPECT_NEAR(s.best_x[0], 0.5, 1e-6);
  EXPECT_NEAR(s.best_x[1], 0.25, 1e-6);
  EXPECT_LE(s.best_x[0], 0.5);  // the bound holds exactly, not just approximately
  EXPECT_NEAR(s.best_objective, 0.5 * 0.25, 1e-8);
}

INSTANTIATE_TEST_SUITE_P(Algorithms, CeresRosenbrock,
                         ::testing::Values("levenberg_marquardt", "dogleg"));

TEST(Ceres, DefaultAlgorithmIsLevenbergMarquardt) {
  Rosenbrock problem;
  const auto solver = MakeCeresSolver();
  EXPECT_EQ(solver->name(), "ceres");
  EXPECT_EQ(solver->algorithms(), (std::vector<std::string>{"levenberg_marquardt", "dogleg"}));
  const opt::SolverSummary s = solver->Solve(problem, TightOptions(""));
  EXPECT_EQ(s.algorithm, "levenberg_marquardt");
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  ASSERT_EQ(s.best_x.size(), 2);
  EXPECT_NEAR(s.best_x[0], 1.0, 1e-6);  // Rosenbrock's minimum (1, 1), f = 0
  EXPECT_NEAR(s.best_x[1], 1.0, 1e-6);
  EXPECT_LT(s.best_objective, 1e-12);
}

TEST(Ceres, StartsFromTheGivenPoint) {
  Rosenbrock problem;
  const Eigen::VectorXd x0 = testing::Vec({0.9, 0.8});
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, TightOptions(""), nullptr, &x0);
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  EXPECT_NEAR(s.initial_objective, 0.5 * (0.01 + 0.01), 1e-12);  // r = (10 (0.8 - 0.81), 0.1)
  EXPECT_NEAR(s.best_x[0], 1.0, 1e-6);
}

TEST(Ceres, ProblemWithoutResidualsFails) {
  NoResiduals problem;
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, TightOptions(""));
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("no least-squares form"), std::string::npos) << s.message;
  EXPECT_EQ(problem.evaluations.load(), 0);
}

TEST(Ceres, UnknownAlgorithmFailsListingTheValidOnes) {
  Rosenbrock problem;
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, TightOptions("cobyla"));
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("cobyla"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("levenberg_marquardt, dogleg"), std::string::npos) << s.message;
  EXPECT_EQ(problem.evaluations.load(), 0);
}

TEST(Ceres, ConstraintsAreIgnoredButReportedAtTheBestPoint) {
  Rosenbrock problem(/*disk=*/true);
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, TightOptions(""));
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  EXPECT_NE(s.message.find("constraint(s) ignored"), std::string::npos) << s.message;
  EXPECT_NEAR(s.best_x[0], 1.0, 1e-6);  // the unconstrained minimum, outside the disk
  ASSERT_EQ(s.best_constraints.size(), 1);
  EXPECT_NEAR(s.best_constraints[0], 2.0, 1e-5);
  EXPECT_NEAR(s.best_violation, 1.0, 1e-5);
  EXPECT_FALSE(s.feasible);
}

TEST(Ceres, ObserverSeesEveryEvaluation) {
  Rosenbrock problem;
  int calls = 0, with_gradient = 0;
  double best = opt::kInfinity;
  const opt::EvaluationObserver observer = [&](const Eigen::VectorXd& x, const opt::Evaluation& e) {
    ++calls;
    if (e.objective_gradient.size() == 2) ++with_gradient;
    EXPECT_EQ(x.size(), 2);
    EXPECT_TRUE(e.ok);
    EXPECT_EQ(e.constraints.size(), 0);
    best = std::min(best, e.objective);
  };
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, TightOptions(""), observer);
  EXPECT_EQ(calls, s.evaluations);
  EXPECT_EQ(with_gradient, s.gradient_evaluations);
  EXPECT_EQ(best, s.best_objective);
}

TEST(Ceres, EvaluationLimit) {
  Rosenbrock problem;
  opt::SolverOptions o = TightOptions("");
  o.max_evaluations = 5;
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, o);
  EXPECT_EQ(s.status, TerminationStatus::kMaxEvaluations) << s.message;
  EXPECT_EQ(s.evaluations, 5);  // evaluations beyond the limit are refused, not just counted
  EXPECT_EQ(problem.evaluations.load(), 5);
  ASSERT_EQ(s.best_x.size(), 2);
  EXPECT_LT(s.best_objective, s.initial_objective);
}

TEST(Ceres, TimeLimit) {
  SlowRosenbrock problem;
  opt::SolverOptions o = TightOptions("");
  o.max_time_s = 0.1;
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, o);
  EXPECT_EQ(s.status, TerminationStatus::kMaxTime) << s.message;
  EXPECT_LT(s.wall_time_s, 1.0);
  ASSERT_EQ(s.best_x.size(), 2);
}

TEST(Ceres, ReleasesABoundThatStopsPushing) {
  LinearValley problem;
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, TightOptions(""));
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  ASSERT_EQ(s.best_x.size(), 2);
  EXPECT_NEAR(s.best_x[0], 1.0, 1e-6);
  EXPECT_NEAR(s.best_x[1], 1.0, 1e-6);
  EXPECT_LT(s.best_objective, 1e-12);
  EXPECT_NE(s.message.find("3 active-set round(s), held at bounds: none"), std::string::npos)
      << s.message;
}

TEST(Ceres, StopFlagRaisedInTheObserverInterrupts) {
  Rosenbrock problem;
  std::atomic<bool> stop{false};
  opt::SolverOptions o = TightOptions("");
  o.stop = &stop;
  int calls = 0;
  const opt::EvaluationObserver observer = [&](const Eigen::VectorXd&, const opt::Evaluation&) {
    if (++calls == 6) stop = true;
  };
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, o, observer);
  EXPECT_EQ(s.status, TerminationStatus::kInterrupted) << s.message;
  EXPECT_EQ(s.evaluations, 6);  // nothing is evaluated once the flag is up
  ASSERT_EQ(s.best_x.size(), 2);
  EXPECT_LT(s.best_objective, s.initial_objective);
  // The reported objective belongs to the reported point.
  Eigen::VectorXd r;
  ASSERT_TRUE(problem.EvaluateResiduals(s.best_x, &r, nullptr));
  EXPECT_DOUBLE_EQ(s.best_objective, 0.5 * r.squaredNorm());
}

// A stop raised during an evaluation (a signal while its simulations ran): that evaluation
// is dropped, neither the best point nor seen by the observer.
TEST(Ceres, AnEvaluationDuringWhichTheStopWasRaisedIsDropped) {
  std::atomic<bool> stop{false};
  StopRaisingRosenbrock problem(&stop, 6);
  opt::SolverOptions o = TightOptions("");
  o.stop = &stop;
  int seen = 0;
  const opt::SolverSummary s = MakeCeresSolver()->Solve(
      problem, o, [&](const Eigen::VectorXd&, const opt::Evaluation&) { ++seen; });
  EXPECT_EQ(s.status, TerminationStatus::kInterrupted) << s.message;
  EXPECT_EQ(s.evaluations, 6);
  EXPECT_EQ(seen, 5);
  EXPECT_GT(s.best_objective, 0.0);  // the dropped evaluation's residuals were all zero
}

TEST(Ceres, StopFlagRaisedBeforeTheSolveInterruptsAtOnce) {
  Rosenbrock problem;
  std::atomic<bool> stop{true};
  opt::SolverOptions o = TightOptions("");
  o.stop = &stop;
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, o);
  EXPECT_EQ(s.status, TerminationStatus::kInterrupted) << s.message;
  EXPECT_EQ(s.evaluations, 0);
  EXPECT_EQ(problem.evaluations.load(), 0);
}

TEST(Ceres, ThrowingEvaluationFailsWithoutCrashing) {
  for (int throw_at : {1, 7}) {
    SCOPED_TRACE(throw_at);
    ThrowingRosenbrock problem(throw_at);
    const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, TightOptions(""));
    EXPECT_EQ(s.status, TerminationStatus::kFailure) << s.message;
    EXPECT_NE(s.message.find("simulation exploded"), std::string::npos) << s.message;
    EXPECT_EQ(s.evaluations, throw_at - 1);  // the throwing call is not counted
    if (throw_at > 1) {
      ASSERT_EQ(s.best_x.size(), 2);  // the best point before the throw is kept
      EXPECT_LE(s.best_objective, s.initial_objective);
    }
  }
}

TEST(Ceres, ThrowingObserverFailsWithoutCrashing) {
  Rosenbrock problem;
  const opt::EvaluationObserver observer = [](const Eigen::VectorXd&, const opt::Evaluation&) {
    throw std::runtime_error("observer broke");
  };
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, TightOptions(""), observer);
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("observer broke"), std::string::npos) << s.message;
}

TEST(Ceres, InvalidBoundsFailQuietly) {
  // Bounds with lower > upper.
  class Crossed : public Rosenbrock {
   public:
    Eigen::VectorXd lower_bounds() const override { return testing::Vec({1, -3}); }
    Eigen::VectorXd upper_bounds() const override { return testing::Vec({0, 3}); }
  };
  Crossed problem;
  ::testing::internal::CaptureStderr();
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, TightOptions(""));
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("lower bound > upper bound"), std::string::npos) << s.message;
}

TEST(Ceres, WritesNothingToStderr) {
  // Failure paths inside Ceres (evaluation failed at the start) as well as a normal solve:
  // Ceres logs through glog, which must stay silent.
  ::testing::internal::CaptureStderr();
  Rosenbrock ok_problem;
  MakeCeresSolver()->Solve(ok_problem, TightOptions("dogleg"));
  ThrowingRosenbrock throwing(1);
  MakeCeresSolver()->Solve(throwing, TightOptions(""));
  ThrowingRosenbrock throwing_later(4);
  MakeCeresSolver()->Solve(throwing_later, TightOptions(""));
  FailingRosenbrock failing;
  const opt::SolverSummary s = MakeCeresSolver()->Solve(failing, TightOptions(""));
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("evaluation failed"), std::string::npos) << s.message;
  EXPECT_EQ(s.best_x.size(), 0);  // no point was ever evaluated successfully
}

TEST(Ceres, StartOutsideTheBoundsIsProjected) {
  Rosenbrock problem(false, 0.5);
  const Eigen::VectorXd x0 = testing::Vec({2.0, 1.0});
  const opt::SolverSummary s = MakeCeresSolver()->Solve(problem, TightOptions(""), nullptr, &x0);
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << s.message;
  EXPECT_NE(s.message.find("projected"), std::string::npos) << s.message;
  EXPECT_NEAR(s.best_x[0], 0.5, 1e-6);
  EXPECT_NEAR(s.best_x[1], 0.25, 1e-6);
}

TEST(Ceres, ConcurrentSolvesEqualSerialOnes) {
  const std::vector<std::string> algorithms = {"levenberg_marquardt", "dogleg"};
  const auto solver = MakeCeresSolver();  // one solver, shared by both threads
  Rosenbrock problem;                     // shared too: Problem must be thread-safe
  Rosenbrock bounded(false, 0.5);
  const opt::Problem* problems[] = {&problem, &bounded};

  std::vector<opt::SolverSummary> serial, parallel(4);
  for (int i = 0; i < 4; ++i) {
    serial.push_back(solver->Solve(*problems[i % 2], TightOptions(algorithms[i / 2])));
  }
  for (int round = 0; round < 3; ++round) {
    std::vector<std::thread> threads;
    for (int i = 0; i < 4; ++i) {
      threads.emplace_back([&, i] {
        parallel[i] = solver->Solve(*problems[i % 2], TightOptions(algorithms[i / 2]));
      });
    }
    for (std::thread& t : threads) t.join();
    for (int i = 0; i < 4; ++i) {
      SCOPED_TRACE(i);
      EXPECT_EQ(parallel[i].status, serial[i].status);
      EXPECT_EQ(parallel[i].best_x, serial[i].best_x);  // bit-identical
      EXPECT_EQ(parallel[i].best_objective, serial[i].best_objective);
      EXPECT_EQ(parallel[i].initial_objective, serial[i].initial_objective);
      EXPECT_EQ(parallel[i].evaluations, serial[i].evaluations);
      EXPECT_EQ(parallel[i].gradient_evaluations, serial[i].gradient_evaluations);
      EXPECT_EQ(parallel[i].iterations, serial[i].iterations);
    }
  }
}

}  // namespace
}  // namespace tiltopt::solvers

#endif  // TILTOPT_HAVE_CERES
