// `tiltopt optimize [PROBLEM] [--set KEY=VALUE]... [--out DIR] [--force] [--jobs N]`: tunes
// the free parameters of a problem file (problems/*.yaml; without PROBLEM the embedded
// problems/default.yaml) with the solver of its solver block, multi-start in parallel, and
// writes best.yaml, history.csv, summary.json and convergence.png to DIR.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "common.h"
#include "progress.h"
#include "signals.h"
#include "tiltopt/core/batch.h"  // IsRootProcess
#include "tiltopt/io/optimize_results.h"
#include "tiltopt/io/problem_io.h"
#include "tiltopt/io/results.h"
#include "tiltopt/opt/multistart.h"
#include "tiltopt/opt/tiltrotor_problem.h"
#include "tiltopt/opt/verification.h"
#include "tiltopt/solvers/solvers.h"
#include "tiltopt/study/optimize.h"

namespace tiltopt::cli {
namespace {

struct OptimizeOptions {
  std::string problem;  // empty: the embedded default problem
  std::vector<std::string> overrides;
  std::string out = "results/optimize";
  bool force = false;
  int jobs = 0;
};

std::string Percent(double before, double after) {
  if (!(before != 0.0) || !std::isfinite(before) || !std::isfinite(after)) return "";
  return " (" + std::string(after <= before ? "" : "+") +
         Fmt(100.0 * (after - before) / before, 3) + " %)";
}

void PrintSummary(const study::OptimizeRun& run, const std::string& dir, const std::string& files,
                  const std::string& plot_note) {
  const io::OptimizationProblem& loaded = run.loaded();
  const opt::TiltrotorProblem& problem = run.problem();
  const opt::MultiStartResult& result = run.result();
  const opt::SolverSummary& s = result.summary;
  std::cout << "problem      " << loaded.source << "\n"
            << "solver       " << s.solver << " " << s.algorithm << "\n"
            << "status       " << opt::TerminationStatusName(s.status) << ", "
            << (s.feasible ? "feasible" : "no feasible point") << "\n"
            << "message      " << s.message << "\n"
            << "objective    " << Fmt(s.initial_objective, 8) << " -> " << Fmt(s.best_objective, 8)
            << Percent(s.initial_objective, s.best_objective) << "\n";
  const Eigen::VectorXd& x = run.point();
  if (x.size() == problem.num_variables()) {
    const Eigen::VectorXd values = problem.ParameterValues(x);
    for (int i = 0; i < problem.num_variables(); ++i) {
      const opt::ParameterSpec& p = problem.spec().parameters[i];
      std::cout << (i == 0 ? "parameters   " : "             ") << p.name << " = "
                << Fmt(values[i], 8) << " (initial " << Fmt(p.initial, 6) << ", bounds ["
                << Fmt(p.lower, 6) << ", " << Fmt(p.upper, 6) << "])\n";
    }
  }
  const std::vector<std::string> names = problem.constraint_names();
  const Eigen::VectorXd lower = problem.constraint_lower_bounds();
  const Eigen::VectorXd upper = problem.constraint_upper_bounds();
  if (!names.empty() && s.best_constraints.size() == static_cast<Eigen::Index>(names.size())) {
    std::string violated;
    int tightest = -1;
    double slack_min = opt::kInfinity;
    for (size_t i = 0; i < names.size(); ++i) {
      const double g = s.best_constraints[i];
      const double slack = std::min(g - lower[i], upper[i] - g);
      if (slack < -loaded.solver.constraint_tol) {
        violated += (violated.empty() ? "" : ", ") + names[i] + " = " + Fmt(g, 4);
      }
      if (slack < slack_min) {
        slack_min = slack;
        tightest = static_cast<int>(i);
      }
    }
    std::cout << "constraints  ";
    if (violated.empty()) {
      // A solver ends on an active bound up to its tolerance: a negative slack is still a
      // satisfied row, and the line says why.
      std::cout << "all " << names.size() << " satisfied; tightest " << names[tightest]
                << " (slack " << Fmt(slack_min, 4)
                << (slack_min < 0
                        ? ", within solver.constraint_tol " + Fmt(loaded.solver.constraint_tol, 4)
                        : std::string())
                << ")\n";
    } else {
      std::cout << "violated: " << violated << "\n";
    }
  }
  std::cout << "evaluations  " << s.evaluations << " in " << result.starts.size()
            << (result.starts.size() == 1 ? " start" : " starts") << " (best: start "
            << result.best_start << "), " << Fmt(s.wall_time_s, 3) << " s\n"
            << "output       " << dir << " (" << files << ")\n";
  if (!plot_note.empty()) std::cout << "plot         " << plot_note << "\n";
}

std::string HeldOutLine(const opt::HeldOutPoint& p, int samples) {
  std::string text = std::to_string(p.ok) + "/" + std::to_string(samples) + " ok (" +
                     Fmt(100.0 * p.ok_fraction, 4) + " %)";
  for (const opt::HeldOutMetric& m : p.metrics) {
    text += ", " + m.metric + " mean " + Fmt(m.mean, 4) + " p95 " + Fmt(m.p95, 4) + " max " +
            Fmt(m.max, 4);
  }
  return text;
}

// "ok, ise 0.1210 (as posed 0.1210)" or "diverged (line); as posed ok, ise 0.0716".
std::string IntegrationLine(const opt::IntegrationPoint& p) {
  std::string text = p.status_refined;
  if (p.status_refined != "ok") text += "; as posed " + p.status_as_posed;
  for (const opt::IntegrationMetric& m : p.metrics) {
    if (p.status_refined == "ok") {
      text += ", " + m.metric + " " + Fmt(m.refined, 4) + " (as posed " + Fmt(m.as_posed, 4) + ")";
    } else if (p.status_as_posed == "ok") {
      text += ", " + m.metric + " " + Fmt(m.as_posed, 4);
    }
  }
  return text;
}

void PrintVerification(const opt::Verification* verified, bool interrupted) {
  if (verified == nullptr) {
    std::cout << "held-out     "
              << (interrupted ? "skipped (interrupted)" : "off (verify.samples: 0)") << "\n";
    return;
  }
  const opt::Verification& v = *verified;
  std::cout << "held-out     " << v.samples << " plants (seed " << v.seed << ")\n"
            << "  initial    " << HeldOutLine(v.initial, v.samples) << "\n"
            << "  best       " << HeldOutLine(v.best, v.samples) << "\n";
  const opt::IntegrationCheck& c = v.integration;
  std::cout << "integration  nominal plant under " << c.integrator << " (rtol " << Fmt(c.rtol, 2)
            << ", atol " << Fmt(c.atol, 2) << ") against the problem's own\n"
            << "  initial    " << IntegrationLine(c.initial) << "\n"
            << "  best       " << IntegrationLine(c.best) << "\n";
  if (!v.warning.empty()) std::cout << "WARNING      " << v.warning << "\n";
}

// The problem and its back-end; false (the message printed) on bad input. Nothing touches
// the disk until the problem and every scenario config are known good.
bool LoadProblemAndSolver(const OptimizeOptions& opts, io::OptimizationProblem* loaded,
                          std::unique_ptr<opt::Solver>* solver) {
  io::ConfigError load_error;
  if (!io::LoadProblem(opts.problem, opts.overrides, solvers::SolverCatalog(), loaded,
                       &load_error)) {
    PrintError(std::cerr, load_error.ToString());
    return false;
  }
  // The loader checks the back-end against Catalog(); a name it let through that no back-end
  // answers to is still refused before anything is written.
  *solver = solvers::MakeSolver(loaded->backend);
  if (!*solver) {
    PrintError(std::cerr, loaded->source + ": solver back-end '" + loaded->backend +
                              "' is not built into this tiltopt");
    return false;
  }
  return true;
}

// Every start of the multi-start, with a status line over every evaluation of every start,
// whatever the thread (the runner serializes the observer), through one tracker of the
// best point across starts.
void Solve(const opt::Solver& solver, StatusLine* status, study::OptimizeRun* run) {
  opt::BestPointTracker tracker(run->problem(), run->loaded().solver.constraint_tol);
  int evaluations = 0;
  const auto start = std::chrono::steady_clock::now();
  const auto line = [&](const char* prefix) {
    opt::SolverSummary best;
    tracker.FillSummary(&best);
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::string text = std::string("[optimize] ") + prefix + std::to_string(evaluations) +
                       " evaluations, best " +
                       (tracker.has_point() ? Fmt(best.best_objective, 6) : std::string("-"));
    if (tracker.has_point()) text += ", violation " + Fmt(best.best_violation, 3);
    text += ", " + Fmt(elapsed > 0 ? evaluations / elapsed : 0.0, 3) + " eval/s, " +
            Fmt(elapsed, 3) + " s";
    return text;
  };
  const opt::MultiStartObserver observer = [&](int, const Eigen::VectorXd& x,
                                               const opt::Evaluation& e) {
    ++evaluations;
    tracker.Offer(x, e);
    if (status->Due()) status->Update(line(""));
  };
  run->Solve(solver, status->enabled() ? observer : nullptr);
  const bool interrupted = InterruptGuard::interrupted() ||
                           run->result().summary.status == opt::TerminationStatus::kInterrupted;
  if (status->enabled()) status->Finish(line(interrupted ? "interrupted: " : "done: "));
}

// The report flights and the held-out verification (OptimizeRun::Finish), with a status
// line while the held-out plants fly.
void Finish(StatusLine* status, study::OptimizeRun* run) {
  bool flew = false;
  run->Finish([&] {
    flew = true;
    if (status->enabled()) {
      status->Update("[optimize] verifying on " + std::to_string(run->loaded().verify.samples) +
                     " held-out plants");
    }
  });
  if (flew && status->enabled()) {
    status->Finish(run->interrupted() ? "[optimize] verification interrupted"
                                      : "[optimize] verified");
  }
}

// The exit code: interrupted (the best point so far written), an output error, no feasible
// point, a failed solver, or ok.
int ExitCode(const opt::MultiStartResult& result, bool interrupted, bool io_ok) {
  if (interrupted || InterruptGuard::interrupted()) {
    std::cerr << "tiltopt: interrupted; results hold the best point found so far\n";
    const int code = InterruptGuard::exit_code();
    return io_ok ? (code != 0 ? code : 128 + SIGINT) : kExitIoError;
  }
  if (!io_ok) return kExitIoError;
  const opt::TerminationStatus st = result.summary.status;
  const bool finished =
      st == opt::TerminationStatus::kConverged || st == opt::TerminationStatus::kAcceptable ||
      st == opt::TerminationStatus::kMaxEvaluations || st == opt::TerminationStatus::kMaxTime;
  if (!result.summary.feasible) {
    std::cerr << "tiltopt: no feasible point found (best violation "
              << Fmt(result.summary.best_violation, 4) << ")\n";
  } else if (!finished) {
    std::cerr << "tiltopt: the solver failed: " << result.summary.message << "\n";
  }
  return finished && result.summary.feasible ? kExitOk : kExitFailed;
}

int RunOptimize(const OptimizeOptions& opts) {
  io::OptimizationProblem loaded;
  std::unique_ptr<opt::Solver> solver;
  if (!LoadProblemAndSolver(opts, &loaded, &solver)) return kExitBadInput;
  // With what an earlier run recorded (the best_SCENARIO.yaml of another problem's
  // scenarios): refused without --force, removed with it.
  const std::vector<std::string> files =
      io::WithEarlierResults(opts.out, io::OptimizeResultFiles(loaded.spec));
  // From here on SIGINT/SIGTERM stop the solvers and the runs of their evaluation at once; the best
  // point so far is written, and further signals wait until it is. (Installed before the output
  // directory is touched, so that nothing there can be left by a signal.)
  InterruptGuard interrupt;
  if (const int code = PrepareOutputDirOrReport(opts.out, opts.force, files, std::cerr);
      code != kExitOk) {
    return code;
  }

  study::OptimizeRun run(loaded, opts.jobs, InterruptGuard::flag());
  StatusLine status;
  Solve(*solver, &status, &run);
  if (!IsRootProcess()) return kExitOk;  // rank 0 writes and reports for all ranks

  Finish(&status, &run);
  const study::OptimizeFiles out = run.Write(opts.out, files);
  if (!out.ok) PrintError(std::cerr, out.error);
  if (!out.unrecorded.empty()) PrintWarning(std::cerr, out.unrecorded);
  std::string file_list;
  for (const std::string& name : out.written) file_list += (file_list.empty() ? "" : ", ") + name;
  PrintSummary(run, opts.out, file_list, out.plot_note);
  PrintVerification(run.verification(), run.interrupted());
  std::cout.flush();
  return ExitCode(run.result(), run.interrupted(), out.ok);
}

}  // namespace

void RegisterOptimize(CLI::App& app, CommandRunner* selected) {
  auto opts = std::make_shared<OptimizeOptions>();
  CLI::App* sub = app.add_subcommand(
      "optimize",
      "Tune gait and gain parameters of a problem file (problems/*.yaml) and write best.yaml, "
      "history.csv, summary.json and convergence.png to the output directory");
  sub->add_option("problem", opts->problem,
                  "problem YAML file (default: the built-in problems/default.yaml)")
      ->type_name("PROBLEM");
  sub->add_option("--set", opts->overrides,
                  "override one problem key by dot path, e.g. --set solver.max_evaluations=20, "
                  "--set solver.backend=ipopt, --set parameters[0].initial=2, --set "
                  "config.sim.duration=20; repeatable, applied in order")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
  sub->add_option("--out,-o", opts->out, "output directory (created if missing)")
      ->type_name("DIR")
      ->capture_default_str();
  sub->add_flag("--force,-f", opts->force, "overwrite results already in the output directory");
  sub->add_option("--jobs,-j", opts->jobs,
                  "threads (0: one per core) for the multi-start's starts, each start's "
                  "sampled plants and the held-out verification; the results do not depend "
                  "on it")
      ->type_name("N")
      ->check(JobsCount())
      ->capture_default_str();
  sub->footer(
      "Exit codes: 0 a feasible best point (converged or at the evaluation/time limit), 1 no "
      "feasible point or the solver failed (results still written), 2 bad problem/usage or "
      "refused output directory, 3 I/O error writing results, 130/143 interrupted by "
      "SIGINT (Ctrl-C)/SIGTERM (results hold the best point so far).");
  sub->callback([opts, selected] { *selected = [opts] { return RunOptimize(*opts); }; });
}

}  // namespace tiltopt::cli
