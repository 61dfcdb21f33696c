// Tests of the NLopt back-end on analytic problems with known optima.
#ifdef TILTOPT_HAVE_NLOPT

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "support/analytic_problems.h"
#include "tiltopt/opt/problem.h"
#include "tiltopt/solvers/solvers.h"

namespace tiltopt::solvers {
namespace {

using opt::TerminationStatus;
using testing::Hs071;
using testing::kHs071Objective;
using testing::kHs071Optimum;
using testing::Rosenbrock;
using testing::StopRaisingRosenbrock;

const Eigen::Vector2d kRosenbrockOptimum(1.0, 1.0);
const Eigen::Vector2d kDiskOptimum(0.786415, 0.617698);

// Options for the convergence tests: tight x tolerance so that the solvers stop well below
// the asserted accuracy (Rosenbrock's valley is flat, so a loose ftol alone would stop
// early), and a budget large enough that none of them hits max_evaluations.
opt::SolverOptions Options(const std::string& algorithm, int max_evaluations = 20000) {
  opt::SolverOptions o;
  o.algorithm = algorithm;
  o.ftol_rel = 0.0;
  o.xtol_rel = 1e-10;
  o.constraint_tol = 1e-8;
  o.max_evaluations = max_evaluations;
  return o;
}

opt::SolverSummary Solve(const opt::Problem& p, const opt::SolverOptions& o,
                         const opt::EvaluationObserver& observer = nullptr) {
  return MakeNloptSolver()->Solve(p, o, observer);
}

std::string Describe(const opt::SolverSummary& s) {
  std::string out = s.algorithm + ": " + opt::TerminationStatusName(s.status) + " (" + s.message +
                    "), evals " + std::to_string(s.evaluations);
  if (s.best_x.size() > 0) {
    out += ", x =";
    for (Eigen::Index i = 0; i < s.best_x.size(); ++i) out += " " + std::to_string(s.best_x[i]);
  }
  return out;
}

// Forwards to another problem, with knobs for the failure cases.
class Wrapped : public opt::Problem {
 public:
  explicit Wrapped(const opt::Problem& inner) : inner_(inner) {}
  int num_variables() const override { return inner_.num_variables(); }
  int num_constraints() const override { return inner_.num_constraints(); }
  std::vector<std::string> variable_names() const override { return inner_.variable_names(); }
  std::vector<std::string> constraint_names() const override { return inner_.constraint_names(); }
  Eigen::VectorXd lower_bounds() const override {
    return lower_.size() ? lower_ : inner_.lower_bounds();
  }
  Eigen::VectorXd upper_bounds() const override {
    return upper_.size() ? upper_ : inner_.upper_bounds();
  }
  Eigen::VectorXd constraint_lower_bounds() const override {
    return inner_.constraint_lower_bounds();
  }
  Eigen::VectorXd constraint_upper_bounds() const override {
    return inner_.constraint_upper_bounds();
  }
  Eigen::VectorXd initial_point() const override { return inner_.initial_point(); }
  bool has_gradients() const override { return gradients_ && inner_.has_gradients(); }
  opt::Evaluation Evaluate(const Eigen::VectorXd& x, bool gradients) const override {
    if (++calls_ > throw_after_ && throw_after_ >= 0) throw std::runtime_error("model blew up");
    opt::Evaluation e = inner_.Evaluate(x, gradients);
    if (nan_above_ && x[0] > *nan_above_) {
      e.objective = std::nan("");
      e.ok = false;
      e.status = "diverged";
    }
    return e;
  }

  Eigen::VectorXd lower_, upper_;  // empty: the inner problem's
  bool gradients_ = true;
  int throw_after_ = -1;  // throw from the (throw_after_ + 1)-th evaluation on; -1: never
  const double* nan_above_ = nullptr;
  mutable std::atomic<int> calls_{0};  // atomic: the threaded test shares one problem

 private:
  const opt::Problem& inner_;
};

// Test names from the algorithm (the default would print pointers, which change per build).
struct AlgorithmName {
  std::string operator()(const ::testing::TestParamInfo<std::string>& info) const {
    return info.param;
  }
  std::string operator()(
      const ::testing::TestParamInfo<std::pair<std::string, std::string>>& info) const {
    return info.param.first;
  }
};

// ---- local, unconstrained

class NloptUnconstrainedTest : public ::testing::TestWithParam<std::string> {};

TEST_P(NloptUnconstrainedTest, RosenbrockReachesOneOne) {
  Rosenbrock p;
  const opt::SolverSummary s = Solve(p, Options(GetParam()));
  EXPECT_EQ(s.solver, "nlopt");
  EXPECT_EQ(s.algorithm, GetParam());
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << Describe(s);
  ASSERT_EQ(s.best_x.size(), 2) << Describe(s);
  // xtol_rel 1e-10 leaves the iterate far closer than 1e-4; the margin covers the flat
  // valley, where a tiny f change corresponds to a larger x change.
  EXPECT_LT((s.best_x - kRosenbrockOptimum).norm(), 1e-4) << Describe(s);
  EXPECT_TRUE(s.feasible);
  EXPECT_NEAR(s.initial_objective, 24.2, 1e-12);  // f(-1.2, 1)
  EXPECT_EQ(s.evaluations, p.evaluations.load());
  EXPECT_EQ(s.iterations, s.evaluations);
  EXPECT_GT(s.wall_time_s, 0.0);
}

INSTANTIATE_TEST_SUITE_P(Local, NloptUnconstrainedTest,
                         ::testing::Values<std::string>("bobyqa", "sbplx", "neldermead", "slsqp",
                                                        "mma"),
                         AlgorithmName());

TEST(NloptSolverTest, GradientAlgorithmsCountGradientEvaluations) {
  Rosenbrock p;
  const opt::SolverSummary slsqp = Solve(p, Options("slsqp"));
  EXPECT_GT(slsqp.gradient_evaluations, 0);
  EXPECT_LE(slsqp.gradient_evaluations, slsqp.evaluations);
  ASSERT_EQ(slsqp.best_x.size(), 2);
  EXPECT_LT((slsqp.best_x - kRosenbrockOptimum).norm(), 1e-4) << Describe(slsqp);
  const opt::SolverSummary bobyqa = Solve(p, Options("bobyqa"));
  EXPECT_EQ(bobyqa.gradient_evaluations, 0);
  ASSERT_EQ(bobyqa.best_x.size(), 2);
  EXPECT_LT((bobyqa.best_x - kRosenbrockOptimum).norm(), 1e-4) << Describe(bobyqa);
}

// ---- local, constrained

class NloptDiskTest : public ::testing::TestWithParam<std::pair<std::string, std::string>> {};

TEST_P(NloptDiskTest, RosenbrockOnTheDisk) {
  Rosenbrock p(/*disk=*/true);
  const opt::SolverSummary s = Solve(p, Options(GetParam().first));
  EXPECT_EQ(s.algorithm, GetParam().second);
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << Describe(s);
  ASSERT_EQ(s.best_x.size(), 2) << Describe(s);
  EXPECT_LT((s.best_x - kDiskOptimum).norm(), 1e-3) << Describe(s);
  ASSERT_EQ(s.best_constraints.size(), 1);
  EXPECT_LT(std::abs(s.best_constraints[0] - 1.0), 1e-4) << Describe(s);  // active
  EXPECT_TRUE(s.feasible);
  EXPECT_NEAR(s.best_objective, 0.045674, 1e-5);
}

INSTANTIATE_TEST_SUITE_P(Local, NloptDiskTest,
                         ::testing::Values(std::pair<std::string, std::string>("cobyla", "cobyla"),
                                           std::pair<std::string, std::string>("slsqp", "slsqp"),
                                           std::pair<std::string, std::string>("bobyqa",
                                                                               "auglag+bobyqa")),
                         AlgorithmName());

class NloptHs071Test : public ::testing::TestWithParam<std::pair<std::string, std::string>> {};

TEST_P(NloptHs071Test, ReachesTheOptimum) {
  Hs071 p;
  opt::SolverOptions o = Options(GetParam().first);
  // AUGLAG_EQ's outer iterations keep nudging x by ~1e-10 relative as the multiplier
  // settles, so xtol 1e-10 is never met there; 1e-8 still lands within ~1e-7 of the optimum.
  if (GetParam().first == "mma") o.xtol_rel = 1e-8;
  const opt::SolverSummary s = Solve(p, o);
  EXPECT_EQ(s.algorithm, GetParam().second);
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << Describe(s);
  ASSERT_EQ(s.best_x.size(), 4) << Describe(s);
  EXPECT_LT((s.best_x - kHs071Optimum).norm(), 1e-3) << Describe(s);
  EXPECT_LT(std::abs(s.best_objective - kHs071Objective) / kHs071Objective, 1e-4);
  EXPECT_TRUE(s.feasible) << s.best_violation;
  EXPECT_EQ(s.evaluations, p.evaluations.load());
}

// MMA has inequalities natively; the equality goes through AUGLAG_EQ.
INSTANTIATE_TEST_SUITE_P(Local, NloptHs071Test,
                         ::testing::Values(std::pair<std::string, std::string>("slsqp", "slsqp"),
                                           std::pair<std::string, std::string>("cobyla", "cobyla"),
                                           std::pair<std::string, std::string>("mma",
                                                                               "auglag_eq+mma")),
                         AlgorithmName());

// ---- global

// Rosenbrock in [-2, 2]^2 (the problem's own box is [-3, 3]^2).
class BoxedRosenbrock : public Wrapped {
 public:
  explicit BoxedRosenbrock(const opt::Problem& inner) : Wrapped(inner) {
    lower_ = testing::Vec({-2, -2});
    upper_ = testing::Vec({2, 2});
  }
};

TEST(NloptSolverTest, DirectLFindsRosenbrockMinimum) {
  Rosenbrock inner;
  BoxedRosenbrock p(inner);
  opt::SolverOptions o = Options("direct_l", 20000);
  o.xtol_rel = 0.0;  // DIRECT's own x test would stop on the first tiny rectangle
  const opt::SolverSummary s = Solve(p, o);
  ASSERT_EQ(s.best_x.size(), 2) << Describe(s);
  EXPECT_NE(s.status, TerminationStatus::kFailure) << Describe(s);
  EXPECT_LT((s.best_x - kRosenbrockOptimum).norm(), 1e-2) << Describe(s);
  EXPECT_LE(s.evaluations, 20001);
}

TEST(NloptSolverTest, Crs2IsReproducibleForASeed) {
  Rosenbrock inner;
  BoxedRosenbrock p(inner);
  opt::SolverOptions o = Options("crs2", 20000);
  o.xtol_rel = 1e-8;
  o.seed = 42;
  const opt::SolverSummary a = Solve(p, o);
  const opt::SolverSummary b = Solve(p, o);
  ASSERT_EQ(a.best_x.size(), 2) << Describe(a);
  EXPECT_NE(a.status, TerminationStatus::kFailure) << Describe(a);
  EXPECT_LT((a.best_x - kRosenbrockOptimum).norm(), 1e-2) << Describe(a);
  // Bit-identical, not merely close.
  EXPECT_EQ(a.best_x, b.best_x);
  EXPECT_EQ(a.best_objective, b.best_objective);
  EXPECT_EQ(a.evaluations, b.evaluations);
  EXPECT_EQ(a.status, b.status);
}

TEST(NloptSolverTest, Crs2SeedsStayReproducibleAcrossThreads) {
  // NLopt's RNG may be process-global; the adapter serializes seeded stochastic solves, so
  // two concurrent solves with different seeds give exactly their sequential results.
  Rosenbrock inner;
  BoxedRosenbrock p(inner);
  auto options = [](uint64_t seed) {
    opt::SolverOptions o = Options("crs2", 20000);
    o.xtol_rel = 1e-8;
    o.seed = seed;
    return o;
  };
  const opt::SolverSummary a = Solve(p, options(42)), b = Solve(p, options(43));
  opt::SolverSummary ta, tb;
  std::thread t1([&] { ta = Solve(p, options(42)); });
  std::thread t2([&] { tb = Solve(p, options(43)); });
  t1.join();
  t2.join();
  EXPECT_EQ(ta.best_x, a.best_x);
  EXPECT_EQ(ta.evaluations, a.evaluations);
  EXPECT_EQ(tb.best_x, b.best_x);
  EXPECT_EQ(tb.evaluations, b.evaluations);
}

TEST(NloptSolverTest, MlslWithSlsqpFindsRosenbrockMinimum) {
  Rosenbrock p;
  opt::SolverOptions o = Options("mlsl", 3000);
  o.local_algorithm = "slsqp";
  const opt::SolverSummary s = Solve(p, o);
  EXPECT_EQ(s.algorithm, "mlsl+slsqp");
  ASSERT_EQ(s.best_x.size(), 2) << Describe(s);
  EXPECT_NE(s.status, TerminationStatus::kFailure) << Describe(s);
  EXPECT_LT((s.best_x - kRosenbrockOptimum).norm(), 1e-4) << Describe(s);
  EXPECT_GT(s.gradient_evaluations, 0);
}

TEST(NloptSolverTest, MlslDefaultsToCobylaWithoutGradients) {
  Rosenbrock inner;
  Wrapped p(inner);
  p.gradients_ = false;
  // COBYLA crawls along Rosenbrock's valley: 500 evaluations leave MLSL+COBYLA at
  // (-0.84, 0.72), f = 3.4; 3000 bring it into the valley near the minimum f = 0 at (1, 1)
  // (measured f = 2.5e-3 at (0.95, 0.91)), which f < 1e-2 asserts.
  opt::SolverOptions o = Options("mlsl", 3000);
  const opt::SolverSummary s = Solve(p, o);
  EXPECT_EQ(s.algorithm, "mlsl+cobyla") << Describe(s);
  EXPECT_NE(s.status, TerminationStatus::kFailure) << Describe(s);
  EXPECT_EQ(s.gradient_evaluations, 0);
  ASSERT_EQ(s.best_x.size(), 2) << Describe(s);
  EXPECT_LT(s.best_objective, 1e-2) << Describe(s);
}

TEST(NloptSolverTest, IsresOnTheDiskIsFeasibleAndGood) {
  Rosenbrock p(/*disk=*/true);
  opt::SolverOptions o = Options("isres", 20000);
  o.constraint_tol = 1e-6;
  o.seed = 7;
  const opt::SolverSummary s = Solve(p, o);
  EXPECT_EQ(s.algorithm, "isres");
  ASSERT_EQ(s.best_x.size(), 2) << Describe(s);
  EXPECT_TRUE(s.feasible) << Describe(s);
  EXPECT_LT(s.best_objective, 0.05) << Describe(s);
  EXPECT_NE(s.status, TerminationStatus::kFailure) << Describe(s);
}

TEST(NloptSolverTest, GlobalAlgorithmsNeedFiniteBounds) {
  Rosenbrock inner;
  Wrapped p(inner);
  p.lower_ = testing::Vec({-opt::kInfinity, -3});
  p.upper_ = testing::Vec({3, 3});
  const opt::SolverSummary s = Solve(p, Options("direct"));
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("finite bounds"), std::string::npos) << s.message;
  EXPECT_EQ(p.calls_, 0);
}

// ---- stopping

TEST(NloptSolverTest, StopFlagInterruptsAndKeepsTheBestPoint) {
  Rosenbrock p;
  std::atomic<bool> stop{false};
  opt::SolverOptions o = Options("bobyqa");
  o.stop = &stop;
  int seen = 0;
  const opt::SolverSummary s = Solve(p, o, [&](const Eigen::VectorXd&, const opt::Evaluation&) {
    if (++seen == 10) stop = true;
  });
  EXPECT_EQ(s.status, TerminationStatus::kInterrupted) << Describe(s);
  EXPECT_EQ(s.evaluations, 10);
  EXPECT_EQ(seen, 10);
  ASSERT_EQ(s.best_x.size(), 2);
  EXPECT_LE(s.best_objective, s.initial_objective);
  EXPECT_TRUE(std::isfinite(s.best_objective));
}

// A stop raised during an evaluation (a signal while its simulations ran): that evaluation
// is dropped, whether it is the start point's (the first) or a later one.
TEST(NloptSolverTest, AnEvaluationDuringWhichTheStopWasRaisedIsDropped) {
  for (const int raise_at : {1, 8}) {
    SCOPED_TRACE(raise_at);
    std::atomic<bool> stop{false};
    StopRaisingRosenbrock p(&stop, raise_at);
    opt::SolverOptions o = Options("bobyqa");
    o.stop = &stop;
    int seen = 0;
    const opt::SolverSummary s =
        Solve(p, o, [&](const Eigen::VectorXd&, const opt::Evaluation&) { ++seen; });
    EXPECT_EQ(s.status, TerminationStatus::kInterrupted) << Describe(s);
    EXPECT_EQ(s.evaluations, raise_at);
    EXPECT_EQ(seen, raise_at - 1);
    EXPECT_NE(s.best_objective, -1e9);
    if (raise_at == 1) {
      EXPECT_TRUE(std::isnan(s.initial_objective));
    }
  }
}

TEST(NloptSolverTest, StopFlagInterruptsAuglag) {
  // The stop must reach AUGLAG's subsidiary optimizer too.
  Rosenbrock p(/*disk=*/true);
  std::atomic<bool> stop{false};
  opt::SolverOptions o = Options("bobyqa");
  o.stop = &stop;
  int seen = 0;
  const opt::SolverSummary s = Solve(p, o, [&](const Eigen::VectorXd&, const opt::Evaluation&) {
    if (++seen == 25) stop = true;
  });
  EXPECT_EQ(s.algorithm, "auglag+bobyqa");
  EXPECT_EQ(s.status, TerminationStatus::kInterrupted) << Describe(s);
  EXPECT_EQ(s.evaluations, 25);
  EXPECT_EQ(s.best_x.size(), 2);
}

TEST(NloptSolverTest, MaxEvaluations) {
  Rosenbrock p;
  opt::SolverOptions o = Options("neldermead", 50);
  const opt::SolverSummary s = Solve(p, o);
  EXPECT_EQ(s.status, TerminationStatus::kMaxEvaluations) << Describe(s);
  // 50 for NLopt; the start point is evaluated first and is NLopt's first point too (a
  // cache hit), so at most one more.
  EXPECT_GE(s.evaluations, 50);
  EXPECT_LE(s.evaluations, 51);
  EXPECT_EQ(s.best_x.size(), 2);
  EXPECT_LT(s.best_objective, s.initial_objective);
}

TEST(NloptSolverTest, TimeLimit) {
  Rosenbrock inner;
  BoxedRosenbrock p(inner);
  opt::SolverOptions o = Options("crs2", 0);  // no evaluation limit
  o.ftol_rel = o.xtol_rel = 0.0;
  o.max_time_s = 0.05;
  const opt::SolverSummary s = Solve(p, o);
  EXPECT_EQ(s.status, TerminationStatus::kMaxTime) << Describe(s);
  EXPECT_LT(s.wall_time_s, 5.0);
}

// ---- failures: reported, never thrown

TEST(NloptSolverTest, UnknownAlgorithmListsValidNames) {
  Rosenbrock p;
  opt::SolverSummary s;
  EXPECT_NO_THROW(s = Solve(p, Options("lbfgs-ish")));
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("lbfgs-ish"), std::string::npos) << s.message;
  for (const std::string& name : MakeNloptSolver()->algorithms()) {
    EXPECT_NE(s.message.find(name), std::string::npos) << name << " missing in " << s.message;
  }
  EXPECT_EQ(p.evaluations.load(), 0);
}

TEST(NloptSolverTest, UnknownMlslLocalAlgorithm) {
  Rosenbrock p;
  opt::SolverOptions o = Options("mlsl");
  o.local_algorithm = "direct";  // global, not a local optimizer
  const opt::SolverSummary s = Solve(p, o);
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("local"), std::string::npos) << s.message;
}

TEST(NloptSolverTest, AlgorithmsListsTheTable) {
  const std::vector<std::string> names = MakeNloptSolver()->algorithms();
  const std::vector<std::string> expected = {"cobyla", "bobyqa",   "neldermead", "sbplx",
                                             "direct", "direct_l", "crs2",       "isres",
                                             "mlsl",   "slsqp",    "mma"};
  EXPECT_EQ(names, expected);
  EXPECT_EQ(MakeNloptSolver()->name(), "nlopt");
}

TEST(NloptSolverTest, GradientAlgorithmWithoutGradientsFails) {
  Rosenbrock inner;
  Wrapped p(inner);
  p.gradients_ = false;
  for (const char* algorithm : {"slsqp", "mma"}) {
    const opt::SolverSummary s = Solve(p, Options(algorithm));
    EXPECT_EQ(s.status, TerminationStatus::kFailure) << algorithm;
    EXPECT_NE(s.message.find("gradients"), std::string::npos) << s.message;
  }
  opt::SolverOptions o = Options("mlsl");
  o.local_algorithm = "slsqp";
  EXPECT_EQ(Solve(p, o).status, TerminationStatus::kFailure);
  EXPECT_EQ(p.calls_, 0);
}

TEST(NloptSolverTest, ThrowingEvaluationIsAFailureNotAnException) {
  Rosenbrock inner;
  Wrapped p(inner);
  p.throw_after_ = 5;
  opt::SolverSummary s;
  EXPECT_NO_THROW(s = Solve(p, Options("cobyla")));
  EXPECT_EQ(s.status, TerminationStatus::kFailure) << Describe(s);
  EXPECT_NE(s.message.find("model blew up"), std::string::npos) << s.message;
  EXPECT_EQ(s.evaluations, 5);    // the sixth threw
  EXPECT_EQ(s.best_x.size(), 2);  // the best of the five before
}

TEST(NloptSolverTest, ThrowingAtTheStartPoint) {
  Rosenbrock inner;
  Wrapped p(inner);
  p.throw_after_ = 0;
  opt::SolverSummary s;
  EXPECT_NO_THROW(s = Solve(p, Options("slsqp")));
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("model blew up"), std::string::npos) << s.message;
}

TEST(NloptSolverTest, ThrowingObserverIsAFailure) {
  Rosenbrock p;
  int seen = 0;
  opt::SolverSummary s;
  EXPECT_NO_THROW(
      s = Solve(p, Options("sbplx"), [&](const Eigen::VectorXd&, const opt::Evaluation&) {
        if (++seen == 3) throw std::logic_error("observer failed");
      }));
  EXPECT_EQ(s.status, TerminationStatus::kFailure);
  EXPECT_NE(s.message.find("observer failed"), std::string::npos) << s.message;
}

TEST(NloptSolverTest, NonFiniteObjectiveIsReplacedNotPassedOn) {
  // f is NaN (a "diverged" evaluation) for x > 1.5: the solver must still converge.
  Rosenbrock inner;
  Wrapped p(inner);
  const double limit = 1.5;
  p.nan_above_ = &limit;
  p.lower_ = testing::Vec({-3, -3});
  p.upper_ = testing::Vec({3, 3});
  const opt::SolverSummary s = Solve(p, Options("bobyqa"));
  ASSERT_EQ(s.best_x.size(), 2) << Describe(s);
  EXPECT_TRUE(std::isfinite(s.best_objective));
  EXPECT_LT((s.best_x - kRosenbrockOptimum).norm(), 1e-3) << Describe(s);
}

TEST(NloptSolverTest, StartPointOutsideTheBoundsIsProjected) {
  Rosenbrock p;
  const Eigen::VectorXd x0 = testing::Vec({-10, 10});
  const opt::SolverSummary s = MakeNloptSolver()->Solve(p, Options("bobyqa"), nullptr, &x0);
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << Describe(s);
  EXPECT_DOUBLE_EQ(s.initial_objective, 16 + 100 * 36);  // f(-3, 3)
}

TEST(NloptSolverTest, InfeasibleEndIsReported) {
  // Three evaluations cannot get from (1, 5, 5, 1) onto the HS071 sphere.
  Hs071 p;
  const opt::SolverSummary s = Solve(p, Options("cobyla", 3));
  EXPECT_EQ(s.status, TerminationStatus::kInfeasible) << Describe(s);
  EXPECT_FALSE(s.feasible);
  EXPECT_GT(s.best_violation, 0.0);
}

// ---- one Problem::Evaluate per point

TEST(NloptSolverTest, ObjectiveAndConstraintsCostOneEvaluation) {
  // COBYLA asks for f and each constraint side separately at every point; HS071 has an
  // inequality and an equality (two NLopt constraint sets), so without the cache each
  // point would cost three evaluations.
  Hs071 p;
  std::vector<Eigen::VectorXd> points;
  const opt::SolverSummary s =
      Solve(p, Options("cobyla", 200),
            [&](const Eigen::VectorXd& x, const opt::Evaluation&) { points.push_back(x); });
  EXPECT_EQ(s.evaluations, p.evaluations.load());
  EXPECT_EQ(static_cast<int>(points.size()), s.evaluations);
  EXPECT_LE(s.evaluations, 201);
  for (size_t i = 1; i < points.size(); ++i) {
    EXPECT_NE(points[i], points[i - 1]) << "point " << i << " evaluated twice in a row";
  }
}

TEST(NloptSolverTest, GradientSolveEvaluatesEachPointOnce) {
  // SLSQP's line search asks for f without gradients and then, at the accepted point, for f
  // and gradients: that is the only case in which one x may be evaluated twice in a row
  // (evaluating every line-search point with gradients would cost more for problems whose
  // gradients are differences).
  Hs071 p;
  std::vector<std::pair<Eigen::VectorXd, bool>> points;
  const opt::SolverSummary s =
      Solve(p, Options("slsqp"), [&](const Eigen::VectorXd& x, const opt::Evaluation& e) {
        points.emplace_back(x, e.objective_gradient.size() > 0);
      });
  EXPECT_EQ(s.status, TerminationStatus::kConverged) << Describe(s);
  EXPECT_EQ(s.evaluations, p.evaluations.load());
  EXPECT_EQ(static_cast<int>(points.size()), s.evaluations);
  EXPECT_TRUE(points.front().second);  // the start point is evaluated with gradients
  int with_gradients = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    with_gradients += points[i].second;
    if (i > 0 && points[i].first == points[i - 1].first) {
      EXPECT_FALSE(points[i - 1].second) << "point " << i << " evaluated twice";
      EXPECT_TRUE(points[i].second) << "point " << i << " evaluated twice";
    }
  }
  EXPECT_EQ(with_gradients, s.gradient_evaluations);
}

TEST(NloptSolverTest, DeterministicForSameInputs) {
  for (const char* algorithm : {"cobyla", "isres"}) {
    Rosenbrock p(/*disk=*/true);
    opt::SolverOptions o = Options(algorithm, 2000);
    o.seed = 3;
    const opt::SolverSummary a = Solve(p, o);
    const opt::SolverSummary b = Solve(p, o);
    EXPECT_EQ(a.best_x, b.best_x) << algorithm;
    EXPECT_EQ(a.evaluations, b.evaluations) << algorithm;
    EXPECT_EQ(a.message, b.message) << algorithm;
  }
}

}  // namespace
}  // namespace tiltopt::solvers

#endif  // TILTOPT_HAVE_NLOPT
