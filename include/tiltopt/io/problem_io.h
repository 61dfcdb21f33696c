// Strict YAML loading of optimization problems (problems/*.yaml) for `tiltopt optimize` and
// `tiltopt gradient-check` (yaml-cpp stays out of this header).
//
// A problem file names a base config (or the built-in defaults), an inline partial config on
// top of it, scenarios (each a weight and dot-path overrides, as --set), the free parameters
// (config dot paths with bounds, initial value, optional log scaling, roll/pitch optionally
// tied by listing several paths), the objective (weighted metrics), the constraints and the
// solver block. The schema is in problems/README.md. As for configs, unknown keys are
// rejected with the closest valid key suggested, and every error names the file, the line
// and the key; `--set KEY=VALUE` overrides problem keys by dot path before the strict load.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "tiltopt/core/config.h"
#include "tiltopt/io/config_io.h"  // ConfigError
#include "tiltopt/opt/problem.h"
#include "tiltopt/opt/tiltrotor_problem.h"

namespace tiltopt::io {

// The back-ends the loader may accept and, for each, the algorithm names it takes
// (opt::Solver::algorithms()). The io layer does not link the solver libraries, so the
// command that does builds this list; tests may pass their own.
using SolverCatalog = std::vector<std::pair<std::string, std::vector<std::string>>>;

// A loaded problem: everything needed to construct opt::TiltrotorProblem and run a solver.
struct OptimizationProblem {
  std::string source;         // the problem file, or kDefaultProblemSource
  std::string base;           // the resolved base config path; empty: built-in defaults
  opt::ProblemSpec spec;      // validated by opt::ValidateProblemSpec
  std::string backend;        // "nlopt", "ipopt", "ceres"
  opt::SolverOptions solver;  // algorithm, tolerances, limits, seed (stop left unset)
  int multistart = 1;         // number of starts (1 to kMaxStarts)
  static constexpr int kMaxStarts = 10000;  // a bound on the run's memory and time
  // Held-out plants for the verification after the solve (`verify:`; samples 0: none):
  // default 200 samples, the uncertainty's distributions (else the plant defaults), a seed
  // other than the optimization's.
  opt::UncertaintySpec verify;
  // Lines of the problem file for reports (0 when unknown or set by --set).
  std::vector<int> parameter_lines;
  std::vector<int> objective_lines;
};

// Source name of the embedded default problem in messages and reports.
inline constexpr char kDefaultProblemSource[] = "<default problem>";

// The text of problems/default.yaml, compiled in (a test checks that the two are equal).
const char* DefaultProblemYaml();

// The default algorithm of a back-end when the solver block names none: nlopt cobyla,
// ipopt ipopt, ceres levenberg_marquardt; otherwise the catalog's first.
std::string DefaultAlgorithm(const std::string& backend, const SolverCatalog& catalog);

// Loads the problem at `path` (empty: the embedded default problem), applying `overrides`
// ("KEY=VALUE", problem keys by dot path such as solver.max_evaluations or
// parameters[0].initial) first. Relative `base:` paths are taken from the problem file's
// directory. Returns false and fills *error on the first problem found.
bool LoadProblem(const std::string& path, const std::vector<std::string>& overrides,
                 const SolverCatalog& catalog, OptimizationProblem* problem, ConfigError* error);

// The same from YAML text; `base_dir` resolves a relative `base:`.
bool LoadProblemFromString(const std::string& yaml, const std::string& source_name,
                           const std::string& base_dir, const std::vector<std::string>& overrides,
                           const SolverCatalog& catalog, OptimizationProblem* problem,
                           ConfigError* error);

// The value of a config at a parameter path ("gait.period", "controller.attitude.k1[0]"; a
// whole vector path gives its first entry). False if the path names no numeric value.
bool ConfigParameterValue(const Config& config, const std::string& path, double* value);

}  // namespace tiltopt::io
