// Batched runs (issue 11): 16 sampled plants in lockstep (core/batched.h) against one
// nominal run and against the same 16 plants run one by one, all on one thread, as ratios
// measured in the same run: the three sides interleaved, thread CPU time, medians. Then the
// Monte Carlo of `tiltopt sensitivity` (study::ComputeMonteCarlo) on the default config with
// rk4 and on the line, default plant distributions, one thread, with and without lockstep
// batches (kPlantLanes wide, plant_batch.h), and the same drawn plants through RunBatchedRk4
// at two other widths (--mc-samples 0: skipped).
//
//   build/bench_batched [--reps N] [--duration S] [--mc-samples N]
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "tiltopt/core/batched.h"
#include "tiltopt/opt/tiltrotor_problem.h"
#include "tiltopt/study/sensitivity.h"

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

using Sides = std::vector<std::pair<std::string, std::function<void()>>>;

// Each side once per rep, interleaved: the median of `clock`'s time per side.
std::vector<double> MedianTimes(const Sides& sides, int reps, double (*clock)()) {
  std::vector<std::vector<double>> times(sides.size());
  for (int r = 0; r < reps; ++r) {
    for (size_t s = 0; s < sides.size(); ++s) {
      const double t0 = clock();
      sides[s].second();
      times[s].push_back(clock() - t0);
    }
  }
  std::vector<double> medians;
  for (const std::vector<double>& t : times) medians.push_back(Median(t));
  return medians;
}

double ProcessSeconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// The Monte Carlo of `tiltopt sensitivity --samples n --jobs 1 --no-local --no-sweeps` on
// config c (rk4), per-sample and batched, and its plants (drawn as ComputeMonteCarlo draws
// them) through RunBatchedRk4 at widths 4 and 8.
void MonteCarloSides(const char* name, const Config& c, int n, int reps, double* sink) {
  study::SensitivityOptions o;
  o.mc_samples = n;
  o.jobs = 1;
  std::string error;
  if (!study::ResolveSensitivityOptions(c, &o, &error)) std::abort();
  std::vector<double> nominal(o.distributions.size());
  for (size_t k = 0; k < nominal.size(); ++k) {
    study::GetConfigParameter(c, o.distributions[k].key, &nominal[k]);
  }
  std::vector<PlantConfig> plants;
  for (int i = 0; i < n; ++i) {
    Config s = c;
    const std::vector<double> v = opt::DrawSample(o.distributions, nominal, o.seed, i);
    for (size_t k = 0; k < v.size(); ++k) opt::SetConfigParameter(&s, o.distributions[k].key, v[k]);
    plants.push_back(s.plant);
  }
  const RunOptions options = RunOptions::FromConfig(c.sim);
  study::SensitivityOptions unbatched = o;
  unbatched.batch_plants = false;
  const Sides sides = {
      {"per sample", [&] { *sink += study::ComputeMonteCarlo(c, unbatched).stats[0].mean; }},
      {"batched", [&] { *sink += study::ComputeMonteCarlo(c, o).stats[0].mean; }},
      {"its plants, RunBatchedRk4<4>",
       [&] { *sink += Checksum(RunBatchedRk4<4>(c, plants, options)); }},
      {"its plants, RunBatchedRk4<8>",
       [&] { *sink += Checksum(RunBatchedRk4<8>(c, plants, options)); }},
  };
  const std::vector<double> t = MedianTimes(sides, reps, &ProcessSeconds);
  const study::MonteCarloResult r = study::ComputeMonteCarlo(c, o);
  std::printf(
      "\nMonte Carlo, %s, %d plant samples (%d ok), --jobs 1; process CPU, median of %d\n"
      "| side | time [s] | / per sample |\n|---|---|---|\n",
      name, n, r.ok, reps);
  for (size_t s = 0; s < sides.size(); ++s) {
    std::printf("| %s | %.3f | %.3f |\n", sides[s].first.c_str(), t[s], t[s] / t[0]);
  }
}

int Main(int argc, char** argv) {
  int reps = 7, mc_samples = 200;
  double duration = 100.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--reps") == 0) reps = std::atoi(argv[i + 1]);
    if (std::strcmp(argv[i], "--duration") == 0) duration = std::atof(argv[i + 1]);
    if (std::strcmp(argv[i], "--mc-samples") == 0) mc_samples = std::atoi(argv[i + 1]);
  }
  const Config c = BaseConfig(duration);
  const RunOptions options = RunOptions::FromConfig(c.sim);
  const std::vector<PlantConfig> plants = Plants(c, 16);
  double sink = 0.0;
  const Sides sides = {
      {"one nominal run", [&] { sink += Alone(c, PlantConfig()).ise; }},
      {"16 runs one by one",
       [&] {
         for (const PlantConfig& p : plants) sink += Alone(c, p).ise;
       }},
      {"16 batched, Lanes<16>", [&] { sink += Checksum(RunBatchedRk4<16>(c, plants, options)); }},
      {"16 batched, 2 x Lanes<8>", [&] { sink += Checksum(RunBatchedRk4<8>(c, plants, options)); }},
      {"16 batched, 4 x Lanes<4>", [&] { sink += Checksum(RunBatchedRk4<4>(c, plants, options)); }},
      {"16 batched, 8 x Lanes<2>", [&] { sink += Checksum(RunBatchedRk4<2>(c, plants, options)); }},
  };
  const std::vector<double> times = MedianTimes(sides, reps, &ThreadSeconds);
  const double nominal = times[0], one_by_one = times[1];
  std::printf("line, cat_trot_continuous, %.0f s, rk4 h = 5 ms; thread CPU, median of %d\n",
              duration, reps);
  std::printf(
      "| side | time [ms] | / one nominal run | / 16 runs one by one |\n|---|---|---|---|\n");
  for (size_t s = 0; s < sides.size(); ++s) {
    const double t = times[s];
    std::printf("| %s | %.2f | %.2f | %.2f |\n", sides[s].first.c_str(), 1e3 * t, t / nominal,
                t / one_by_one);
  }
  if (mc_samples > 0) {
    Config defaults;  // the setpoint with the fixed gait, whose samples often fail (README)
    defaults.sim.integrator = "rk4";
    MonteCarloSides("the default config with rk4", defaults, mc_samples, reps, &sink);
    MonteCarloSides("the line above", c, mc_samples, reps, &sink);
  }
  std::printf("(checksum %.6g)\n", sink);
  return 0;
}

}  // namespace
}  // namespace tiltopt

int main(int argc, char** argv) { return tiltopt::Main(argc, argv); }
