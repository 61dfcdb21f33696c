// Speed of the simulation kernel against the hand-written loop of reference_loop.h, as
// ratios measured in one run (runs interleaved, so that load from other processes hits both
// sides alike), printed as one table:
//
//   build/bench_kernel [--reps N] [--quick] [--defaults-only] [--only TEXT] [--set KEY=VALUE]...
//
//  1. per gait (line reference, 100 s, RK4 at h = 5 ms): tiltopt and the hand-written loop,
//     wall time and ns per right-hand side, and their ratio (goal <= 1);
//  2. per paper config (configs/paper/), the default integrator settings: wall time against
//     the hand-written loop at h = 5 ms (goal <= 0.5), and the final and sup error against a
//     converged reference, RK4 at h = 0.2 ms (goal <= 1e-6 m), with RHS evaluations and
//     rejected steps; --quick skips this part, --defaults-only runs only it, --only TEXT on
//     the configs whose name contains TEXT, --set KEY=VALUE (config keys, as `tiltopt
//     simulate --set`) with other settings than the defaults;
//  3. gradients: one run with ceres::Jet<double, k> (k directions) against one plain run
//     (goal <= 1 + k/2), the default integrator or --set's (kernel_jet_runs.cc);
//  4. memory: peak RSS of `tiltopt sensitivity --no-local --no-sweeps --samples 1000`
//     (goal < 50 MB).
// Times are the thread's CPU time (not wall time), medians over --reps (default 7)
// interleaved repetitions; each ratio is the median of the per-repetition ratios.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "kernel_jet_runs.h"
#include "reference_loop.h"
#include "tiltopt/core/config.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/core/simulation.h"
#include "tiltopt/io/config_io.h"

namespace {

using Clock = std::chrono::steady_clock;

// CPU time of this thread: on a machine shared with other jobs, wall time also counts the
// time the thread waited for a core, which hits the two sides of a ratio unequally.
double ThreadSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double Seconds(const std::function<void()>& f) {
  const double start = ThreadSeconds();
  f();
  return ThreadSeconds() - start;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Interleaved repetitions of a and b: median times and the median of the ratios a / b.
struct Pair {
  double a = 0.0, b = 0.0, ratio = 0.0;
};
Pair Compare(int reps, const std::function<void()>& a, const std::function<void()>& b) {
  std::vector<double> ta, tb, r;
  a();  // warm-up (caches, page faults)
  b();
  for (int i = 0; i < reps; ++i) {
    ta.push_back(Seconds(a));
    tb.push_back(Seconds(b));
    r.push_back(ta.back() / tb.back());
  }
  return {Median(ta), Median(tb), Median(r)};
}

tiltopt::Config LineFlight(const char* gait) {
  tiltopt::Config c;
  c.gait.type = gait;
  c.reference.type = "line";
  c.sim.integrator = "rk4";
  c.sim.step = 0.005;
  c.output.trajectory = false;
  return c;
}

void SameStepTable(int reps) {
  std::printf("\n1. Same step: line, 100 s, RK4 h = 5 ms (goal: ratio <= 1.0)\n");
  std::printf(
      "| gait | tiltopt [ms] | hand-written [ms] | ratio | tiltopt ns/RHS | hand ns/RHS |\n");
  std::printf("|---|---|---|---|---|---|\n");
  for (const char* gait : {"fixed", "cat_trot_instant", "cat_trot_continuous"}) {
    const tiltopt::Config c = LineFlight(gait);
    const tiltopt_bench::HandLoopInput in = tiltopt_bench::HandLoopInputFromConfig(c);
    long toolkit_evals = 0, hand_evals = 0;
    const Pair p = Compare(
        reps, [&] { toolkit_evals = tiltopt::Simulate(c).rhs_evaluations; },
        [&] { hand_evals = tiltopt_bench::RunHandWrittenLoop(in).evaluations; });
    std::printf("| %s | %.2f | %.2f | **%.2f** | %.0f | %.0f |\n", gait, 1e3 * p.a, 1e3 * p.b,
                p.ratio, 1e9 * p.a / static_cast<double>(toolkit_evals),
                1e9 * p.b / static_cast<double>(hand_evals));
  }
}

void DefaultsTable(int reps, const std::vector<std::string>& overrides, const std::string& only) {
  std::printf(
      "\n2. Default integrator settings on every paper config (goal: time ratio <= 0.5 "
      "against the hand-written loop at h = 5 ms; |difference| to RK4 h = 0.2 ms "
      "<= 1e-6 m)\n");
  tiltopt::Config defaults;
  tiltopt::io::ConfigError defaults_error;
  if (!tiltopt::io::LoadConfig("", overrides, &defaults, &defaults_error)) {
    std::printf("bad --set: %s\n", defaults_error.ToString().c_str());
    return;
  }
  std::printf("defaults: sim.integrator = %s, rtol = %g, atol = %g, step = %g s, max_step = %g s\n",
              defaults.sim.integrator.c_str(), defaults.sim.rtol, defaults.sim.atol,
              defaults.sim.step, defaults.sim.max_step);
  std::printf(
      "| config | default [ms] | hand h = 5 ms [ms] | ratio | RHS evals | rejected | final "
      "error diff [m] | sup error diff [m] |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  std::vector<std::string> files;  // every paper config but the diverging printed gains
  for (const auto& e :
       std::filesystem::directory_iterator(std::string(TILTOPT_SOURCE_DIR) + "/configs/paper")) {
    if (e.path().extension() == ".yaml" && e.path().stem() != "printed_gains" &&
        e.path().stem().string().find(only) != std::string::npos) {
      files.push_back(e.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  double worst_ratio = 0.0, worst_error = 0.0;
  for (const std::string& file : files) {
    tiltopt::io::ConfigError error;
    tiltopt::Config c;
    if (!tiltopt::io::LoadConfig(file, overrides, &c, &error)) {
      std::printf("cannot load %s: %s\n", file.c_str(), error.ToString().c_str());
      continue;
    }
    c.output.trajectory = false;
    tiltopt::Config hand_config = c;
    hand_config.sim.integrator = "rk4";
    hand_config.sim.step = 0.005;
    const tiltopt_bench::HandLoopInput in = tiltopt_bench::HandLoopInputFromConfig(hand_config);
    tiltopt::RunSummary s;
    const Pair p = Compare(
        reps, [&] { s = tiltopt::Simulate(c); }, [&] { tiltopt_bench::RunHandWrittenLoop(in); });
    tiltopt::Config fine = c;
    fine.sim.integrator = "rk4";
    fine.sim.step = 2e-4;
    const tiltopt::RunSummary ref = tiltopt::Simulate(fine);
    const double final_diff = (s.final_error - ref.final_error).norm();
    const double sup_diff = std::abs(s.sup_error - ref.sup_error);
    worst_ratio = std::max(worst_ratio, p.ratio);
    worst_error = std::max({worst_error, final_diff, sup_diff});
    std::printf("| %s | %.2f | %.2f | %.2f | %ld | %ld | %.1e | %.1e |\n",
                std::filesystem::path(file).stem().string().c_str(), 1e3 * p.a, 1e3 * p.b, p.ratio,
                s.rhs_evaluations, s.rejected_steps, final_diff, sup_diff);
  }
  std::printf("worst: time ratio %.2f, difference %.1e m\n", worst_ratio, worst_error);
}

template <int K>
void GradientRow(int reps, const tiltopt::Config& c) {
  const Pair p = Compare(
      reps, [&] { tiltopt_bench::RunSeededJetFlight(K, c); },
      [&] { tiltopt_bench::RunPlainFlight(c); });
  std::printf("| %d | %.2f | %.2f | **%.2f** | %.1f |\n", K, 1e3 * p.a, 1e3 * p.b, p.ratio,
              1.0 + 0.5 * K);
}

void GradientTable(int reps, const std::vector<std::string>& overrides) {
  std::printf(
      "\n3. Gradients: one run with k Jet directions against one plain run (line, "
      "continuous cat trot, 100 s, default integrator settings or --set; goal: ratio <= 1 + "
      "k/2)\n");
  tiltopt::Config c;
  tiltopt::io::ConfigError error;
  if (!tiltopt::io::LoadConfig("", overrides, &c, &error)) {
    std::printf("bad --set: %s\n", error.ToString().c_str());
    return;
  }
  std::printf("sim.integrator = %s\n", c.sim.integrator.c_str());
  std::printf("| k | Jet run [ms] | plain run [ms] | ratio | goal |\n|---|---|---|---|---|\n");
  c.gait.type = "cat_trot_continuous";
  c.reference.type = "line";
  GradientRow<1>(reps, c);
  GradientRow<4>(reps, c);
  GradientRow<8>(reps, c);
  GradientRow<16>(reps, c);
}

void MemoryRow() {
  std::printf("\n4. Memory (goal: < 50 MB)\n");
  const std::string dir = (std::filesystem::temp_directory_path() /
                           ("tiltopt-bench-kernel-" + std::to_string(::getpid())))
                              .string();
  const std::string command = std::string(TILTOPT_BINARY) +
                              " sensitivity --no-local --no-sweeps --samples 1000 --out " + dir +
                              " >/dev/null 2>&1";
  const auto start = Clock::now();
  const int rc = std::system(command.c_str());
  const double wall = std::chrono::duration<double>(Clock::now() - start).count();
  std::filesystem::remove_all(dir);
  rusage usage{};
  getrusage(RUSAGE_CHILDREN, &usage);  // the largest of the children (sh, tiltopt)
  std::printf("| run | peak RSS [MB] | wall [s] | exit |\n|---|---|---|---|\n");
  std::printf("| tiltopt sensitivity --no-local --no-sweeps --samples 1000 | %.1f | %.2f | %d |\n",
              static_cast<double>(usage.ru_maxrss) / 1024.0, wall, WEXITSTATUS(rc));
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 7;
  bool quick = false, defaults_only = false;
  std::string only;                    // --only TEXT: part 2 on the configs whose name has it
  std::vector<std::string> overrides;  // --set KEY=VALUE: parts 2 and 3 with other settings
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--reps" && i + 1 < argc) {
      reps = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--quick") {
      quick = true;
    } else if (a == "--defaults-only") {
      defaults_only = true;
    } else if (a == "--only" && i + 1 < argc) {
      only = argv[++i];
    } else if (a == "--set" && i + 1 < argc) {
      overrides.push_back(argv[++i]);
    } else {
      std::fprintf(stderr,
                   "usage: bench_kernel [--reps N] [--quick] [--defaults-only] [--only TEXT] "
                   "[--set KEY=VALUE]...\n");
      return 2;
    }
  }
  std::printf("bench_kernel: thread CPU time, medians of %d interleaved repetitions\n", reps);
  if (defaults_only) {
    DefaultsTable(reps, overrides, only);
    return 0;
  }
  SameStepTable(reps);
  if (!quick) DefaultsTable(std::max(1, reps / 2), overrides, only);
  GradientTable(std::max(1, reps / 2), overrides);
  MemoryRow();
  return 0;
}
