// Writing the output directory of `tiltopt optimize`: best.yaml (the first scenario's config
// with the best parameters, a complete config for `tiltopt simulate` and `tiltopt check`),
// best_SCENARIO.yaml per scenario when there are several, history.csv (every evaluation),
// summary.json and convergence.png. Files are written atomically (io::WriteFileAtomic);
// nlohmann::json stays inside optimize_results.cc.
#pragma once

#include <string>
#include <vector>

#include "tiltopt/core/simulate.h"
#include "tiltopt/io/gnuplot.h"
#include "tiltopt/io/problem_io.h"
#include "tiltopt/opt/multistart.h"
#include "tiltopt/opt/tiltrotor_problem.h"
#include "tiltopt/opt/verification.h"

namespace tiltopt::io {

inline constexpr char kBestConfigFile[] = "best.yaml";
inline constexpr char kHistoryFile[] = "history.csv";
inline constexpr char kOptimizeSummaryFile[] = "summary.json";
inline constexpr char kConvergencePlotFile[] = "convergence.png";

// "best_NAME.yaml".
std::string BestScenarioFile(const std::string& scenario);

// Every file an optimize of `spec` may write (their presence refuses an output directory
// without --force).
std::vector<std::string> OptimizeResultFiles(const opt::ProblemSpec& spec);

// history.csv: `evaluation,start,<parameter names>,objective,<constraint names>,ok,status`,
// one row per evaluation in start order, parameters in their own units (log scaling
// undone), numbers with %.17g so that the file is byte-identical for identical runs.
std::string HistoryCsv(const opt::TiltrotorProblem& problem, const opt::MultiStartResult& result);

// The point the results describe: the best point, or start 0's point when no evaluation
// finished (interrupted at once).
Eigen::VectorXd ReportedPoint(const opt::MultiStartResult& result);

// summary.json text. `at_best` holds the scenario summaries at ReportedPoint(result)
// (problem.SimulateAt), in scenario order; `verification` (optional) the held-out Monte
// Carlo of the initial and the best point.
std::string OptimizeSummaryJson(const OptimizationProblem& loaded,
                                const opt::TiltrotorProblem& problem,
                                const opt::MultiStartResult& result,
                                const std::vector<RunSummary>& at_best,
                                const opt::Verification* verification = nullptr);

// Writes every file into `dir` (which PrepareOutputDir made ready). Returns false on the
// first I/O error (in *error); *written gets the names written. The plot is optional: a
// missing gnuplot or a failed plot only sets *plot_note.
bool WriteOptimizeResults(const std::string& dir, const OptimizationProblem& loaded,
                          const opt::TiltrotorProblem& problem, const opt::MultiStartResult& result,
                          const std::vector<RunSummary>& at_best, std::vector<std::string>* written,
                          std::string* plot_note, std::string* error,
                          const opt::Verification* verification = nullptr);

}  // namespace tiltopt::io
