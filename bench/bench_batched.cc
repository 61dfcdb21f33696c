// Batched runs (issue 11): 16 sampled plants in lockstep (core/batched.h) against one
// nominal run and against the same 16 plants run one by one, all on one thread, as ratios
// measured in the same run: the three sides interleaved, thread CPU time, medians.
//
//   build/bench_batched [--reps N] [--duration S]
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "tiltopt/core/batched.h"

namespace tiltopt {
namespace {

double ThreadSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// The paper's line flight with the continuous cat trot, rk4 at h = 5 ms (the issue's
// baseline), and 16 plants spread over +-10 % in mass, thrust and drag coefficients and
// inertia (a deterministic stand-in for a Monte Carlo sample set).
Config BaseConfig(double duration) {
  Config c;
  c.reference.type = "line";
  c.gait.type = "cat_trot_continuous";
  c.sim.integrator = "rk4";
  c.sim.duration = duration;
  return c;
}

std::vector<PlantConfig> Plants(const Config& c, int n) {
  std::vector<PlantConfig> p(n);
  for (int i = 0; i < n; ++i) {
    const double u = -0.1 + 0.2 * i / (n - 1.0);
    p[i].mass = c.vehicle.mass * (1.0 + u);
    p[i].thrust_coefficient = c.vehicle.thrust_coefficient * (1.0 - 0.5 * u);
    p[i].drag_coefficient = c.vehicle.drag_coefficient * (1.0 + 0.7 * u);
    p[i].inertia = c.vehicle.inertia * (1.0 - 0.3 * u);
  }
  return p;
}

double Checksum(const std::vector<RunResult<double>>& r) {
  double s = 0.0;
  for (const auto& x : r) s += x.ise + x.sup_error;
  return s;
}

RunResult<double> Alone(const Config& config, const PlantConfig& plant) {
  Config c = config;
  c.plant = plant;
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
  return RunClosedLoop(model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim),
                       [](double, const ClosedLoopState<double>&) {});
}

int Main(int argc, char** argv) {
  int reps = 7;
  double duration = 100.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--reps") == 0) reps = std::atoi(argv[i + 1]);
    if (std::strcmp(argv[i], "--duration") == 0) duration = std::atof(argv[i + 1]);
  }
  const Config c = BaseConfig(duration);
  const RunOptions options = RunOptions::FromConfig(c.sim);
  const std::vector<PlantConfig> plants = Plants(c, 16);
  double sink = 0.0;
  const std::vector<std::pair<std::string, std::function<void()>>> sides = {
      {"one nominal run", [&] { sink += Alone(c, PlantConfig()).ise; }},
      {"16 runs one by one",
       [&] {
         for (const PlantConfig& p : plants) sink += Alone(c, p).ise;
       }},
      {"16 batched, Lanes<16>", [&] { sink += Checksum(RunBatchedRk4<16>(c, plants, options)); }},
      {"16 batched, 2 x Lanes<8>", [&] { sink += Checksum(RunBatchedRk4<8>(c, plants, options)); }},
      {"16 batched, 4 x Lanes<4>", [&] { sink += Checksum(RunBatchedRk4<4>(c, plants, options)); }},
  };
  std::vector<std::vector<double>> times(sides.size());
  for (int r = 0; r < reps; ++r) {
    for (size_t s = 0; s < sides.size(); ++s) {
      const double t0 = ThreadSeconds();
      sides[s].second();
      times[s].push_back(ThreadSeconds() - t0);
    }
  }
  const double nominal = Median(times[0]), one_by_one = Median(times[1]);
  std::printf("line, cat_trot_continuous, %.0f s, rk4 h = 5 ms; thread CPU, median of %d\n",
              duration, reps);
  std::printf(
      "| side | time [ms] | / one nominal run | / 16 runs one by one |\n|---|---|---|---|\n");
  for (size_t s = 0; s < sides.size(); ++s) {
    const double t = Median(times[s]);
    std::printf("| %s | %.2f | %.2f | %.2f |\n", sides[s].first.c_str(), 1e3 * t, t / nominal,
                t / one_by_one);
  }
  std::printf("(checksum %.6g)\n", sink);
  return 0;
}

}  // namespace
}  // namespace tiltopt

int main(int argc, char** argv) { return tiltopt::Main(argc, argv); }
