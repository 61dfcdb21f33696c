// What the config and problem loaders promise for any input text, checked one input at a
// time: by the libFuzzer targets (fuzz/) and, for the inputs that once broke a promise, by
// the ordinary suite (tests/io/fuzz_regression_test.cc over tests/fuzz/). An input may be
// rejected (false and a message); it must not crash, trip a sanitizer or throw, and a config
// the loader accepts must load again from its own ConfigToYaml (config_io.h: "loadable by
// LoadConfig with the same result").
//
// An input is YAML text, optionally followed by a line "---set" and one KEY=VALUE override
// per line (as --set gives them), so the fuzzer reaches the override path too.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "tiltopt/io/config_io.h"
#include "tiltopt/io/problem_io.h"

namespace tiltopt::testing {

struct LoaderInput {
  std::string yaml;
  std::vector<std::string> overrides;
};

inline LoaderInput SplitLoaderInput(const std::string& text) {
  LoaderInput in;
  static const std::string kSeparator = "\n---set\n";
  const size_t at = text.find(kSeparator);
  in.yaml = text.substr(0, at);
  if (at == std::string::npos) return in;
  size_t begin = at + kSeparator.size();
  while (begin < text.size()) {
    const size_t end = std::min(text.find('\n', begin), text.size());
    if (end > begin) in.overrides.push_back(text.substr(begin, end - begin));
    begin = end + 1;
  }
  return in;
}

// The back-ends' algorithm names, as tests/io/problem_io_test.cc lists them (neither the
// fuzz targets nor the io tests link the solvers).
inline const io::SolverCatalog& LoaderFuzzCatalog() {
  static const io::SolverCatalog catalog = {{"nlopt",
                                             {"cobyla", "bobyqa", "neldermead", "sbplx", "direct",
                                              "direct_l", "crs2", "isres", "mlsl", "slsqp", "mma"}},
                                            {"ipopt", {"ipopt"}},
                                            {"ceres", {"levenberg_marquardt", "dogleg"}}};
  return catalog;
}

// Empty when the config loader kept its promises on `text`, else what broke.
inline std::string CheckConfigLoader(const std::string& text) {
  const LoaderInput in = SplitLoaderInput(text);
  Config config;
  io::ConfigError error;
  if (!io::LoadConfigFromString(in.yaml, "fuzz.yaml", in.overrides, &config, &error)) {
    return error.message.empty() ? "rejected without a message" : "";
  }
  Config again;
  if (!io::LoadConfigFromString(io::ConfigToYaml(config), "again.yaml", {}, &again, &error)) {
    return "an accepted config does not load from its own YAML: " + error.ToString();
  }
  return "";
}

// The same for the problem loader; a relative base: resolves against `problems_dir`.
inline std::string CheckProblemLoader(const std::string& text, const std::string& problems_dir) {
  const LoaderInput in = SplitLoaderInput(text);
  io::OptimizationProblem problem;
  io::ConfigError error;
  if (!io::LoadProblemFromString(in.yaml, "fuzz.yaml", problems_dir, in.overrides,
                                 LoaderFuzzCatalog(), &problem, &error)) {
    return error.message.empty() ? "rejected without a message" : "";
  }
  return "";
}

}  // namespace tiltopt::testing
