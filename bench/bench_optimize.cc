// Evaluations per second of `tiltopt optimize` on the shipped problems (problems/*.yaml),
// and the multi-start speed-up of two threads over one.
//
//   build/bench_optimize --benchmark_counters_tabular=true
//
// BM_Problem/NAME: one single-start optimize with max_evaluations = 10 (each file's solver:
// SLSQP with AD gradients, COBYLA for the gait problem), counter evals_per_s. BM_MultiStart/jobs:J:
// the default problem (bounds narrowed, see SpeedupProblem) with 4 starts of 10 evaluations on J
// threads. BM_MultiStartSpeedup: both in one iteration, counter speedup = time(1 job) / time(2
// jobs) (2 on two idle cores).
#include <benchmark/benchmark.h>

#include <chrono>
#include <stdexcept>
#include <string>
#include <vector>

#include "tiltopt/io/problem_io.h"
#include "tiltopt/opt/multistart.h"
#include "tiltopt/opt/tiltrotor_problem.h"
#include "tiltopt/solvers/solvers.h"

namespace {

using namespace tiltopt;

io::OptimizationProblem Load(const std::string& name, std::vector<std::string> overrides) {
  io::OptimizationProblem p;
  io::ConfigError e;
  const std::string path = std::string(TILTOPT_SOURCE_DIR) + "/problems/" + name + ".yaml";
  if (!io::LoadProblem(path, overrides, solvers::SolverCatalog(), &p, &e)) {
    throw std::runtime_error(e.ToString());
  }
  return p;
}

constexpr int kEvaluations = 10;

void BM_Problem(benchmark::State& state, const std::string& name) {
  const io::OptimizationProblem p =
      Load(name, {"solver.max_evaluations=" + std::to_string(kEvaluations), "solver.multistart=1"});
  const opt::TiltrotorProblem problem(p.spec);
  const auto solver = solvers::MakeSolver(p.backend);
  long evaluations = 0;
  for (auto _ : state) {
    const opt::MultiStartResult r = opt::RunMultiStart(problem, *solver, p.solver, 1, 1);
    evaluations += r.summary.evaluations;
    benchmark::DoNotOptimize(r.summary.best_objective);
  }
  state.counters["evals_per_s"] =
      benchmark::Counter(static_cast<double>(evaluations), benchmark::Counter::kIsRate);
}
BENCHMARK_CAPTURE(BM_Problem, default, std::string("default"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Problem, circle_continuous_gains, std::string("circle_continuous_gains"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Problem, gait_tilt_rate, std::string("gait_tilt_rate"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Problem, all_references, std::string("all_references"))
    ->Unit(benchmark::kMillisecond);

constexpr int kStarts = 4;

// The default problem with bounds of -20 %/+25 % around the default gains, where every
// start runs its flights to the end: over the file's wide bounds some Latin hypercube starts
// diverge within a second of flight and cost almost nothing, which measures the imbalance
// of the starts rather than the use of the cores.
io::OptimizationProblem SpeedupProblem() {
  return Load("default",
              {"solver.max_evaluations=10", "parameters[0].lower=48", "parameters[0].upper=75",
               "parameters[1].lower=960", "parameters[1].upper=1500", "parameters[2].lower=6400",
               "parameters[2].upper=10000"});
}

double RunStarts(const opt::TiltrotorProblem& problem, const opt::Solver& solver,
                 const opt::SolverOptions& options, int jobs) {
  const auto begin = std::chrono::steady_clock::now();
  const opt::MultiStartResult r = opt::RunMultiStart(problem, solver, options, kStarts, jobs);
  benchmark::DoNotOptimize(r.summary.best_objective);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
}

void BM_MultiStart(benchmark::State& state) {
  const io::OptimizationProblem p = SpeedupProblem();
  const opt::TiltrotorProblem problem(p.spec);
  const auto solver = solvers::MakeSolver(p.backend);
  for (auto _ : state) RunStarts(problem, *solver, p.solver, static_cast<int>(state.range(0)));
  state.counters["evals_per_s"] = benchmark::Counter(
      static_cast<double>(state.iterations() * kStarts * 10), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_MultiStart)
    ->ArgName("jobs")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_MultiStartSpeedup(benchmark::State& state) {
  const io::OptimizationProblem p = SpeedupProblem();
  const opt::TiltrotorProblem problem(p.spec);
  const auto solver = solvers::MakeSolver(p.backend);
  double one = 0.0, two = 0.0;
  for (auto _ : state) {
    one += RunStarts(problem, *solver, p.solver, 1);
    two += RunStarts(problem, *solver, p.solver, 2);
  }
  state.counters["speedup"] = one / two;
}
BENCHMARK(BM_MultiStartSpeedup)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
