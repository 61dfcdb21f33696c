// Speed of the simulation kernel: 100 s of simulated flight of the paper's setpoint config
// (the default config), without trajectory output, at the default accuracy.
//
//   build/bench_simulate --benchmark_counters_tabular=true
//
// Counters: time_per_rhs (wall time / right-hand-side evaluations), rhs_evals, and
// peak_rss_MB (the process's peak resident set after the runs, from getrusage).
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include "tiltopt/core/config.h"
#include "tiltopt/core/simulate.h"

namespace {

double PeakRssMegabytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

void RunFlight(benchmark::State& state, const tiltopt::Config& config) {
  long evaluations = 0;
  for (auto _ : state) {
    const tiltopt::RunSummary s = tiltopt::Simulate(config);
    benchmark::DoNotOptimize(s.final_error);
    evaluations = s.rhs_evaluations;
    if (s.status != tiltopt::RunStatus::kOk) state.SkipWithError(s.cause.c_str());
  }
  state.counters["rhs_evals"] = static_cast<double>(evaluations);
  // Seconds per evaluation (printed with an SI prefix, e.g. "113n" = 113 ns).
  state.counters["time_per_rhs"] = benchmark::Counter(
      static_cast<double>(evaluations),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["peak_rss_MB"] = PeakRssMegabytes();
}

// The default run: fixed gait rho = 0.65, modified decoupler, setpoint, the default
// integrator (dop853 at rtol = atol = 1e-6).
void BM_SetpointDefault(benchmark::State& state) { RunFlight(state, tiltopt::Config{}); }
BENCHMARK(BM_SetpointDefault)->Unit(benchmark::kMillisecond);

// The same flight with dopri5 at rtol = atol = 1e-8 (the former default pair, tightened).
void BM_SetpointDopri5(benchmark::State& state) {
  tiltopt::Config c;
  c.sim.integrator = "dopri5";
  c.sim.rtol = c.sim.atol = 1e-8;
  RunFlight(state, c);
}
BENCHMARK(BM_SetpointDopri5)->Unit(benchmark::kMillisecond);

// Time-varying gaits cost more per evaluation (continuous: new tilt terms at each new
// stage time).
void BM_LineCatTrot(benchmark::State& state, const char* gait) {
  tiltopt::Config c;
  c.gait.type = gait;
  c.reference.type = "line";
  RunFlight(state, c);
}
BENCHMARK_CAPTURE(BM_LineCatTrot, instant, "cat_trot_instant")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_LineCatTrot, continuous, "cat_trot_continuous")->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
