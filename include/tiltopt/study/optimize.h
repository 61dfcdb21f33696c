// One optimize run once its problem is loaded, as `tiltopt optimize` (src/cli) and
// tiltopt.optimize (python/) both make it, so that what a Python user is handed is what the
// command writes (they once differed: the Python function flew no held-out plants):
//   1. the problem, its evaluations on the threads the starts leave over, stopped at once
//      by the caller's flag (the constructor);
//   2. every start of the multi-start (Solve; on every MPI rank of a distributed run);
//   3. at the reported point, the scenarios flown and the held-out verification (Finish);
//   4. the result files into the caller's claimed directory, the earlier run's stale ones
//      removed and the written ones recorded (Write).
// The caller brings the solver, the output directory's claim and what it shows while it
// runs (progress, warnings).
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "tiltopt/core/simulate.h"
#include "tiltopt/io/problem_io.h"
#include "tiltopt/opt/multistart.h"
#include "tiltopt/opt/tiltrotor_problem.h"
#include "tiltopt/opt/verification.h"

namespace tiltopt::study {

// What Write put into the directory.
struct OptimizeFiles {
  bool ok = true;                    // every file written; else `error` says which failed
  std::vector<std::string> written;  // the files written, in order
  std::string plot_note;             // why convergence.png is missing (gnuplot), else empty
  std::string error;
  std::string unrecorded;  // the results record (.tiltopt-results) failed: a warning
};

class OptimizeRun {
 public:
  // `loaded` must outlive the run; `stop` (may be null) ends the solve and every run of an
  // evaluation at once, and what follows is then skipped.
  OptimizeRun(const io::OptimizationProblem& loaded, int jobs, const std::atomic<bool>* stop);

  // Every start (loaded.multistart of them on `jobs` threads); `observer` sees each
  // evaluation of every start (serialized).
  void Solve(const opt::Solver& solver, const opt::MultiStartObserver& observer = nullptr);
  // After Solve: the scenarios at the reported point and its held-out verification
  // (opt::VerifyAfterSolve, which marks the summary interrupted by a stop it alone saw).
  // `flying` (optional) is called just before the held-out flights, when they are made.
  void Finish(const std::function<void()>& flying = nullptr);
  // After Finish: every result file into `dir` (claimed by the caller; `files`: the names an
  // earlier run may have left there, see io::WithEarlierResults), then the earlier ones this
  // run did not rewrite removed and the written ones recorded.
  OptimizeFiles Write(const std::string& dir, const std::vector<std::string>& files) const;

  const io::OptimizationProblem& loaded() const { return loaded_; }
  const opt::TiltrotorProblem& problem() const { return problem_; }
  const opt::MultiStartResult& result() const { return result_; }
  // The point the results describe (io::ReportedPoint); empty when there is none.
  const Eigen::VectorXd& point() const { return x_; }
  // Every scenario's run at point(), in scenario order.
  const std::vector<RunSummary>& at_best() const { return at_best_; }
  // The held-out verification; null when none was flown (verify.samples 0, no point, a stop).
  const opt::Verification* verification() const {
    return verification_.samples > 0 ? &verification_ : nullptr;
  }
  // The solve or anything after it was stopped.
  bool interrupted() const { return interrupted_; }
  // summary.json's text (io::OptimizeSummaryJson).
  std::string SummaryJson() const;

 private:
  const io::OptimizationProblem& loaded_;
  const int jobs_;
  const std::atomic<bool>* const stop_;
  opt::TiltrotorProblem problem_;
  opt::MultiStartResult result_;
  Eigen::VectorXd x_;
  std::vector<RunSummary> at_best_;
  opt::Verification verification_;
  bool interrupted_ = false;
};

}  // namespace tiltopt::study
