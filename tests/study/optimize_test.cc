// Tests of one optimize run (tiltopt/study/optimize.h), the sequence the command and the
// Python module share: what Finish flies and when, what a stop after the solve does, and
// what Write leaves in the directory. A one-evaluation solver of the test's own stands in
// for the back-ends (the study layer does not link them); the command's whole output is
// tested in tests/cli and compared with the Python function's in python/tests.
#include "tiltopt/study/optimize.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <string>
#include <vector>

#include "support/test_util.h"
#include "tiltopt/io/optimize_results.h"
#include "tiltopt/io/results.h"

namespace tiltopt::study {
namespace {

using ::testing::HasSubstr;
using tiltopt::testing::ReadFile;
using tiltopt::testing::TempDir;
using tiltopt::testing::WriteFile;

// One evaluation at the start point, reported as converged there.
class StartPointSolver : public opt::Solver {
 public:
  std::string name() const override { return "start_point"; }
  std::vector<std::string> algorithms() const override { return {"start_point"}; }
  opt::SolverSummary Solve(const opt::Problem& problem, const opt::SolverOptions&,
                           const opt::EvaluationObserver& observer,
                           const Eigen::VectorXd* x0) const override {
    const Eigen::VectorXd x = x0 != nullptr ? *x0 : problem.initial_point();
    const opt::Evaluation e = problem.Evaluate(x, false);
    if (observer) observer(x, e);
    opt::SolverSummary s;
    s.status = opt::TerminationStatus::kConverged;
    s.initial_objective = s.best_objective = e.objective;
    s.best_x = x;
    s.best_constraints = e.constraints;
    s.feasible = true;
    s.evaluations = 1;
    return s;
  }
};

// A 2 s setpoint flight, one gain free, 2 starts, 3 held-out plants.
io::OptimizationProblem Load(int verify_samples) {
  const std::string yaml =
      "config:\n"
      "  sim: {duration: 2, settle_time: 0, integrator: rk4, step: 0.01}\n"
      "parameters:\n"
      "  - {path: \"controller.attitude.k1[0]\", lower: 10, upper: 200}\n"
      "objective:\n"
      "  - {metric: ise}\n"
      "solver: {multistart: 2}\n"
      "verify: {samples: " +
      std::to_string(verify_samples) + ", seed: 5}\n";
  const io::SolverCatalog catalog = {{"nlopt", {"cobyla"}}};
  io::OptimizationProblem loaded;
  io::ConfigError error;
  EXPECT_TRUE(io::LoadProblemFromString(yaml, "p.yaml", "", {}, catalog, &loaded, &error))
      << error.ToString();
  return loaded;
}

TEST(OptimizeRun, FinishFliesTheReportedPointAndItsHeldOutPlantsOnce) {
  const io::OptimizationProblem loaded = Load(3);
  std::atomic<bool> stop{false};
  OptimizeRun run(loaded, 3, &stop);
  // Each evaluation gets the threads the 2 starts leave over, and the caller's stop.
  EXPECT_EQ(run.problem().jobs(), opt::EvaluationJobs(3, 2));
  EXPECT_EQ(run.problem().stop(), &stop);
  int evaluations = 0;
  run.Solve(StartPointSolver(),
            [&](int, const Eigen::VectorXd&, const opt::Evaluation&) { ++evaluations; });
  EXPECT_EQ(evaluations, 2);  // one per start
  int flights = 0;
  run.Finish([&] { ++flights; });
  EXPECT_EQ(flights, 1);
  EXPECT_FALSE(run.interrupted());
  // The better start's point (the initial one or a Latin hypercube one).
  const opt::MultiStartResult& result = run.result();
  ASSERT_EQ(result.starts.size(), 2u);
  ASSERT_EQ(run.point().size(), 1);
  EXPECT_EQ(run.point(), result.starts[result.best_start].best_x);
  ASSERT_EQ(run.at_best().size(), 1u);
  EXPECT_EQ(run.at_best()[0].status, RunStatus::kOk);
  ASSERT_NE(run.verification(), nullptr);
  EXPECT_EQ(run.verification()->samples, 3);
  EXPECT_EQ(run.verification()->seed, 5u);
  EXPECT_THAT(run.SummaryJson(), HasSubstr("\"verification\""));
}

TEST(OptimizeRun, WithoutHeldOutSamplesFinishFliesOnlyTheReport) {
  const io::OptimizationProblem loaded = Load(0);
  OptimizeRun run(loaded, 1, nullptr);
  run.Solve(StartPointSolver());
  bool flew = false;
  run.Finish([&] { flew = true; });
  EXPECT_FALSE(flew);
  EXPECT_EQ(run.verification(), nullptr);
  ASSERT_EQ(run.at_best().size(), 1u);
  EXPECT_EQ(run.at_best()[0].status, RunStatus::kOk);
  EXPECT_THAT(run.SummaryJson(), ::testing::Not(HasSubstr("\"verification\"")));
}

TEST(OptimizeRun, AStopAfterTheSolveSkipsTheHeldOutFlightsAndMarksTheRunInterrupted) {
  const io::OptimizationProblem loaded = Load(3);
  std::atomic<bool> stop{false};
  OptimizeRun run(loaded, 1, &stop);
  run.Solve(StartPointSolver());
  ASSERT_EQ(run.result().summary.status, opt::TerminationStatus::kConverged);
  stop = true;  // as a signal after the solver's last evaluation
  bool flew = false;
  run.Finish([&] { flew = true; });
  EXPECT_FALSE(flew);
  EXPECT_TRUE(run.interrupted());
  EXPECT_EQ(run.verification(), nullptr);
  EXPECT_EQ(run.result().summary.status, opt::TerminationStatus::kInterrupted);
  EXPECT_THAT(run.result().summary.message, HasSubstr("interrupted after the solve"));
}

TEST(OptimizeRun, WriteRemovesTheEarlierRunsFilesItDidNotRewriteAndRecordsItsOwn) {
  const io::OptimizationProblem loaded = Load(0);
  OptimizeRun run(loaded, 1, nullptr);
  run.Solve(StartPointSolver());
  run.Finish();
  TempDir dir;
  // An earlier run's result of another problem (its scenario's best config), recorded there.
  ASSERT_TRUE(WriteFile(dir.Path("best_hover.yaml"), "earlier\n"));
  std::string error;
  ASSERT_TRUE(io::WriteResultManifest(dir.path(), {"best_hover.yaml"}, &error)) << error;
  const std::vector<std::string> files =
      io::WithEarlierResults(dir.path(), io::OptimizeResultFiles(loaded.spec));
  const OptimizeFiles out = run.Write(dir.path(), files);
  ASSERT_TRUE(out.ok) << out.error;
  EXPECT_TRUE(out.unrecorded.empty()) << out.unrecorded;
  EXPECT_FALSE(std::filesystem::exists(dir.Path("best_hover.yaml")));
  for (const char* name : {io::kBestConfigFile, io::kHistoryFile, io::kOptimizeSummaryFile}) {
    EXPECT_NE(std::find(out.written.begin(), out.written.end(), name), out.written.end()) << name;
    EXPECT_TRUE(std::filesystem::exists(dir.Path(name))) << name;
  }
  EXPECT_EQ(io::ReadResultManifest(dir.path()), out.written);
  EXPECT_EQ(ReadFile(dir.Path(io::kOptimizeSummaryFile)), run.SummaryJson());
}

}  // namespace
}  // namespace tiltopt::study
