// How fragile a design is: `tiltopt sensitivity`.
//
// Three independent analyses around one config (e.g. an optimization's best.yaml):
//  - local: exact gradients of the metrics with respect to the parameters (forward-mode AD
//    through the simulation, via opt::TiltrotorProblem), checked against central
//    differences, their elasticities d ln m / d ln p, and the eigen-decomposition of the
//    scaled Hessian of one objective metric (differences of exact gradients);
//  - one-at-a-time sweeps of each parameter over +-span with the margins: how far each may
//    move before the run stops being ok or (20) / Routh-Hurwitz (35)-(40) stop holding;
//  - Monte Carlo over uncertain parameters, by default the plant's (plant.*: the simulated
//    vehicle differs from the controller's nominal vehicle.*), seeded per sample so the
//    outcome does not depend on the number of threads.
// WriteSensitivityReport() writes REPORT.md, the CSVs behind every number and the plots.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "tiltopt/core/config.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/opt/uncertainty.h"

namespace tiltopt::study {

// Distributions and their parser are the problem layer's (opt/uncertainty.h), shared with a
// problem's `uncertainty:` and `verify:` blocks: "KEY=normal:MEAN:SD", "KEY=uniform:LO:HI"
// or "KEY=normal_rel:SD_FRACTION". The key is checked later (ResolveSensitivityOptions).
using opt::Distribution;
using opt::ParseDistribution;

// Called after each finished item of a phase (serialized): done so far, failed so far.
using SensitivityProgress = std::function<void(int done, int failed)>;

struct SensitivityOptions {
  // Parameters as config dot paths (numeric vehicle, gait or controller keys, as for
  // opt::SetConfigParameter). Empty: DefaultSensitivityParams(config).
  std::vector<std::string> params;
  // Metrics of opt::ProblemMetricNames() except max_attitude (which AD does not see).
  // Empty: sup_error, ise, iae, final_error.
  std::vector<std::string> metrics;
  std::string objective;  // metric of the Hessian; empty: metrics[0]
  double span = 0.5;      // sweeps cover [p (1 - span), p (1 + span)]
  int sweep_points = 21;  // 3 to kMaxSweepPoints
  int mc_samples = 200;   // 1 to kMaxMonteCarloSamples (about 270 MB of results at the most)
  static constexpr int kMaxSweepPoints = 10000, kMaxMonteCarloSamples = 1000000;
  uint64_t seed = 1;
  int jobs = 0;  // threads (0: one per hardware thread)
  // Empty: DefaultDistributions() (normal_rel:0.05 on the plant's vehicle parameters).
  std::vector<Distribution> distributions;
  // The Monte Carlo's samples (ComputeMonteCarlo) and the swept points of a plant.* key
  // (ComputeSweeps) in lockstep batches where they can be; false: one run per sample or
  // point. The same results either way (for timing both paths).
  bool batch_plants = true;
  // Raising *stop (SIGINT in the command) ends every run at once; the results are then
  // meaningless and the caller discards them.
  const std::atomic<bool>* stop = nullptr;
};

// The metrics SensitivityOptions::metrics may name (those AD sees: opt::ProblemMetricNames()
// but max_attitude and rotor_saturation_time).
std::vector<std::string> SensitivityMetricNames();

// controller.attitude.k1[0], k2[0], k3[0], controller.altitude.k1..k3,
// controller.position.k1[0], k2[0], gait.amplitude and gait.period (when the gait is not
// fixed), vehicle.mass, vehicle.thrust_coefficient.
std::vector<std::string> DefaultSensitivityParams(const Config& config);
std::vector<std::string> DefaultSensitivityMetrics();
// normal_rel:0.05 on plant.mass, plant.inertia[0..2], plant.thrust_coefficient,
// plant.drag_coefficient, plant.arm_length: each sample is a true vehicle that the
// controller (on the nominal vehicle.*) does not know. vehicle.* keys draw the old way
// (controller and plant together, a perfectly matched controller per sample).
std::vector<Distribution> DefaultDistributions();

// The numeric value of a config dot path ("vehicle.mass", "controller.attitude.k1[0]"; a
// whole vector path reads entry 0 and needs all entries equal). False if there is none.
bool GetConfigParameter(const Config& config, const std::string& path, double* value);

// Fills the defaults and checks every param, metric, objective, distribution key and
// number against `config`. False with *error naming the offending option.
bool ResolveSensitivityOptions(const Config& config, SensitivityOptions* options,
                               std::string* error);

// A metric of a finished run by name (final_error: the 3-D norm at t_end).
double SummaryMetric(const RunSummary& summary, const std::string& metric);

// ---- Local ------------------------------------------------------------------------------

struct LocalSensitivity {
  bool ok = false;     // the nominal run ended ok (otherwise nothing below is filled)
  std::string status;  // of the nominal run
  std::vector<std::string> params, metrics;
  std::string objective;
  Eigen::VectorXd values;         // nominal parameter values
  Eigen::VectorXd metric_values;  // per metric
  Eigen::MatrixXd gradient_ad;    // (metric, param): d metric / d param by AD
  // Per param: its gradient_ad column is by central differences instead (gait.period of the
  // periodic gait, whose switch instants set the integration grid, see ComputeLocal).
  std::vector<bool> by_differences;
  Eigen::MatrixXd gradient_fd;            // the same by central differences of the simulation
  Eigen::MatrixXd fd_resolution;          // (metric, param): what gradient_fd resolves, d/dp
  Eigen::MatrixXd fd_steps;               // (1, param): the difference step used
  Eigen::MatrixXd relative_error;         // (metric, param), see ComputeLocal
  Eigen::VectorXd max_relative_error;     // per metric
  Eigen::MatrixXd elasticity;             // p / m * dm/dp (NaN where m == 0)
  Eigen::MatrixXd hessian;                // d^2 objective / dp_i dp_j, symmetrized
  Eigen::MatrixXd scaled_hessian;         // D H D with D = diag(p) (1 where p == 0)
  Eigen::VectorXd eigenvalues;            // of scaled_hessian, ascending
  Eigen::MatrixXd eigenvectors;           // columns, unit length, largest entry positive
  std::vector<bool> poorly_determined;    // |lambda| < 1e-3 max |lambda|
  std::vector<std::string> combinations;  // each eigenvector as "0.71 k1 - 0.70 k2"
};

// Gradients from one AD run (opt::TiltrotorProblem with one MetricBound {m, upper 0} per
// metric: its constraint row is -m and its Jacobian row -dm/dp). The check differences the
// same problem's Evaluate() with h = 1e-6 |p| (not EvaluateFiniteDifference's 1e-6 max(1,
// |x|), which is larger than K_f = 8e-6 itself). relative_error = max(0, |ad - fd| - r) |p| /
// max(|fd p|, 1e-8 max_j |fd_j p_j|) (opt::RelativeError): in elasticity units, so
// comparable across params; r = fd_resolution, what the difference resolves: the entry's
// spread against the difference with h = 1e-4 |p| plus the rounding 1e-14 |m| / h, at least
// the row's median spread (in elasticity units), so that an entry the check cannot resolve
// (a zero derivative under an adaptive integrator's jitter) is not reported as an error of
// AD.
// Hessian: central differences of the AD objective gradient with h = 1e-4 |p|.
// A cat trot's period is exact by AD too: its breakpoints k T/2 and the steps that divide
// each span are carried as the scalar type. Exception: gait.period of the periodic gait
// (docs/gaits.md) also places its integration breakpoints, which are plain doubles, and
// moving them jitters the metrics at the discretization error's level: its derivative is
// good to a few % only. Its column is by central differences with h = 1e-3 |T|, checked
// against h = 3e-3 |T| (fd_steps), its Hessian row and column by differences (h = 3e-3 |T|)
// of the other, exact entries along it, its diagonal by a second difference; by_differences
// says so.
LocalSensitivity ComputeLocal(const Config& config, const SensitivityOptions& options,
                              const SensitivityProgress& progress = nullptr);

// ---- One-at-a-time sweeps ---------------------------------------------------------------

struct SweepSample {
  double value = 0.0;
  std::string status;           // ok, diverged, singular, invalid (rejected by Validate)
  std::string cause;            // why the run stopped, when not ok
  bool invertibility = false;   // (20) holds over the gait's tilt range
  bool routh = false;           // every inequality (35)-(40) holds on every axis
  std::vector<double> metrics;  // per options.metrics (NaN unless ok)
  bool good() const { return status == "ok" && invertibility && routh; }
};

// The boundary in one direction: the first swept value (from the nominal outward) where the
// criterion fails, refined by 20 bisection steps between it and the last good value.
struct Boundary {
  bool found = false;   // false: holds over the whole span ("> span")
  double value = 0.0;   // the refined boundary
  double margin = 0.0;  // (value - nominal) / |nominal|
  std::string cause;    // what fails beyond it, e.g. "diverged", "(38) k1*k2 - k3 > 0 on roll"
};

struct ParameterSweep {
  std::string param;
  double nominal = 0.0;
  bool nominal_good = false;
  std::vector<SweepSample> samples;  // ascending values
  // [0] downward, [1] upward: the first failure of anything (run ok, (20), Routh), of the
  // run alone, and of the conditions alone.
  Boundary any[2], run[2], conditions[2];
};

// Simulates every parameter at sweep_points values uniformly over [p (1 - span), p (1 +
// span)] (values <= 0 dropped for the keys that must be positive: vehicle, gains, period),
// then finds and refines the boundaries, all on options.jobs threads. `progress` counts the
// swept points, then one item per (parameter, direction) boundary search.
std::vector<ParameterSweep> ComputeSweeps(const Config& config, const SensitivityOptions& options,
                                          const SensitivityProgress& progress = nullptr);

// ---- Monte Carlo ------------------------------------------------------------------------

struct MonteCarloSample {
  std::vector<double> values;   // per distribution
  std::string status;           // ok, diverged, singular, invalid
  std::string cause;            // FailureCause() of the run, "invalid", or "" when ok
  std::vector<double> metrics;  // per metric (NaN unless ok)
};

struct MetricStats {
  int count = 0;                                                         // ok runs
  double mean = 0, std = 0, min = 0, p5 = 0, p50 = 0, p95 = 0, max = 0;  // NaN when count == 0
};

struct MonteCarloResult {
  std::vector<std::string> keys, metrics;
  std::vector<MonteCarloSample> samples;
  std::vector<MetricStats> stats;  // per metric, over ok runs
  int ok = 0, diverged = 0, singular = 0, invalid = 0;
  std::vector<std::pair<std::string, int>> causes;  // failed samples per cause, most first
};

// Which model the Monte Carlo perturbs, from its keys: "plant" (plant.* only: the controller
// stays nominal), "vehicle" (vehicle.*: controller and plant together), "mixed".
std::string DrawnModel(const std::vector<std::string>& keys);

// Sample i draws every distribution in order from std::mt19937_64 seeded by seed_seq{seed
// (two 32-bit halves), i}; a value <= 0 of a key that must be positive is drawn again (up
// to 1000 times, then the sample is `invalid`). Percentiles interpolate linearly between
// order statistics. Identical for any jobs. When every key is a plant.* key and the
// integrator rk4 (CanBatchPlants), the samples run kPlantLanes at a time in lockstep
// (RunSampledPlants, plant_batch.h), bit for bit the runs of the per-sample path.
MonteCarloResult ComputeMonteCarlo(const Config& config, const SensitivityOptions& options,
                                   const SensitivityProgress& progress = nullptr);

// ---- Report -----------------------------------------------------------------------------

// What was computed (a null pointer: that analysis was skipped).
struct SensitivityResults {
  const LocalSensitivity* local = nullptr;
  const std::vector<ParameterSweep>* sweeps = nullptr;
  const MonteCarloResult* monte_carlo = nullptr;
};

// The fixed file names (REPORT.md, config.yaml, gradients.csv, ...); the per-parameter
// sweep_*.csv/png and per-metric mc_*.png come on top.
std::vector<std::string> SensitivityResultFiles();
inline constexpr char kSensitivityReport[] = "REPORT.md";
// "sweep_controller.attitude.k1_0" for controller.attitude.k1[0] (no brackets in names).
std::string SweepFileStem(const std::string& param);

// Writes everything into `dir` (which must exist). *written gets each file written, *notes
// the plots that were skipped or failed (never an error). False on an I/O error (*error).
bool WriteSensitivityReport(const std::string& dir, const Config& config,
                            const SensitivityOptions& options, const SensitivityResults& results,
                            std::vector<std::string>* written, std::vector<std::string>* notes,
                            std::string* error);

}  // namespace tiltopt::study
