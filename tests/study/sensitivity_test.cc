// Tests of the sensitivity analyses (study/sensitivity.h) against independent computations:
// central differences of core Simulate, the closed-form Routh boundary of the attitude PD,
// and Monte Carlo reruns with other thread counts and seeds. Flights are a few seconds
// long to keep the suite fast.
#include "tiltopt/study/sensitivity.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "tiltopt/core/plant_batch.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/opt/tiltrotor_problem.h"

namespace tiltopt::study {
namespace {

Config Short(Config c) {
  c.sim.duration = 6.0;
  c.sim.settle_time = 3.0;
  return c;
}

Config LineContinuous() {
  Config c;
  c.reference.type = "line";
  c.gait.type = "cat_trot_continuous";
  c.gait.period = 2.0;
  return Short(c);
}

Config SetpointFixed() { return Short(Config{}); }  // the default flight: fixed gait, rho 0.65

Config CircleFromEdge() {
  Config c;
  c.reference.type = "circle";
  c.gait.type = "cat_trot_continuous";
  c.initial.position = Eigen::Vector3d(5.0, 0.0, 0.0);
  return Short(c);
}

double Metric(const Config& base, const std::string& key, double value, const std::string& m) {
  Config c = base;
  EXPECT_TRUE(opt::SetConfigParameter(&c, key, value)) << key;
  const RunSummary s = Simulate(c);
  EXPECT_EQ(s.status, RunStatus::kOk) << key << " = " << value;
  return SummaryMetric(s, m);
}

struct Case {
  const char* name;
  Config config;
  std::vector<std::string> params;
};

// AD gradients and elasticities against central differences of Simulate computed here,
// independently of TiltrotorProblem. The AD derivative is exact for the discretized flight
// (the same steps: the adaptive step control reads values only), so the only error is the
// difference's: with h = 1e-4 |p| the truncation
// error is ~(1e-4)^2 relative and the rounding ~1e-16 / 1e-4 = 1e-12 relative, so 1e-5 (of
// the largest |dm/dp p| of the metric, plus 1e-5 of the entry itself) leaves room for large
// third derivatives without letting a wrong derivative (off by far more) pass.
TEST(Sensitivity, GradientsAndElasticitiesMatchDifferencesOfSimulate) {
  const std::vector<Case> cases = {
      {"line, continuous gait",
       LineContinuous(),
       {"controller.attitude.k2[0]", "controller.position.k2[0]", "gait.period", "vehicle.mass"}},
      {"setpoint, fixed gait",
       SetpointFixed(),
       {"controller.attitude.k1[0]", "controller.altitude.k1", "vehicle.thrust_coefficient"}},
      {"circle from [5,0,0]",
       CircleFromEdge(),
       {"controller.position.k1[0]", "gait.amplitude", "vehicle.mass"}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    SensitivityOptions o;
    o.params = c.params;
    o.metrics = {"ise", "iae", "final_error", "sup_error"};
    o.jobs = 2;
    std::string error;
    ASSERT_TRUE(ResolveSensitivityOptions(c.config, &o, &error)) << error;
    const LocalSensitivity l = ComputeLocal(c.config, o);
    ASSERT_TRUE(l.ok) << l.status;
    for (size_t k = 0; k < o.metrics.size(); ++k) {
      const std::string& m = o.metrics[k];
      const double m0 = SummaryMetric(Simulate(c.config), m);
      EXPECT_NEAR(l.metric_values[k], m0, 1e-12 * std::abs(m0)) << m;
      std::vector<double> fd(c.params.size()), elast(c.params.size());
      double row_scale = 0.0;
      for (size_t j = 0; j < c.params.size(); ++j) {
        const double p = l.values[j];
        // gait.period of a cat trot included: its breakpoints move with T in the AD run too.
        // Its elasticities reach -10 (final_error), so its log difference takes a smaller
        // step (3e-5 |T|: truncation 1e-5 relative at 1e-4, 10x less here; rounding ~1e-14 /
        // 3e-5 still far below the tolerance).
        const double h = (c.params[j] == "gait.period" ? 3e-5 : 1e-4) * std::abs(p);
        const double mp = Metric(c.config, c.params[j], p + h, m);
        const double mm = Metric(c.config, c.params[j], p - h, m);
        fd[j] = (mp - mm) / (2 * h);
        // d ln m / d ln p by differences of logs: independent of the p / m * dm/dp formula.
        elast[j] = (std::log(mp) - std::log(mm)) / (std::log(p + h) - std::log(p - h));
        row_scale = std::max(row_scale, std::abs(fd[j] * p));
      }
      for (size_t j = 0; j < c.params.size(); ++j) {
        const double p = std::abs(l.values[j]);
        EXPECT_NEAR(l.gradient_ad(k, j) * p, fd[j] * p, 1e-5 * (row_scale + std::abs(fd[j] * p)))
            << m << " / " << c.params[j];
        EXPECT_NEAR(l.elasticity(k, j), elast[j], 1e-5 * (1.0 + std::abs(elast[j])))
            << m << " / " << c.params[j];
        // The report's own check (differences through TiltrotorProblem, h = 1e-6 |p|) agrees.
        EXPECT_LT(l.relative_error(k, j), 1e-3) << m << " / " << c.params[j];
        EXPECT_FALSE(l.by_differences[j]);  // AD on every parameter, the period included
      }
    }
    // The Hessian is symmetric and its eigenvectors orthonormal.
    ASSERT_EQ(l.eigenvalues.size(), static_cast<Eigen::Index>(c.params.size()));
    EXPECT_TRUE(l.hessian.isApprox(l.hessian.transpose()));
    const Eigen::MatrixXd vtv = l.eigenvectors.transpose() * l.eigenvectors;
    EXPECT_TRUE(vtv.isApprox(Eigen::MatrixXd::Identity(vtv.rows(), vtv.cols()), 1e-10));
  }
}

// The report's difference check under the default config's adaptive integrator (dop853,
// 100 s setpoint): its step choices jitter the metrics, and an entry whose derivative is zero
// differences to ~1e-7 where AD says ~1e-11. Measured with the former rule, |ad - fd| |p| /
// max(|fd p|, 1e-8 of the row), those entries read 1.0-1.1. With the difference's resolution
// subtracted every entry here is below 1e-2 (measured at most 5.1e-3; the jitter is not the
// same at the two steps, so a resolution estimated from them is good to a factor of a few),
// while the check still resolves the row's real
// derivative (position k2, elasticity -0.84) to 1e-3 of itself and AD matches an independent
// central difference of Simulate there (h = 1e-4 |p|: jitter / h ~ 1e-6 relative, so 1e-4).
// Under rk4 (a fixed grid: a smooth function of p) the resolution stays at the rounding
// level, at most 1e-6 of the row's largest entry: the check is as strict as before there.
TEST(Sensitivity, DifferenceCheckSubtractsOnlyWhatTheDifferenceCannotResolve) {
  SensitivityOptions o;
  o.params = {"controller.attitude.k1[0]", "controller.altitude.k2", "controller.position.k2[0]",
              "vehicle.mass", "vehicle.thrust_coefficient"};
  o.metrics = {"sup_error", "ise"};
  o.jobs = 2;
  for (const char* integrator : {"dop853", "rk4"}) {
    SCOPED_TRACE(integrator);
    Config c;
    c.sim.integrator = integrator;
    std::string error;
    ASSERT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
    const LocalSensitivity l = ComputeLocal(c, o);
    ASSERT_TRUE(l.ok) << l.status;
    for (size_t k = 0; k < o.metrics.size(); ++k) {
      double row_scale = 0.0;
      for (size_t j = 0; j < o.params.size(); ++j) {
        row_scale = std::max(row_scale, std::abs(l.gradient_fd(k, j) * l.values[j]));
      }
      for (size_t j = 0; j < o.params.size(); ++j) {
        EXPECT_LT(l.relative_error(k, j), 1e-2) << o.metrics[k] << " / " << o.params[j];
        if (std::string(integrator) == "rk4") {
          EXPECT_LE(l.fd_resolution(k, j) * std::abs(l.values[j]), 1e-6 * row_scale)
              << o.metrics[k] << " / " << o.params[j];
        }
      }
      const int jp = 2;  // controller.position.k2[0]
      EXPECT_LE(l.fd_resolution(k, jp), 1e-3 * std::abs(l.gradient_fd(k, jp))) << o.metrics[k];
      const double p = l.values[jp], h = 1e-4 * p;
      const double fd = (Metric(c, o.params[jp], p + h, o.metrics[k]) -
                         Metric(c, o.params[jp], p - h, o.metrics[k])) /
                        (2 * h);
      EXPECT_NEAR(l.gradient_ad(k, jp), fd, 1e-4 * std::abs(fd)) << o.metrics[k];
    }
  }
}

// The periodic gait's period still places breakpoints that AD does not see (plain doubles):
// ComputeLocal takes that one column by central differences (h = 1e-3 |T|) and says so,
// every other column by AD. Reference: central differences of Simulate computed here with
// the same step (so both carry the same truncation error; 1e-6 of the row's scale is the
// rounding of a difference at that step), and the report's own check (h = 3e-3 |T|), which
// agrees to the truncation level of the larger step (a few %).
TEST(Sensitivity, PeriodicGaitPeriodIsDifferenced) {
  Config c = LineContinuous();
  c.gait.type = "periodic";
  c.gait.waveform = "smooth_square";
  c.gait.pattern = "cat_trot";
  SensitivityOptions o;
  o.params = {"gait.period", "controller.attitude.k2[0]"};
  o.metrics = {"ise"};
  o.jobs = 2;
  std::string error;
  ASSERT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
  const LocalSensitivity l = ComputeLocal(c, o);
  ASSERT_TRUE(l.ok) << l.status;
  ASSERT_EQ(l.by_differences.size(), 2u);
  EXPECT_TRUE(l.by_differences[0]);
  EXPECT_FALSE(l.by_differences[1]);
  const double T = l.values[0], h = 1e-3 * T;
  const double fd =
      (Metric(c, "gait.period", T + h, "ise") - Metric(c, "gait.period", T - h, "ise")) / (2 * h);
  EXPECT_NEAR(l.gradient_ad(0, 0), fd, 1e-6 * std::abs(fd));
  EXPECT_LT(l.relative_error(0, 0), 5e-2);
}

// An exact redundancy: scaling m, K_f, K_m and I_B by one factor leaves F / m, I_B^-1 tau
// and the hover rotor speed unchanged, and the controller inverts the same model, so the
// closed loop flies the same trajectory: the elasticities must sum to zero (f(c p) = f(p)
// gives p . grad f = 0), while each alone is not small.
TEST(Sensitivity, ElasticitiesOfRedundantVehicleScalingSumToZero) {
  const Config c = LineContinuous();
  SensitivityOptions o;
  o.params = {"vehicle.mass",       "vehicle.thrust_coefficient", "vehicle.drag_coefficient",
              "vehicle.inertia[0]", "vehicle.inertia[1]",         "vehicle.inertia[2]"};
  o.metrics = {"ise", "final_error"};
  o.jobs = 2;
  std::string error;
  ASSERT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
  const LocalSensitivity l = ComputeLocal(c, o);
  ASSERT_TRUE(l.ok);
  for (int k = 0; k < 2; ++k) {
    double sum = 0.0, largest = 0.0;
    for (int j = 0; j < 6; ++j) {
      sum += l.elasticity(k, j);
      largest = std::max(largest, std::abs(l.elasticity(k, j)));
    }
    EXPECT_GT(largest, 1e-3) << o.metrics[k];
    EXPECT_LT(std::abs(sum), 1e-6 * largest) << o.metrics[k];
  }
}

// The Hessian against second differences of Simulate computed here (h = 1e-3 |p|: the
// truncation error is ~1e-6 relative, rounding ~1e-16 / 1e-6 = 1e-10, so 1e-4 of the
// largest entry is a safe bound); and a parameter the flight ignores (gait.amplitude of a
// fixed gait) gives an exactly zero eigenvalue, flagged and named.
TEST(Sensitivity, HessianMatchesSecondDifferencesAndNamesTheNullDirection) {
  const Config c = SetpointFixed();
  SensitivityOptions o;
  o.params = {"controller.position.k1[0]", "controller.position.k2[0]", "gait.amplitude"};
  o.metrics = {"ise"};
  o.jobs = 2;
  std::string error;
  ASSERT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
  const LocalSensitivity l = ComputeLocal(c, o);
  ASSERT_TRUE(l.ok);
  auto f = [&](double d0, double d1) {
    Config x = c;
    opt::SetConfigParameter(&x, o.params[0], l.values[0] + d0);
    opt::SetConfigParameter(&x, o.params[1], l.values[1] + d1);
    return Simulate(x).ise;
  };
  const double h0 = 1e-3 * l.values[0], h1 = 1e-3 * l.values[1];
  const double f0 = f(0, 0);
  Eigen::Matrix2d fd;
  fd(0, 0) = (f(h0, 0) - 2 * f0 + f(-h0, 0)) / (h0 * h0);
  fd(1, 1) = (f(0, h1) - 2 * f0 + f(0, -h1)) / (h1 * h1);
  fd(0, 1) = fd(1, 0) = (f(h0, h1) - f(h0, -h1) - f(-h0, h1) + f(-h0, -h1)) / (4 * h0 * h1);
  const double scale = fd.cwiseAbs().maxCoeff();
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) EXPECT_NEAR(l.hessian(i, j), fd(i, j), 1e-4 * scale) << i << j;
  }
  EXPECT_EQ(l.hessian.row(2).cwiseAbs().maxCoeff(), 0.0);
  // D H D v = lambda v for every pair.
  for (int i = 0; i < 3; ++i) {
    const Eigen::VectorXd v = l.eigenvectors.col(i);
    EXPECT_TRUE((l.scaled_hessian * v).isApprox(l.eigenvalues[i] * v, 1e-8) ||
                (l.scaled_hessian * v).norm() < 1e-12 * l.scaled_hessian.norm());
  }
  int poor = 0;
  for (int i = 0; i < 3; ++i) {
    if (!l.poorly_determined[i]) continue;
    ++poor;
    EXPECT_EQ(l.combinations[i], "1.00 gait.amplitude");
  }
  EXPECT_EQ(poor, 1);
}

// Routh (38) for the attitude PD s^3 + k1 s^2 + k2 s + k3: k3 < k1 k2. With k1 = 60 and
// k2 = 1200 the k3 boundary is 72000; from 50000 the margin is +0.44.
TEST(Sensitivity, SweepMarginOfK3MatchesRouthBoundary) {
  Config c = SetpointFixed();
  c.sim.duration = 3.0;
  c.sim.settle_time = 1.0;
  // Untilted: the 3 s flight stays ok over the whole span (with the default rho = 0.65 the
  // roll transient at k3 = 50000 drives a rotor through zero; see the last check).
  c.gait.rho = 0.0;
  c.controller.attitude.k3[0] = 50000.0;
  SensitivityOptions o;
  o.params = {"controller.attitude.k3[0]", "controller.attitude.k2[0]"};
  o.metrics = {"ise"};
  o.span = 0.6;
  o.sweep_points = 21;
  std::string error;
  ASSERT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
  const std::vector<ParameterSweep> s = ComputeSweeps(c, o);
  ASSERT_EQ(s.size(), 2u);

  // k3: up to 72000 = k1 k2 (inside the span [20000, 80000]); nothing fails downward.
  const ParameterSweep& k3 = s[0];
  ASSERT_TRUE(k3.conditions[1].found);
  EXPECT_NEAR(k3.conditions[1].value, 72000.0, 72000.0 * 1e-5);
  EXPECT_NEAR(k3.conditions[1].margin, (72000.0 - 50000.0) / 50000.0, 1e-4);
  EXPECT_NE(k3.conditions[1].cause.find("(38)"), std::string::npos) << k3.conditions[1].cause;
  EXPECT_FALSE(k3.conditions[0].found);
  // The reported margin is the first failure of the run or the conditions: the run may
  // diverge before the Routh boundary, never after it is crossed far enough to be seen.
  ASSERT_TRUE(k3.any[1].found);
  EXPECT_LE(k3.any[1].margin, k3.conditions[1].margin + 1e-12);
  if (!k3.run[1].found || k3.run[1].margin >= k3.conditions[1].margin) {
    EXPECT_EQ(k3.any[1].margin, k3.conditions[1].margin);
  }
  EXPECT_FALSE(k3.run[1].found);  // this flight stays ok up to +60 %
  EXPECT_NEAR(k3.any[1].margin, 0.44, 1e-4);
  // The bisection is independent of the grid: the boundary lies between the last good and
  // the first bad swept point, and those are classified consistently.
  for (const SweepSample& p : k3.samples) {
    EXPECT_EQ(p.routh, p.value < 72000.0) << p.value;
  }

  // k2 (roll): down to k3 / k1 = 50000 / 60 = 833.33 (span [480, 1920]); nothing fails upward.
  const ParameterSweep& k2 = s[1];
  ASSERT_TRUE(k2.conditions[0].found);
  EXPECT_NEAR(k2.conditions[0].value, 50000.0 / 60.0, 1e-3);
  EXPECT_NEAR(k2.conditions[0].margin, (50000.0 / 60.0 - 1200.0) / 1200.0, 1e-4);
  EXPECT_FALSE(k2.conditions[1].found);
  ASSERT_TRUE(k2.any[0].found);
  EXPECT_GE(k2.any[0].margin, k2.conditions[0].margin - 1e-12);

  // Tilted, the nominal flight itself diverges: both margins are 0, the cause named.
  c.gait.rho = 0.65;
  // RK4 at 5 ms sees it diverge; dopri5 (the default) resolves the first milliseconds and
  // stops it singular, with the decoupling margin below 1e-3 at t = 4 ms.
  c.sim.integrator = "rk4";
  o.params = {"controller.attitude.k3[0]"};
  const std::vector<ParameterSweep> tilted = ComputeSweeps(c, o);
  ASSERT_TRUE(tilted[0].any[1].found);
  EXPECT_EQ(tilted[0].any[1].margin, 0.0);
  EXPECT_NE(tilted[0].any[1].cause.find("fails at the nominal value: diverged"), std::string::npos)
      << tilted[0].any[1].cause;
  EXPECT_NEAR(tilted[0].conditions[1].margin, 0.44, 1e-4);  // (20)-independent: same boundary
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(Sensitivity, MonteCarloIsIdenticalForAnyThreadCountAndDependsOnTheSeed) {
  Config c = LineContinuous();
  c.sim.duration = 3.0;
  c.sim.settle_time = 1.0;
  SensitivityOptions o;
  o.mc_samples = 12;
  o.seed = 7;
  o.jobs = 1;
  // A wide mass distribution so some samples may fail: statuses are compared too.
  std::string error;
  Distribution wide;
  ASSERT_TRUE(ParseDistribution("vehicle.mass=uniform:0.2:0.9", &wide, &error)) << error;
  o.distributions = DefaultDistributions();
  o.distributions[0] = wide;
  ASSERT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
  const MonteCarloResult one = ComputeMonteCarlo(c, o);
  o.jobs = 2;
  const MonteCarloResult two = ComputeMonteCarlo(c, o);
  ASSERT_EQ(one.samples.size(), 12u);
  ASSERT_EQ(two.samples.size(), 12u);
  for (size_t i = 0; i < one.samples.size(); ++i) {
    const MonteCarloSample &a = one.samples[i], &b = two.samples[i];
    EXPECT_EQ(a.status, b.status) << i;
    ASSERT_EQ(a.values.size(), b.values.size());
    for (size_t k = 0; k < a.values.size(); ++k) EXPECT_TRUE(SameBits(a.values[k], b.values[k]));
    for (size_t k = 0; k < a.metrics.size(); ++k) {
      EXPECT_TRUE(SameBits(a.metrics[k], b.metrics[k])) << i << " " << k;
    }
    EXPECT_GT(a.values[0], 0.2);  // uniform:0.2:0.9
    EXPECT_LT(a.values[0], 0.9);
  }
  for (size_t k = 0; k < one.stats.size(); ++k) {
    EXPECT_TRUE(SameBits(one.stats[k].mean, two.stats[k].mean));
    EXPECT_TRUE(SameBits(one.stats[k].p95, two.stats[k].p95));
    EXPECT_TRUE(SameBits(one.stats[k].std, two.stats[k].std));
  }
  EXPECT_EQ(one.ok + one.diverged + one.singular + one.invalid, 12);
  // Each sample has its own stream: no two draw the same mass.
  for (size_t i = 1; i < one.samples.size(); ++i) {
    EXPECT_NE(one.samples[i].values[0], one.samples[0].values[0]) << i;
  }

  o.seed = 8;
  const MonteCarloResult other = ComputeMonteCarlo(c, o);
  int differ = 0;
  for (size_t i = 0; i < other.samples.size(); ++i) {
    if (!SameBits(other.samples[i].values[0], one.samples[i].values[0])) ++differ;
  }
  EXPECT_EQ(differ, 12);
  // Samples are seeded by index: a longer run starts with the same samples.
  o.seed = 7;
  o.mc_samples = 3;
  const MonteCarloResult prefix = ComputeMonteCarlo(c, o);
  for (size_t i = 0; i < prefix.samples.size(); ++i) {
    EXPECT_TRUE(SameBits(prefix.samples[i].values[1], one.samples[i].values[1]));
  }
}

// The config of Monte Carlo sample i: c with the sample's values at r's keys.
Config SampleConfig(const Config& c, const MonteCarloResult& r, size_t i) {
  Config out = c;
  for (size_t k = 0; k < r.keys.size(); ++k) {
    opt::SetConfigParameter(&out, r.keys[k], r.samples[i].values[k]);
  }
  return out;
}

// The default Monte Carlo draws the plant (the controller keeps the nominal vehicle), counts
// failures per cause, and each sample is the run of the config with that plant value.
TEST(Sensitivity, MonteCarloDrawsThePlantAndCountsFailureCauses) {
  Config c = LineContinuous();
  c.gait.type = "cat_trot_instant";
  SensitivityOptions o;
  o.mc_samples = 16;
  o.jobs = 2;
  std::string error;
  ASSERT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
  std::vector<std::string> keys;
  for (const Distribution& d : o.distributions) keys.push_back(d.key);
  EXPECT_EQ(keys.size(), 7u);
  EXPECT_EQ(DrawnModel(keys), "plant");
  EXPECT_EQ(DrawnModel({"vehicle.mass", "vehicle.inertia[0]"}), "vehicle");
  EXPECT_EQ(DrawnModel({"vehicle.mass", "plant.mass"}), "mixed");
  double v = 0.0;
  ASSERT_TRUE(GetConfigParameter(c, "plant.mass", &v));  // unset: the vehicle's
  EXPECT_EQ(v, c.vehicle.mass);
  // A wide plant mass, so that some samples fail.
  ASSERT_TRUE(ParseDistribution("plant.mass=uniform:0.1:0.6", &o.distributions[0], &error));
  const MonteCarloResult r = ComputeMonteCarlo(c, o);
  int failed = 0, counted = 0;
  for (size_t i = 0; i < r.samples.size(); ++i) {
    const MonteCarloSample& sample = r.samples[i];
    const Config again = SampleConfig(c, r, i);
    EXPECT_EQ(again.vehicle.mass, c.vehicle.mass);  // the controller's model is nominal
    const RunSummary s = Simulate(again);
    EXPECT_EQ(sample.status, RunStatusName(s.status)) << i;
    EXPECT_EQ(sample.cause, FailureCause(s.status, s.cause)) << i;
    if (sample.status != "ok") ++failed;
  }
  for (const auto& [cause, n] : r.causes) {
    EXPECT_FALSE(cause.empty());
    counted += n;
  }
  EXPECT_EQ(counted, failed);
  EXPECT_GT(failed, 0) << "the wide mass range should make some plants fail";
  EXPECT_LT(failed, 16);
}

// Every sample of a Monte Carlo against Simulate() of its config, computed here: status,
// cause and each metric bit for bit (tolerance zero: a lockstep lane performs its unbatched
// run's IEEE operations in the same order, and a fallback sample is that run). Returns how
// many samples failed after t = 0.
int ExpectSamplesAreTheirSimulations(const Config& c, const MonteCarloResult& r) {
  int failed_mid_run = 0;
  for (size_t i = 0; i < r.samples.size(); ++i) {
    const MonteCarloSample& sample = r.samples[i];
    const RunSummary s = Simulate(SampleConfig(c, r, i));
    EXPECT_EQ(sample.status, RunStatusName(s.status)) << i;
    EXPECT_EQ(sample.cause, FailureCause(s.status, s.cause)) << i;
    for (size_t m = 0; m < r.metrics.size(); ++m) {
      const double expected = s.status == RunStatus::kOk ? SummaryMetric(s, r.metrics[m]) : kNaN;
      EXPECT_TRUE(SameBits(sample.metrics[m], expected))
          << i << " " << r.metrics[m] << ": " << sample.metrics[m] << " vs " << expected;
    }
    if (s.status != RunStatus::kOk && s.t_end > 0.0 && s.t_end < c.sim.duration) {
      ++failed_mid_run;
    }
  }
  return failed_mid_run;
}

// The plant keys' Monte Carlo with rk4 runs in lockstep batches (CanBatchPlants): 13
// samples (batches of kPlantLanes, the last one short), a wide plant mass so that some fail mid-run
// inside a batch whose other lanes fly on; the same samples for 1 and 2 threads.
TEST(Sensitivity, MonteCarloOfSampledPlantsInLockstepIsEachSamplesOwnRun) {
  Config c = LineContinuous();
  c.sim.integrator = "rk4";
  SensitivityOptions o;
  o.mc_samples = 13;
  o.seed = 3;
  for (const std::string& m : opt::ProblemMetricNames()) {
    // Every metric --metrics takes (not these two, which AD does not see).
    if (m != "max_attitude" && m != "rotor_saturation_time") o.metrics.push_back(m);
  }
  std::string error;
  ASSERT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
  ASSERT_TRUE(ParseDistribution("plant.mass=uniform:0.1:0.6", &o.distributions[0], &error));
  ASSERT_TRUE(CanBatchPlants(c, [&] {
    std::vector<std::string> keys;
    for (const Distribution& d : o.distributions) keys.push_back(d.key);
    return keys;
  }()));
  std::vector<MonteCarloResult> runs;
  for (int jobs : {1, 2}) {
    o.jobs = jobs;
    runs.push_back(ComputeMonteCarlo(c, o));
    ASSERT_EQ(runs.back().samples.size(), 13u);
    SCOPED_TRACE("jobs " + std::to_string(jobs));
    const int failed = ExpectSamplesAreTheirSimulations(c, runs.back());
    EXPECT_GT(failed, 0) << "some plants must fail mid-run";
    EXPECT_LT(failed + runs.back().invalid, 13);
  }
  for (size_t i = 0; i < runs[0].samples.size(); ++i) {
    EXPECT_EQ(runs[0].samples[i].status, runs[1].samples[i].status) << i;
    for (size_t m = 0; m < runs[0].metrics.size(); ++m) {
      EXPECT_TRUE(SameBits(runs[0].samples[i].metrics[m], runs[1].samples[i].metrics[m])) << i;
    }
  }
}

// The one-at-a-time sweeps of plant.* keys under rk4 fly their points in lockstep pairs:
// every swept point's status, cause, conditions and metrics, and every boundary, are those of
// the same sweep flown point by point (batch_plants = false, each point its own Simulate),
// bit for bit (tolerance zero: a lane is its own run, core.Batched.*), for 1 and 2 threads.
// 9 points per key, so the last pair is a single point; plant.mass down to -80 % makes
// plants that fail mid-run beside ones that fly, in the same pairs.
TEST(Sensitivity, SweepsOfPlantKeysInLockstepAreEachPointsOwnRun) {
  Config c = LineContinuous();
  c.sim.integrator = "rk4";
  SensitivityOptions o;
  o.params = {"plant.mass", "plant.arm_length"};
  o.metrics = SensitivityMetricNames();
  o.span = 0.8;
  o.sweep_points = 9;
  std::string error;
  ASSERT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
  ASSERT_TRUE(CanBatchPlants(c, o.params));
  o.batch_plants = false;
  const std::vector<ParameterSweep> by_point = ComputeSweeps(c, o);
  int failed = 0, flown = 0;
  for (const ParameterSweep& s : by_point) {
    for (const SweepSample& p : s.samples) (p.status == "ok" ? flown : failed) += 1;
  }
  ASSERT_GT(failed, 0) << "some swept plants must fail";
  ASSERT_GT(flown, failed);
  o.batch_plants = true;
  for (int jobs : {1, 2}) {
    SCOPED_TRACE("jobs " + std::to_string(jobs));
    o.jobs = jobs;
    const std::vector<ParameterSweep> lockstep = ComputeSweeps(c, o);
    ASSERT_EQ(lockstep.size(), by_point.size());
    for (size_t j = 0; j < by_point.size(); ++j) {
      const ParameterSweep &a = lockstep[j], &b = by_point[j];
      ASSERT_EQ(a.samples.size(), b.samples.size());
      for (size_t i = 0; i < a.samples.size(); ++i) {
        SCOPED_TRACE(b.param + " = " + std::to_string(b.samples[i].value));
        EXPECT_EQ(a.samples[i].status, b.samples[i].status);
        EXPECT_EQ(a.samples[i].cause, b.samples[i].cause);
        EXPECT_EQ(a.samples[i].invertibility, b.samples[i].invertibility);
        EXPECT_EQ(a.samples[i].routh, b.samples[i].routh);
        ASSERT_EQ(a.samples[i].metrics.size(), o.metrics.size());
        for (size_t k = 0; k < o.metrics.size(); ++k) {
          EXPECT_TRUE(SameBits(a.samples[i].metrics[k], b.samples[i].metrics[k])) << o.metrics[k];
        }
      }
      for (int dir = 0; dir < 2; ++dir) {
        EXPECT_EQ(a.any[dir].found, b.any[dir].found);
        EXPECT_TRUE(SameBits(a.any[dir].value, b.any[dir].value));
        EXPECT_EQ(a.any[dir].cause, b.any[dir].cause);
      }
    }
  }
}

// One at a time means the other parameters stay at their nominal values. With vehicle.mass
// and plant.mass both swept on a config whose plant.mass is unset (it follows vehicle.mass),
// the vehicle.mass sweep moves the controller's model alone, plant.mass held at 0.429, as the
// local part's partial derivative does; alone, vehicle.mass moves both (a matched
// controller). Each point's ise against Simulate of the config built here (tolerance zero:
// the same run); the two meanings differ by far more than rounding (checked).
TEST(Sensitivity, SweptVehicleKeyHoldsItsPlantKeyWhenThatIsAParameterToo) {
  Config c = LineContinuous();
  ASSERT_FALSE(c.plant.mass.has_value());
  SensitivityOptions o;
  o.metrics = {"ise"};
  o.span = 0.2;
  o.sweep_points = 3;
  std::string error;
  for (bool with_plant : {true, false}) {
    SCOPED_TRACE(with_plant ? "vehicle.mass and plant.mass" : "vehicle.mass alone");
    o.params = with_plant ? std::vector<std::string>{"vehicle.mass", "plant.mass"}
                          : std::vector<std::string>{"vehicle.mass"};
    ASSERT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
    const std::vector<ParameterSweep> s = ComputeSweeps(c, o);
    for (const SweepSample& p : s[0].samples) {
      SCOPED_TRACE("vehicle.mass = " + std::to_string(p.value));
      Config moved = c;
      moved.vehicle.mass = p.value;
      Config model_only = moved;
      model_only.plant.mass = c.vehicle.mass;
      const double expected = Simulate(with_plant ? model_only : moved, nullptr).ise;
      const double other = Simulate(with_plant ? moved : model_only, nullptr).ise;
      ASSERT_EQ(p.status, "ok");
      EXPECT_TRUE(SameBits(p.metrics[0], expected)) << p.metrics[0] << " vs " << expected;
      if (std::abs(p.value - c.vehicle.mass) > 1e-3 * c.vehicle.mass) {  // not the middle point
        EXPECT_GT(std::abs(expected - other), 1e-3 * expected);
      }
    }
  }
}

// What cannot run in lockstep runs sample by sample, with the same meaning: a key outside
// plant.* (the controller's model changes too) and dopri5 (adaptive steps per sample).
TEST(Sensitivity, MonteCarloFallsBackToOneRunPerSample) {
  std::string error;
  for (const char* how : {"vehicle key", "dopri5"}) {
    SCOPED_TRACE(how);
    Config c = LineContinuous();
    c.sim.integrator = how == std::string("dopri5") ? "dopri5" : "rk4";
    SensitivityOptions o;
    o.mc_samples = 10;
    o.jobs = 2;
    ASSERT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
    if (how == std::string("vehicle key")) {
      ASSERT_TRUE(ParseDistribution("vehicle.mass=uniform:0.2:0.9", &o.distributions[0], &error));
    } else {
      ASSERT_TRUE(ParseDistribution("plant.mass=uniform:0.1:0.6", &o.distributions[0], &error));
    }
    const MonteCarloResult r = ComputeMonteCarlo(c, o);
    ASSERT_EQ(r.samples.size(), 10u);
    ExpectSamplesAreTheirSimulations(c, r);
  }
}

TEST(Sensitivity, DefaultsAndValidation) {
  Config c;
  EXPECT_EQ(DefaultSensitivityParams(c).size(), 10u);  // fixed gait: no amplitude, period
  c.gait.type = "cat_trot_instant";
  EXPECT_EQ(DefaultSensitivityParams(c).size(), 12u);
  double v = 0.0;
  EXPECT_TRUE(GetConfigParameter(c, "controller.attitude.k2[1]", &v));
  EXPECT_EQ(v, 1200.0);
  EXPECT_TRUE(GetConfigParameter(c, "controller.attitude.k2", &v));  // entries agree
  EXPECT_TRUE(GetConfigParameter(c, "vehicle.inertia[2]", &v));
  EXPECT_EQ(v, 4.80e-3);
  EXPECT_FALSE(GetConfigParameter(c, "vehicle.inertia", &v));  // entries differ
  EXPECT_FALSE(GetConfigParameter(c, "vehicle.mas", &v));

  std::string error;
  SensitivityOptions o;
  o.params = {"vehicle.mas"};
  EXPECT_FALSE(ResolveSensitivityOptions(c, &o, &error));
  EXPECT_NE(error.find("vehicle.mas"), std::string::npos);
  o = SensitivityOptions{};
  o.metrics = {"max_attitude"};
  EXPECT_FALSE(ResolveSensitivityOptions(c, &o, &error));
  o = SensitivityOptions{};
  o.params = {"sim.step"};  // not a vehicle, gait or controller key
  EXPECT_FALSE(ResolveSensitivityOptions(c, &o, &error));
  o = SensitivityOptions{};
  EXPECT_TRUE(ResolveSensitivityOptions(c, &o, &error)) << error;
  EXPECT_EQ(o.objective, "sup_error");
  EXPECT_EQ(o.distributions.size(), 7u);

  Distribution d;
  EXPECT_TRUE(ParseDistribution("vehicle.mass=normal:0.43:0.01", &d, &error));
  EXPECT_EQ(d.kind, Distribution::Kind::kNormal);
  EXPECT_EQ(d.b, 0.01);
  EXPECT_TRUE(ParseDistribution("vehicle.inertia[0]=normal_rel:0.1", &d, &error));
  EXPECT_EQ(d.kind, Distribution::Kind::kNormalRelative);
  EXPECT_FALSE(ParseDistribution("vehicle.mass=uniform:1:0", &d, &error));
  EXPECT_FALSE(ParseDistribution("vehicle.mass=gamma:1:2", &d, &error));
  EXPECT_FALSE(ParseDistribution("vehicle.mass", &d, &error));
  EXPECT_FALSE(ParseDistribution("vehicle.mass=normal:1", &d, &error));
}

}  // namespace
}  // namespace tiltopt::study
