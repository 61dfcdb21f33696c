#include "tiltopt/study/optimize.h"

#include "tiltopt/io/optimize_results.h"
#include "tiltopt/io/results.h"

namespace tiltopt::study {

OptimizeRun::OptimizeRun(const io::OptimizationProblem& loaded, int jobs,
                         const std::atomic<bool>* stop)
    : loaded_(loaded), jobs_(jobs), stop_(stop), problem_(loaded.spec) {
  // The starts run in parallel, and each evaluation runs its scenarios x sampled plants in
  // parallel on what the starts leave over.
  problem_.set_jobs(opt::EvaluationJobs(jobs, loaded.multistart));
  problem_.set_stop(stop);  // an evaluation's runs stop at once, not after the evaluation
}

void OptimizeRun::Solve(const opt::Solver& solver, const opt::MultiStartObserver& observer) {
  opt::SolverOptions options = loaded_.solver;
  options.stop = stop_;
  result_ = opt::RunMultiStart(problem_, solver, options, loaded_.multistart, jobs_, observer);
}

void OptimizeRun::Finish(const std::function<void()>& flying) {
  x_ = io::ReportedPoint(result_);
  at_best_ = x_.size() > 0 ? problem_.SimulateAt(x_) : std::vector<RunSummary>();
  // A stop after the solver's last evaluation (during the report flights, say) still makes
  // the results those of an interrupted run.
  verification_ = opt::VerifyAfterSolve(problem_, loaded_.verify, x_, jobs_, &result_.summary,
                                        &interrupted_, flying);
}

OptimizeFiles OptimizeRun::Write(const std::string& dir,
                                 const std::vector<std::string>& files) const {
  OptimizeFiles out;
  out.ok = io::WriteOptimizeResults(dir, loaded_, problem_, result_, at_best_, &out.written,
                                    &out.plot_note, &out.error, verification());
  if (!out.ok) return out;
  // With force, files of an earlier run this one did not rewrite (say, its plot) would pass
  // for this one's.
  io::RemoveStaleResults(dir, files, out.written);
  io::WriteResultManifest(dir, out.written, &out.unrecorded);
  return out;
}

std::string OptimizeRun::SummaryJson() const {
  return io::OptimizeSummaryJson(loaded_, problem_, result_, at_best_, verification());
}

}  // namespace tiltopt::study
