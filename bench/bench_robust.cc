// The cost of one robust evaluation (the nominal plant and N sampled ones) against one
// nominal evaluation of the same problem (problems/default.yaml), both measured in the same
// iteration so that the ratio does not depend on what else the machine is doing.
//
//   build/bench_robust --benchmark_counters_tabular=true
//
// BM_RobustEvaluation/samples:N/gradients:G/jobs:J/lockstep:L: counters ratio =
// time(robust) / time(nominal) (N + 1 on one thread if the runs cost the same as the nominal
// one; the goal is well under it), per_run = ratio / (N + 1). G = 1: with the AD gradient
// (Jets through every run), as SLSQP and Ipopt evaluate; G = 0: values only, the runs in
// lockstep batches of sampled plants (L = 1, the default) or each by itself (L = 0,
// TiltrotorProblem::set_batch_plants(false)). Jet runs are never batched.
#include <benchmark/benchmark.h>

#include <chrono>
#include <stdexcept>
#include <string>
#include <vector>

#include "tiltopt/io/problem_io.h"
#include "tiltopt/opt/tiltrotor_problem.h"
#include "tiltopt/solvers/solvers.h"

namespace {

using namespace tiltopt;

io::OptimizationProblem LoadDefault(const std::vector<std::string>& overrides) {
  const io::SolverCatalog catalog = {{"nlopt", solvers::MakeNloptSolver()->algorithms()},
                                     {"ipopt", solvers::MakeIpoptSolver()->algorithms()},
                                     {"ceres", solvers::MakeCeresSolver()->algorithms()}};
  io::OptimizationProblem p;
  io::ConfigError e;
  if (!io::LoadProblem("", overrides, catalog, &p, &e)) throw std::runtime_error(e.ToString());
  return p;
}

double Seconds(const opt::TiltrotorProblem& problem, bool gradients) {
  const auto begin = std::chrono::steady_clock::now();
  const opt::Evaluation e = problem.Evaluate(problem.initial_point(), gradients);
  benchmark::DoNotOptimize(e.objective);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
}

void BM_RobustEvaluation(benchmark::State& state) {
  const int samples = static_cast<int>(state.range(0));
  const bool gradients = state.range(1) != 0;
  const int jobs = static_cast<int>(state.range(2));
  opt::TiltrotorProblem nominal(LoadDefault({"uncertainty.samples=0"}).spec);
  opt::TiltrotorProblem robust(
      LoadDefault({"uncertainty.samples=" + std::to_string(samples)}).spec);
  nominal.set_jobs(jobs);
  robust.set_jobs(jobs);
  robust.set_batch_plants(state.range(3) != 0);
  double t_nominal = 0.0, t_robust = 0.0;
  for (auto _ : state) {
    t_nominal += Seconds(nominal, gradients);
    t_robust += Seconds(robust, gradients);
  }
  state.counters["ratio"] = t_robust / t_nominal;
  state.counters["per_run"] = t_robust / t_nominal / (samples + 1);
  state.counters["nominal_ms"] = 1e3 * t_nominal / static_cast<double>(state.iterations());
}
void RobustArgs(benchmark::internal::Benchmark* b) {
  for (int jobs : {1, 2}) {
    for (int samples : {8, 16}) {
      b->Args({samples, 0, jobs, 1})->Args({samples, 0, jobs, 0})->Args({samples, 1, jobs, 1});
    }
  }
}
BENCHMARK(BM_RobustEvaluation)
    ->ArgNames({"samples", "gradients", "jobs", "lockstep"})
    ->Apply(RobustArgs)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
