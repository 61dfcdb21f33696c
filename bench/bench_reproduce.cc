// The whole `tiltopt reproduce` (all experiments of sections 6-7, then CSVs, PNGs and
// REPORT.md into a temporary folder), on all cores:
//
//   build/bench_reproduce
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "tiltopt/study/reproduce.h"

namespace {

void BM_ReproduceAll(benchmark::State& state) {
  tiltopt::study::ReproduceOptions o;
  o.configs_dir = std::string(TILTOPT_SOURCE_DIR) + "/configs/paper";
  const std::string dir = (std::filesystem::temp_directory_path() /
                           ("tiltopt-bench-reproduce-" + std::to_string(::getpid())))
                              .string();
  std::filesystem::create_directories(dir);
  int runs = 0;
  for (auto _ : state) {
    tiltopt::study::Reproduction r;
    tiltopt::io::ConfigError error;
    if (!tiltopt::study::Reproduce(o, &r, &error)) {
      state.SkipWithError(error.ToString().c_str());
      break;
    }
    std::string write_error;
    std::vector<std::string> warnings;
    if (!tiltopt::study::WriteReproduction(r, dir, &write_error, &warnings)) {
      state.SkipWithError(write_error.c_str());
      break;
    }
    runs = r.runs;
  }
  std::filesystem::remove_all(dir);
  state.counters["runs"] = runs;
}
BENCHMARK(BM_ReproduceAll)->Unit(benchmark::kSecond)->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
