// Verification on held-out plants: after a solve, the initial and the best point of a
// problem flown on plants the optimization never saw (a problem's `verify:` block: its own
// distributions and seed), so that a user sees whether the "optimized" design is as safe
// as the one it replaces; and both points' nominal flights again under the reference
// integrator, so that a design that only works through the problem's discretization error
// (e.g. a fixed rk4 step too long for its fast initial transient) is not handed out.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "tiltopt/opt/tiltrotor_problem.h"
#include "tiltopt/opt/uncertainty.h"

namespace tiltopt::opt {

// Statistics of one objective metric over the held-out plants whose runs all ended ok.
struct HeldOutMetric {
  std::string metric;
  // Per plant: sum over the scenarios of scenario weight * metric. NaN when no plant is ok.
  double mean = 0.0, p95 = 0.0, max = 0.0;
};

struct HeldOutPoint {
  int ok = 0;                          // plants on which every scenario ended ok
  double ok_fraction = 0.0;            // ok / samples
  std::vector<HeldOutMetric> metrics;  // per distinct objective metric, in objective order
  std::vector<std::pair<std::string, int>> failures;  // status (diverged, singular) -> plants
};

// One objective metric of a point's nominal flights: sum over the scenarios of scenario
// weight * metric, as the problem integrates them and under the reference integrator (NaN
// where a run did not end ok).
struct IntegrationMetric {
  std::string metric;
  double as_posed = 0.0, refined = 0.0;
};

struct IntegrationPoint {
  // "ok", or the first failing scenario's status and name ("diverged (line)").
  std::string status_as_posed, status_refined;
  std::vector<IntegrationMetric> metrics;  // per distinct objective metric, in objective order
  double worst_relative_difference = 0.0;  // max over metrics of |refined / as_posed - 1|
};

// The reference integrator, fixed here so that a check does not move with the library's
// defaults: dopri5 at rtol = atol = 3e-7 with steps up to 0.05 s (the defaults until
// dop853 replaced it; within 5e-7 m of RK4 at h = 0.2 ms on the paper configs, README
// "Integration and accuracy").
struct IntegrationCheck {
  std::string integrator = "dopri5";
  double rtol = 3e-7, atol = 3e-7, max_step = 0.05;
  IntegrationPoint initial, best;
};

// A refined metric further than this from the problem's own (relative) makes a warning:
// the problem's integration error is then part of its result.
constexpr double kIntegrationWarnRelative = 0.01;

struct Verification {
  int samples = 0;
  uint64_t seed = 0;
  std::vector<Distribution> distributions;
  HeldOutPoint initial, best;
  IntegrationCheck integration;
  // Set when best.ok_fraction < initial.ok_fraction, when the best point's nominal flights
  // end ok as posed but not under the reference integrator, or when one of its metrics
  // moves by more than kIntegrationWarnRelative there (the reasons joined by "; ").
  std::string warning;
};

// Flies every scenario of `problem` at x_initial and at x_best (solver points) on
// verify.samples plants drawn from verify.distributions with verify.seed (sample i = 1..N as
// DrawSample), the nominal plant excluded; then the nominal flights of both points under the
// reference integrator (IntegrationCheck). `jobs` threads; the result does not depend on it.
// The runs end early when problem.stop() is raised: the result is then meaningless (the
// caller, which raised it, discards it).
Verification VerifyOnHeldOutPlants(const TiltrotorProblem& problem, const UncertaintySpec& verify,
                                   const Eigen::VectorXd& x_initial, const Eigen::VectorXd& x_best,
                                   int jobs);

// The verification `optimize` makes after a solve, shared by the command and the Python
// module: VerifyOnHeldOutPlants of the problem's initial point and the reported point x, or
// none (samples 0) without a point, with verify.samples 0, or when the run was interrupted.
// *interrupted: the solver's status says so, or problem.stop() was raised by the end (during
// the solve, after it, or during the flights, whose runs it cut short); when the solver's
// status did not say so, it becomes kInterrupted and its message says the held-out flights
// were not made. `flying` (optional) is called just before the flights, when they are made.
Verification VerifyAfterSolve(const TiltrotorProblem& problem, const UncertaintySpec& verify,
                              const Eigen::VectorXd& x, int jobs, SolverSummary* summary,
                              bool* interrupted, const std::function<void()>& flying = nullptr);

// Linear interpolation between order statistics of sorted (non-empty) values, q in [0, 1].
double Percentile(const std::vector<double>& sorted, double q);

}  // namespace tiltopt::opt
