// Verification on held-out plants: after a solve, the initial and the best point of a
// problem flown on plants the optimization never saw (a problem's `verify:` block: its own
// distributions and seed), so that a user sees whether the "optimized" design is as safe
// as the one it replaces.
#pragma once

#include <Eigen/Core>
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

struct Verification {
  int samples = 0;
  uint64_t seed = 0;
  std::vector<Distribution> distributions;
  HeldOutPoint initial, best;
  std::string warning;  // set when best.ok_fraction < initial.ok_fraction
};

// Flies every scenario of `problem` at x_initial and at x_best (solver points) on
// verify.samples plants drawn from verify.distributions with verify.seed (sample i = 1..N as
// DrawSample), the nominal plant excluded. `jobs` threads; the result does not depend on it.
Verification VerifyOnHeldOutPlants(const TiltrotorProblem& problem, const UncertaintySpec& verify,
                                   const Eigen::VectorXd& x_initial, const Eigen::VectorXd& x_best,
                                   int jobs);

// Linear interpolation between order statistics of sorted (non-empty) values, q in [0, 1].
double Percentile(const std::vector<double>& sorted, double q);

}  // namespace tiltopt::opt
