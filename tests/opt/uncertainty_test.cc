// Robust problems: aggregates and the soft minimum against closed forms, seeded draws, the
// uncertainty block (samples: 0 is the nominal problem; the objective is the aggregate of
// independent simulations of the sampled plants; any thread count gives the same numbers),
// the smooth run-health rows' AD Jacobian against central differences across a failing
// sample, pole constraints against closed-form roots, and the held-out verification.
#include "tiltopt/opt/uncertainty.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>

#include "tiltopt/core/closed_loop.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/core/simulation.h"
#include "tiltopt/opt/tiltrotor_problem.h"
#include "tiltopt/opt/verification.h"

namespace tiltopt::opt {
namespace {

Aggregate Parsed(const std::string& text) {
  Aggregate a;
  std::string why;
  EXPECT_TRUE(ParseAggregate(text, &a, &why)) << why;
  return a;
}

TEST(AggregateValues, MeanMaxAndCvarMatchTheirDefinitions) {
  const std::vector<double> v = {1.0, 4.0, 2.0, 3.0};
  EXPECT_DOUBLE_EQ(AggregateValues(v, Parsed("mean")), 2.5);
  EXPECT_DOUBLE_EQ(AggregateValues(v, Parsed("max")), 4.0);
  // Worst half of four values: (4 + 3) / 2.
  EXPECT_DOUBLE_EQ(AggregateValues(v, Parsed("cvar:0.5")), 3.5);
  // k = 0.4 * 4 = 1.6 values: (4 + 0.6 * 3) / 1.6.
  EXPECT_DOUBLE_EQ(AggregateValues(v, Parsed("cvar:0.6")), (4.0 + 0.6 * 3.0) / 1.6);
  EXPECT_DOUBLE_EQ(AggregateValues(v, Parsed("cvar:0")), 2.5);  // alpha 0: the mean
  Aggregate a;
  std::string why;
  EXPECT_FALSE(ParseAggregate("cvar:1", &a, &why));
  EXPECT_FALSE(ParseAggregate("median", &a, &why));
}

TEST(SoftMin, EqualsTheKsFormulaAndBracketsTheMinimum) {
  const std::vector<double> v = {0.3, 0.1, 0.25, 0.7, 0.1001};
  const double rho = 40.0;
  SoftMin<double> s(rho);
  double sum = 0.0;
  for (double x : v) {
    s.Add(x);
    sum += std::exp(-rho * x);
  }
  // The direct formula (no overflow at this rho) to rounding.
  EXPECT_NEAR(s.Result(), -std::log(sum) / rho, 1e-14);
  EXPECT_LE(s.Result(), 0.1);
  EXPECT_GE(s.Result(), 0.1 - std::log(5.0) / rho);
  SoftMin<double> one(1e3);
  one.Add(0.42);
  EXPECT_EQ(one.Result(), 0.42);  // one value: exact
}

TEST(DrawSample, DependsOnSeedAndIndexOnlyAndHonoursTheMoments) {
  std::vector<Distribution> d(2);
  std::string why;
  ASSERT_TRUE(ParseDistribution("vehicle.mass=normal_rel:0.1", &d[0], &why));
  ASSERT_TRUE(ParseDistribution("gait.rho=uniform:-1:1", &d[1], &why));
  const std::vector<double> nominal = {0.5, 0.0};
  EXPECT_EQ(DrawSample(d, nominal, 7, 3), DrawSample(d, nominal, 7, 3));
  EXPECT_NE(DrawSample(d, nominal, 7, 3), DrawSample(d, nominal, 8, 3));
  // 20000 draws: the mean of normal_rel within 5 standard errors (0.05 / sqrt(20000)), the
  // uniform's within [-1, 1] and its mean within 5 standard errors (0.577 / sqrt(20000)).
  double sum_mass = 0.0, sum_u = 0.0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const std::vector<double> s = DrawSample(d, nominal, 1, i);
    sum_mass += s[0];
    sum_u += s[1];
    ASSERT_GE(s[1], -1.0);
    ASSERT_LT(s[1], 1.0);
  }
  EXPECT_NEAR(sum_mass / n, 0.5, 5 * 0.05 / std::sqrt(n));
  EXPECT_NEAR(sum_u / n, 0.0, 5 * 0.577 / std::sqrt(n));
}

// A short line flight tuning the tied roll/pitch attitude gains k2 and k3.
ProblemSpec RobustSpec(int samples) {
  ProblemSpec spec;
  ScenarioSpec s;
  s.name = "line";
  s.config.reference.type = "line";
  s.config.gait.type = "cat_trot_continuous";
  s.config.sim.duration = 4.0;
  s.config.sim.settle_time = 1.0;
  s.config.sim.integrator = "rk4";  // fixed steps for AD against differences (problems/README.md)
  spec.scenarios.push_back(s);
  spec.parameters.push_back({"k2",
                             {"controller.attitude.k2[0]", "controller.attitude.k2[1]"},
                             100.0,
                             20000.0,
                             1200.0,
                             true});
  spec.parameters.push_back({"k3",
                             {"controller.attitude.k3[0]", "controller.attitude.k3[1]"},
                             500.0,
                             200000.0,
                             8000.0,
                             true});
  spec.objective = {{"ise", 1.0}};
  spec.uncertainty.samples = samples;
  spec.uncertainty.seed = 5;
  std::string why;
  for (const char* text :
       {"vehicle.mass=normal_rel:0.05", "vehicle.thrust_coefficient=normal_rel:0.05",
        "vehicle.inertia[0]=normal_rel:0.05"}) {
    Distribution d;
    EXPECT_TRUE(ParseDistribution(text, &d, &why)) << why;
    spec.uncertainty.distributions.push_back(d);
  }
  return spec;
}

// Gains the nominal default problem ends at (k1 = 73.7, k2 = 315, k3 = 11228): they fly the
// nominal plant but lose a rotor on lighter or stronger-thrust ones.
ProblemSpec FragileSpec(int samples) {
  ProblemSpec spec = RobustSpec(samples);
  spec.scenarios[0].config.controller.attitude.k1 = Eigen::Vector3d(73.7, 73.7, 60.0);
  spec.parameters[0].initial = 315.0;
  spec.parameters[1].initial = 11228.0;
  return spec;
}

TEST(Uncertainty, ZeroSamplesIsTheNominalProblemBitForBit) {
  ProblemSpec nominal = RobustSpec(0);
  nominal.uncertainty = UncertaintySpec{};  // no block at all
  const TiltrotorProblem with_block(RobustSpec(0)), without(nominal);
  const Eigen::VectorXd x = without.initial_point();
  const Evaluation a = with_block.Evaluate(x, true), b = without.Evaluate(x, true);
  EXPECT_EQ(a.objective, b.objective);
  EXPECT_EQ(a.constraints, b.constraints);
  EXPECT_EQ(a.objective_gradient, b.objective_gradient);
  // And the objective is the plain simulation's ise (today's meaning of the problem).
  EXPECT_EQ(with_block.Evaluate(x, false).objective, Simulate(without.ConfigsAt(x)[0]).ise);
}

TEST(Uncertainty, ObjectiveIsTheAggregateOfIndependentSimulations) {
  for (const char* aggregate : {"mean", "max", "cvar:0.5"}) {
    ProblemSpec spec = RobustSpec(3);
    spec.uncertainty.aggregate = Parsed(aggregate);
    const TiltrotorProblem p(spec);
    const Eigen::VectorXd x = p.initial_point();
    std::vector<double> ise = {Simulate(p.ConfigsAt(x)[0]).ise};
    for (const std::vector<double>& values : p.sample_values()[0]) {
      Config c = p.ConfigsAt(x)[0];
      c.vehicle.mass = values[0];
      c.vehicle.thrust_coefficient = values[1];
      c.vehicle.inertia[0] = values[2];
      ise.push_back(Simulate(c).ise);
    }
    ASSERT_EQ(ise.size(), 4u);
    EXPECT_NE(ise[1], ise[0]);  // the samples do differ from the nominal plant
    const double expected = AggregateValues(ise, Parsed(aggregate));
    // The problem's run and Simulate() are the same double computation.
    EXPECT_NEAR(p.Evaluate(x, false).objective, expected, 1e-12 * expected) << aggregate;
  }
}

TEST(Uncertainty, SameNumbersForAnyThreadCount) {
  TiltrotorProblem p(RobustSpec(5));
  const Eigen::VectorXd x = p.initial_point();
  p.set_jobs(1);
  const Evaluation a = p.Evaluate(x, true);
  p.set_jobs(3);
  const Evaluation b = p.Evaluate(x, true);
  EXPECT_EQ(a.objective, b.objective);
  EXPECT_EQ(a.constraints, b.constraints);
  EXPECT_EQ(a.objective_gradient, b.objective_gradient);
  EXPECT_EQ(a.constraint_jacobian, b.constraint_jacobian);
}

TEST(Uncertainty, RejectsVectorKeysParametersAndUnknownKeys) {
  ProblemSpec spec = RobustSpec(2);
  spec.uncertainty.distributions[2].key = "vehicle.inertia";
  EXPECT_FALSE(ValidateProblemSpec(spec).empty());
  spec = RobustSpec(2);
  spec.uncertainty.distributions[2].key = "controller.attitude.k3[1]";  // a free parameter
  EXPECT_FALSE(ValidateProblemSpec(spec).empty());
  spec = RobustSpec(2);
  spec.uncertainty.distributions[2].key = "vehicle.mas";
  EXPECT_FALSE(ValidateProblemSpec(spec).empty());
  EXPECT_TRUE(ValidateProblemSpec(RobustSpec(2)).empty());
}

// Central differences of every simulation-based row, step h in solver space.
Eigen::MatrixXd DifferencedRows(const TiltrotorProblem& p, const Eigen::VectorXd& x, int rows,
                                double h) {
  Eigen::MatrixXd fd(rows, x.size());
  for (int j = 0; j < x.size(); ++j) {
    Eigen::VectorXd xp = x, xm = x;
    xp[j] += h;
    xm[j] -= h;
    fd.col(j) = (p.Evaluate(xp, false).constraints.head(rows) -
                 p.Evaluate(xm, false).constraints.head(rows)) /
                (2 * h);
  }
  return fd;
}

TEST(RunHealth, AdJacobianMatchesCentralDifferencesAcrossAFailingSample) {
  // The nominal default problem's optimum: at 5 % plant spread some sampled plants fail (a
  // rotor through zero) while the nominal one flies.
  ProblemSpec spec = FragileSpec(6);
  spec.constraints.invertibility = spec.constraints.routh = false;
  const TiltrotorProblem p(spec);
  const Eigen::VectorXd x = p.initial_point();
  const std::vector<std::vector<TiltrotorProblem::SampleRun>> runs = p.SampleRunsAt(x);
  int failed = 0;
  for (const TiltrotorProblem::SampleRun& r : runs[0]) failed += r.status != "ok";
  ASSERT_EQ(runs[0][0].status, "ok");
  ASSERT_GE(failed, 1) << "the test needs a failing sample";
  ASSERT_LT(failed, 7);

  const Evaluation e = p.Evaluate(x, true);
  ASSERT_EQ(p.constraint_names()[0], "decoupling_margin[line]");
  ASSERT_EQ(p.constraint_names()[1], "rotor_speed_margin[line]");
  const Eigen::MatrixXd fd = DifferencedRows(p, x, 2, 1e-6);
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < x.size(); ++j) {
      // Both are exact up to the difference's truncation and rounding (~1e-8 here); the
      // rows are O(1), so 1e-5 of the row's gradient scale separates a wrong derivative.
      const double scale = std::max(1e-3, fd.row(i).cwiseAbs().maxCoeff());
      EXPECT_NEAR(e.constraint_jacobian(i, j), fd(i, j), 1e-5 * scale)
          << p.constraint_names()[i] << " d/d" << p.variable_names()[j];
    }
    EXPECT_GT(fd.row(i).cwiseAbs().maxCoeff(), 0.0);  // a direction back, not a flat penalty
  }
}

TEST(RunHealth, FailedRunViolatesBothRowsByAtLeastOne) {
  ProblemSpec spec = RobustSpec(0);
  spec.scenarios[0].config.controller.attitude.k3 = Eigen::Vector3d(8000, 8000, 8000);
  spec.parameters[0].initial = 100.0;  // k1 k2 - k3 < 0: (38) fails and the run diverges
  const TiltrotorProblem p(spec);
  const Evaluation e = p.Evaluate(p.initial_point(), false);
  ASSERT_FALSE(e.ok);
  EXPECT_LE(e.constraints[0], -1.0);
  EXPECT_LE(e.constraints[1], -1.0);
}

// The decoupling row is KS over the margin at every step end, each read on the gait piece
// the run goes on with (a step's first stage; the last point's own piece), computed here by
// evaluating the model at each point the run reports and summing the KS formula directly.
// A smoothing of 1 makes every point count (a KS of width 2e-3 sees its minimum only): with
// ~800 step ends, one point missing or counted twice moves the row by ~1e-3.
TEST(RunHealth, DecouplingRowIsTheSoftMinimumOverEveryStepEnd) {
  for (const char* integrator : {"rk4", "dopri5"}) {
    ProblemSpec spec = RobustSpec(0);
    spec.scenarios[0].config.sim.integrator = integrator;
    spec.constraints.smoothing = 1.0;
    const TiltrotorProblem p(spec);
    const Eigen::VectorXd x = p.initial_point();
    const Config c = p.ConfigsAt(x)[0];
    const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
    ClosedLoopWorkspace<double> ws;
    ClosedLoopState<double> xdot;
    double sum = 0.0;
    int points = 0;
    const RunResult<double> r = RunClosedLoop(
        model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim),
        [&](double t, const ClosedLoopState<double>& state) {
          const double after = t < c.sim.duration ? t + 1e-9 : t;  // the piece after t
          model.Derivative(t, after, state, &xdot, &ws);
          sum += std::exp(-ws.decoupling_margin / spec.constraints.smoothing);
          ++points;
        });
    ASSERT_EQ(r.status, RunStatus::kOk) << integrator;
    ASSERT_GT(points, 100) << integrator;
    const double expected =
        -spec.constraints.smoothing * std::log(sum) - spec.constraints.min_decoupling_margin;
    ASSERT_EQ(p.constraint_names()[0], "decoupling_margin[line]");
    // Rounding of a sum of ~800 O(1) terms and its logarithm, against SoftMin's shifted
    // running sum: 1e-12.
    EXPECT_NEAR(p.Evaluate(x, false).constraints[0], expected, 1e-12) << integrator;
  }
}

// A bound row (max_rotor_speed, metric_bounds) of a failed sample reads that run's weakest
// health row: it too has a direction back, AD against central differences, not a flat
// -(2 - t_end / duration) with zero derivative.
TEST(RunHealth, BoundRowsOfAFailingSampleHaveADirectionBack) {
  ProblemSpec spec = FragileSpec(6);
  spec.constraints.invertibility = spec.constraints.routh = false;
  // Bounds every ok run meets with room, so each row is its failed samples' value.
  spec.constraints.max_rotor_speed = 1e6;
  spec.constraints.metric_bounds = {{"max_rotor_acceleration", "", 1e9}};
  const TiltrotorProblem p(spec);
  const Eigen::VectorXd x = p.initial_point();
  ASSERT_EQ(p.constraint_names()[2], "max_rotor_speed[line]");
  ASSERT_EQ(p.constraint_names()[3], "max_rotor_acceleration_bound[line]");
  const Evaluation e = p.Evaluate(x, true);
  const Eigen::MatrixXd fd = DifferencedRows(p, x, 4, 1e-6);
  for (int i = 2; i < 4; ++i) {
    EXPECT_LE(e.constraints[i], -1.0) << p.constraint_names()[i];  // violated, as before
    // The tolerance of the health rows' test, for the same reason (the rows are theirs).
    const double scale = std::max(1e-3, fd.row(i).cwiseAbs().maxCoeff());
    for (int j = 0; j < x.size(); ++j) {
      EXPECT_NEAR(e.constraint_jacobian(i, j), fd(i, j), 1e-5 * scale)
          << p.constraint_names()[i] << " d/d" << p.variable_names()[j];
    }
    EXPECT_GT(fd.row(i).cwiseAbs().maxCoeff(), 1e-3) << p.constraint_names()[i];
  }
}

// The rotor row measures the distance from where a run fails: plant.rotor.min_speed (where
// RunClosedLoop stops the run), not zero. A floor below every speed of the flight changes
// nothing in the run, so the row drops by exactly floor / varpi_hover, varpi_hover =
// sqrt(m g / (4 K_f)) of the nominal vehicle (computed here), and the decoupling row stays.
TEST(RunHealth, RotorRowCountsFromThePlantsMinimumSpeed) {
  const ProblemSpec spec = RobustSpec(0);
  ProblemSpec floored = spec;
  const double floor = 100.0;
  floored.scenarios[0].config.plant.rotor.min_speed = floor;
  const TiltrotorProblem p(spec), q(floored);
  const Evaluation a = p.Evaluate(p.initial_point(), false);
  const Evaluation b = q.Evaluate(q.initial_point(), false);
  ASSERT_TRUE(a.ok) << a.status;
  ASSERT_TRUE(b.ok) << b.status;
  ASSERT_EQ(p.constraint_names()[1], "rotor_speed_margin[line]");
  const VehicleConfig& v = spec.scenarios[0].config.vehicle;
  const double hover = std::sqrt(v.mass * v.gravity / (4.0 * v.thrust_coefficient));
  // Rounding of one subtraction and division of O(1) values: 1e-12 absolute.
  EXPECT_NEAR(a.constraints[1] - b.constraints[1], floor / hover, 1e-12);
  EXPECT_EQ(a.constraints[0], b.constraints[0]);
}

// The attitude-swing row (constraints.run_ok.max_attitude) is differentiated like the other
// run-health rows: AD against central differences where a sampled plant fails.
TEST(RunHealth, AttitudeRowAdMatchesCentralDifferencesAcrossAFailingSample) {
  ProblemSpec spec = FragileSpec(6);
  spec.constraints.invertibility = spec.constraints.routh = false;
  spec.constraints.max_attitude = 0.5;
  const TiltrotorProblem p(spec);
  const Eigen::VectorXd x = p.initial_point();
  const std::vector<std::vector<TiltrotorProblem::SampleRun>> runs = p.SampleRunsAt(x);
  int failed = 0;
  for (const TiltrotorProblem::SampleRun& r : runs[0]) failed += r.status != "ok";
  ASSERT_GE(failed, 1) << "the test needs a failing sample";
  ASSERT_LT(failed, 7);
  ASSERT_EQ(p.constraint_names()[2], "attitude_margin[line]");
  const Evaluation e = p.Evaluate(x, true);
  EXPECT_LE(e.constraints[2], -1.0);  // a failed run's offset
  const Eigen::MatrixXd fd = DifferencedRows(p, x, 3, 1e-6);
  // As the other rows: exact up to the difference's truncation and rounding (~1e-8), the
  // row O(1) in radians, so 1e-5 of the row's gradient scale separates a wrong derivative.
  const double scale = std::max(1e-3, fd.row(2).cwiseAbs().maxCoeff());
  for (int j = 0; j < x.size(); ++j) {
    EXPECT_NEAR(e.constraint_jacobian(2, j), fd(2, j), 1e-5 * scale) << p.variable_names()[j];
  }
  EXPECT_GT(fd.row(2).cwiseAbs().maxCoeff(), 0.0);  // a direction back, not a flat penalty
}

// On an ok run the row is the bound minus the largest |roll|, |pitch| (the run loop's own
// max_attitude, measured from the rotation matrix at every step end), lowered by at most the
// soft maximum's bias s ln(4 K) over the 4 K values of K step ends (s = smoothing).
TEST(RunHealth, AttitudeRowIsTheBoundMinusTheLargestSwing) {
  ProblemSpec spec = RobustSpec(0);
  spec.constraints.max_attitude = 0.5;
  const TiltrotorProblem p(spec);
  const Evaluation e = p.Evaluate(p.initial_point(), false);
  ASSERT_TRUE(e.ok) << e.status;
  const Config& c = spec.scenarios[0].config;
  const double swing = p.SimulateAt(p.initial_point())[0].max_attitude;
  ASSERT_GT(swing, 0.05);  // the gait swings the body: a row that means something
  const double steps = std::round(c.sim.duration / c.sim.step) + 1;
  const double bias = spec.constraints.smoothing * std::log(4 * steps);
  // 1e-12: rounding of the angle computations (atan2 vs the run loop's asin/atan).
  EXPECT_LE(e.constraints[2], 0.5 - swing + 1e-12);
  EXPECT_GE(e.constraints[2], 0.5 - swing - bias - 1e-12);
}

// Closed-loop polynomials with closed-form roots, and pole bounds -0.5 and 0.3.
ProblemSpec ClosedFormPoleSpec() {
  ProblemSpec spec = RobustSpec(0);
  spec.constraints.run_ok = false;
  spec.constraints.routh = false;
  spec.constraints.invertibility = false;
  spec.constraints.max_real_part = -0.5;
  spec.constraints.min_damping = 0.3;
  Config& c = spec.scenarios[0].config;
  // Altitude s^3 + 3 s^2 + 7 s + 5 = (s + 1)(s^2 + 2 s + 5): poles -1, -1 +- 2i, damping of
  // the pair 1 / sqrt(5). Position s^2 + s + 1: -1/2 +- i sqrt(3)/2, damping 1/2.
  c.controller.altitude = {3.0, 7.0, 5.0};
  // Attitude (s + 1)(s + 2)(s + 3) = s^3 + 6 s^2 + 11 s + 6 (roll, pitch; the parameters
  // set k2, k3 of roll and pitch), yaw the default (s + 20)^3.
  c.controller.attitude.k1 = Eigen::Vector3d(6, 6, 60);
  spec.parameters[0].initial = 11.0;
  spec.parameters[0].lower = 1.0;
  spec.parameters[1].initial = 6.0;
  spec.parameters[1].lower = 1.0;
  return spec;
}

TEST(PoleConstraints, MatchClosedFormRoots) {
  const TiltrotorProblem p(ClosedFormPoleSpec());
  const Evaluation e = p.Evaluate(p.initial_point(), false);
  const std::vector<std::string> names = p.constraint_names();
  auto row = [&](const std::string& name) {
    const auto it = std::find(names.begin(), names.end(), name);
    EXPECT_NE(it, names.end()) << name;
    return e.constraints[it - names.begin()];
  };
  // Root finding to ~1e-12 on well-separated roots.
  EXPECT_NEAR(row("pole_real[roll]"), -0.5 - (-1.0), 1e-9);
  EXPECT_NEAR(row("pole_damping[roll]"), 1.0 - 0.3, 1e-9);
  EXPECT_NEAR(row("pole_real[yaw]"), -0.5 - (-20.0), 1e-3);  // a triple root: ~eps^(1/3)
  EXPECT_NEAR(row("pole_real[altitude]"), -0.5 - (-1.0), 1e-9);
  EXPECT_NEAR(row("pole_damping[altitude]"), 1.0 / std::sqrt(5.0) - 0.3, 1e-9);
  EXPECT_NEAR(row("pole_real[x]"), -0.5 - (-0.5), 1e-9);
  EXPECT_NEAR(row("pole_damping[y]"), 0.5 - 0.3, 1e-9);
}

// constraints.poles.axes keeps the rows of the axes it names, in the axes' own order
// (whatever the list's), with the same closed-form values; an unknown or repeated axis is
// an error of the spec.
TEST(PoleConstraints, AxesKeepOnlyTheRowsOfTheAxesTheyName) {
  ProblemSpec spec = ClosedFormPoleSpec();
  spec.constraints.pole_axes = {"y", "altitude"};
  ASSERT_TRUE(ValidateProblemSpec(spec).empty());
  const TiltrotorProblem p(spec);
  // (The flight itself diverges with these slow poles; the pole rows need no flight.)
  const Evaluation e = p.Evaluate(p.initial_point(), false);
  const std::vector<std::string> expected = {"pole_real[altitude]", "pole_damping[altitude]",
                                             "pole_real[y]", "pole_damping[y]"};
  const std::vector<std::string> names = p.constraint_names();
  ASSERT_EQ(names, expected);
  ASSERT_EQ(e.constraints.size(), 4);
  EXPECT_NEAR(e.constraints[0], -0.5 - (-1.0), 1e-9);
  EXPECT_NEAR(e.constraints[1], 1.0 / std::sqrt(5.0) - 0.3, 1e-9);
  EXPECT_NEAR(e.constraints[2], -0.5 - (-0.5), 1e-9);
  EXPECT_NEAR(e.constraints[3], 0.5 - 0.3, 1e-9);

  spec.constraints.pole_axes = {"roll", "z"};
  ASSERT_EQ(ValidateProblemSpec(spec).size(), 1u);
  EXPECT_NE(ValidateProblemSpec(spec)[0].find("unknown axis 'z'"), std::string::npos);
  spec.constraints.pole_axes = {"roll", "roll"};
  ASSERT_EQ(ValidateProblemSpec(spec).size(), 1u);
  EXPECT_NE(ValidateProblemSpec(spec)[0].find("'roll' twice"), std::string::npos);
}

TEST(Verification, CountsHeldOutFlightsAndWarnsWhenTheBestIsLessRobust) {
  ProblemSpec spec = FragileSpec(0);
  spec.parameters[0].initial = 1200.0;
  spec.parameters[1].initial = 8000.0;
  const TiltrotorProblem p(spec);
  UncertaintySpec verify = RobustSpec(12).uncertainty;
  verify.seed = 99;
  const Eigen::VectorXd x0 = p.initial_point();
  const Eigen::VectorXd fragile = TiltrotorProblem(FragileSpec(0)).initial_point();
  const Verification v = VerifyOnHeldOutPlants(p, verify, x0, fragile, 2);
  ASSERT_EQ(v.samples, 12);
  // Independently: simulate each held-out plant at the fragile point.
  int ok = 0;
  std::vector<double> ise;
  ProblemSpec held = spec;
  held.uncertainty = verify;
  const TiltrotorProblem drawn(held);
  for (const std::vector<double>& values : drawn.sample_values()[0]) {
    Config c = p.ConfigsAt(fragile)[0];
    c.vehicle.mass = values[0];
    c.vehicle.thrust_coefficient = values[1];
    c.vehicle.inertia[0] = values[2];
    const RunSummary s = Simulate(c);
    if (s.status == RunStatus::kOk) {
      ++ok;
      ise.push_back(s.ise);
    }
  }
  EXPECT_EQ(v.best.ok, ok);
  EXPECT_DOUBLE_EQ(v.best.ok_fraction, ok / 12.0);
  ASSERT_LT(ok, v.initial.ok) << "the fragile point must fail on some plants";
  EXPECT_FALSE(v.warning.empty());
  std::sort(ise.begin(), ise.end());
  ASSERT_EQ(v.best.metrics.size(), 1u);
  EXPECT_NEAR(v.best.metrics[0].max, ise.back(), 1e-12 * ise.back());
  // Same point twice: no warning.
  EXPECT_TRUE(VerifyOnHeldOutPlants(p, verify, x0, x0, 1).warning.empty());
}

// The default problem's flight (line, continuous cat trot A = 0.65 rad, T = 2 s, modified
// decoupler, rk4 at 5 ms), 4 s long, with the three roll/pitch attitude gains as parameters.
ProblemSpec StepSensitiveSpec(double k1, double k2, double k3) {
  ProblemSpec spec = RobustSpec(0);
  Config& c = spec.scenarios[0].config;
  c.gait.amplitude = 0.65;
  c.gait.period = 2.0;
  c.controller.decoupler = "modified";
  spec.parameters[0].initial = k2;
  spec.parameters[1].initial = k3;
  spec.parameters.push_back(
      {"k1", {"controller.attitude.k1[0]", "controller.attitude.k1[1]"}, 10.0, 300.0, k1, true});
  return spec;
}

// The integration check: the nominal flights of both points again under dopri5 at the
// check's own tolerances (3e-7, steps up to 0.05 s; not the library's default integrator). The fast
// gains are Ipopt's optimum of the default problem (README "Shipped problems"): as posed (rk4, 5
// ms) their flight ends ok, but its first milliseconds take a rotor through zero, which a 5 ms rk4
// step jumps over; independently of dopri5, rk4 at 1 ms ends that flight early. The check must
// report the failure with the status Simulate() gives under dopri5 and warn; for the default gains,
// whose flight is resolved by both, it reports Simulate()'s ise under each integrator (1e-12
// relative: the same double computation) and no warning.
TEST(Verification, ChecksTheNominalFlightsUnderTheReferenceIntegrator) {
  const ProblemSpec spec = StepSensitiveSpec(60.0, 1200.0, 8000.0);
  const TiltrotorProblem p(spec);
  const Eigen::VectorXd x0 = p.initial_point();
  const Eigen::VectorXd fast =
      TiltrotorProblem(StepSensitiveSpec(215.37335627799865, 1219.894201947276, 33443.97655344486))
          .initial_point();
  UncertaintySpec verify = RobustSpec(2).uncertainty;
  const Verification v = VerifyOnHeldOutPlants(p, verify, x0, fast, 2);

  Config posed = p.ConfigsAt(fast)[0];
  ASSERT_EQ(Simulate(posed).status, RunStatus::kOk);
  Config fine = posed;
  fine.sim.step = 0.001;
  EXPECT_NE(Simulate(fine).status, RunStatus::kOk) << "rk4 at 1 ms resolves the rotor's dip";
  Config refined = posed;
  refined.sim.integrator = "dopri5";  // the check's own settings (verification.h)
  refined.sim.rtol = refined.sim.atol = 3e-7;
  refined.sim.max_step = 0.05;
  const RunSummary refined_run = Simulate(refined);
  ASSERT_NE(refined_run.status, RunStatus::kOk);
  EXPECT_EQ(v.integration.integrator, "dopri5");
  EXPECT_EQ(v.integration.best.status_as_posed, "ok");
  EXPECT_EQ(v.integration.best.status_refined,
            std::string(RunStatusName(refined_run.status)) + " (line)");
  EXPECT_NE(v.warning.find("integration error"), std::string::npos) << v.warning;

  const IntegrationPoint& initial = v.integration.initial;
  ASSERT_EQ(initial.status_refined, "ok");
  ASSERT_EQ(initial.metrics.size(), 1u);
  Config initial_refined = p.ConfigsAt(x0)[0];
  const double as_posed = Simulate(initial_refined).ise;
  initial_refined.sim.integrator = "dopri5";
  initial_refined.sim.rtol = initial_refined.sim.atol = 3e-7;
  initial_refined.sim.max_step = 0.05;
  const double dopri5 = Simulate(initial_refined).ise;
  EXPECT_NEAR(initial.metrics[0].as_posed, as_posed, 1e-12 * as_posed);
  EXPECT_NEAR(initial.metrics[0].refined, dopri5, 1e-12 * dopri5);
  EXPECT_NEAR(initial.worst_relative_difference, std::abs(dopri5 / as_posed - 1.0), 1e-12);
  EXPECT_TRUE(VerifyOnHeldOutPlants(p, verify, x0, x0, 1).warning.empty());
}

// A metric of SampleRunsAt from Simulate()'s summary, by its definition (ProblemMetricNames).
double SummaryValue(const RunSummary& s, const std::string& m) {
  if (m == "sup_error") return s.sup_error;
  if (m == "soft_sup_error") return s.soft_sup_error;
  if (m == "ise") return s.ise;
  if (m == "iae") return s.iae;
  if (m == "effort") return s.effort;
  if (m == "final_error") return std::sqrt(s.final_error.squaredNorm() + 1e-300);
  if (m == "max_rotor_speed") return s.max_rotor_speed;
  if (m == "max_attitude") return s.max_attitude;
  if (m == "max_tilt_rate") return s.max_tilt_rate;
  if (m == "max_rotor_acceleration") return s.max_rotor_acceleration;
  EXPECT_EQ(m, "rotor_saturation_time");
  return s.rotor_saturation_time;
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Held-out plants of plant.* keys with rk4 run in lockstep batches of sampled plants: the
// nominal and 13 held-out plants (in batches of kPlantLanes) at the fragile point, some of
// which lose a rotor mid-run. Each run's status and every metric is Simulate()'s of its
// config, computed here, bit for bit (tolerance zero: a lockstep lane performs its unbatched
// run's IEEE operations in the same order); the same for 1 and 2 threads.
TEST(Verification, HeldOutPlantsInLockstepAreEachPlantsOwnRun) {
  ProblemSpec spec = FragileSpec(0);
  spec.constraints.run_ok = false;  // as VerifyOnHeldOutPlants: no health rows to observe
  spec.uncertainty.samples = 13;
  spec.uncertainty.seed = 99;
  spec.uncertainty.distributions.clear();
  std::string why;
  for (const char* text : {"plant.mass=normal_rel:0.05", "plant.thrust_coefficient=normal_rel:0.05",
                           "plant.inertia[0]=normal_rel:0.05"}) {
    Distribution d;
    ASSERT_TRUE(ParseDistribution(text, &d, &why)) << why;
    spec.uncertainty.distributions.push_back(d);
  }
  TiltrotorProblem p(spec);
  const Eigen::VectorXd x = p.initial_point();
  const Config nominal = p.ConfigsAt(x)[0];
  const std::vector<std::string> metrics = ProblemMetricNames();
  std::vector<std::vector<std::vector<TiltrotorProblem::SampleRun>>> by_jobs;
  for (int jobs : {1, 2}) {
    p.set_jobs(jobs);
    by_jobs.push_back(p.SampleRunsAt(x));
  }
  int failed_mid_run = 0;
  for (int i = 0; i <= 13; ++i) {
    Config c = nominal;
    for (size_t k = 0; i > 0 && k < spec.uncertainty.distributions.size(); ++k) {
      SetConfigParameter(&c, spec.uncertainty.distributions[k].key, p.sample_values()[0][i - 1][k]);
    }
    const RunSummary s = Simulate(c);
    if (s.status != RunStatus::kOk && s.t_end > 0.0) ++failed_mid_run;
    for (const auto& runs : by_jobs) {
      const TiltrotorProblem::SampleRun& r = runs[0][i];
      EXPECT_EQ(r.status, RunStatusName(s.status)) << i;
      ASSERT_EQ(r.metric_values.size(), metrics.size());
      for (size_t m = 0; m < metrics.size(); ++m) {
        const double expected = s.status == RunStatus::kOk
                                    ? SummaryValue(s, metrics[m])
                                    : std::numeric_limits<double>::quiet_NaN();
        EXPECT_TRUE(SameBits(r.metric_values[m], expected))
            << i << " " << metrics[m] << ": " << r.metric_values[m] << " vs " << expected;
      }
    }
  }
  EXPECT_GT(failed_mid_run, 0) << "the fragile point must lose some plants mid-run";
  EXPECT_LT(failed_mid_run, 13);
}

// A double evaluation with the run-health rows, its samples of plant.* keys under rk4 in
// lockstep batches (each lane's rows from its own tracker, fed the lane's first-stage margins):
// the objective and every constraint row are those of the evaluation that runs each sample
// by itself, bit for bit (tolerance zero: a lane performs its unbatched run's IEEE
// operations in the same order, and its tracker sees the same margins in the same order), at
// the fragile point where some plants lose a rotor mid-run, with the attitude row too, for
// 1 and 2 threads and an odd sample count (a batch with an empty lane).
TEST(RunHealth, RowsOfSampledPlantsInLockstepAreEachPlantsOwn) {
  ProblemSpec spec = FragileSpec(13);
  spec.uncertainty.seed = 99;
  spec.uncertainty.distributions = DefaultPlantDistributions();
  spec.constraints.max_attitude = 0.5;
  // Every step end of every sample counts in the rows (their soft minima over a run's steps
  // and over the samples; at the default width the worst failing sample alone would).
  spec.constraints.smoothing = 1.0;
  TiltrotorProblem batched(spec), by_one(spec);
  by_one.set_batch_plants(false);
  const Eigen::VectorXd x = batched.initial_point();
  const std::vector<std::vector<TiltrotorProblem::SampleRun>> runs = by_one.SampleRunsAt(x);
  int failed = 0;
  for (const TiltrotorProblem::SampleRun& r : runs[0]) failed += r.status != "ok";
  ASSERT_GT(failed, 0) << "the fragile point must lose some plants";
  ASSERT_LT(failed, 14);
  const Evaluation expected = by_one.Evaluate(x, false);
  ASSERT_EQ(expected.constraints.size(), batched.num_constraints());
  for (int jobs : {1, 2}) {
    batched.set_jobs(jobs);
    const Evaluation e = batched.Evaluate(x, false);
    EXPECT_EQ(e.ok, expected.ok);
    EXPECT_TRUE(SameBits(e.objective, expected.objective)) << e.objective;
    for (int i = 0; i < batched.num_constraints(); ++i) {
      EXPECT_TRUE(SameBits(e.constraints[i], expected.constraints[i]))
          << jobs << " " << batched.constraint_names()[i] << ": " << e.constraints[i] << " vs "
          << expected.constraints[i];
    }
  }
}

// A raised stop (a signal) ends every run of an evaluation and of a verification at its first
// step, whether the samples run one by one (vehicle.* keys) or in lockstep (plant.* keys under
// rk4), so that a stop does not wait for N simulations; without it, these plants fly ok.
TEST(Stop, EndsEveryRunOfAnEvaluationAndOfAVerification) {
  ProblemSpec by_one = RobustSpec(3);  // vehicle.* keys: one run per sample
  ProblemSpec lockstep = RobustSpec(3);
  lockstep.uncertainty.distributions = DefaultPlantDistributions();  // with the health rows
  for (const ProblemSpec& spec : {by_one, lockstep}) {
    TiltrotorProblem p(spec);
    const Eigen::VectorXd x = p.initial_point();
    const std::vector<std::vector<TiltrotorProblem::SampleRun>> flown = p.SampleRunsAt(x);
    for (const auto& run : flown.at(0)) ASSERT_EQ(run.status, "ok");
    std::atomic<bool> stop{true};
    p.set_stop(&stop);
    const std::vector<std::vector<TiltrotorProblem::SampleRun>> stopped = p.SampleRunsAt(x);
    ASSERT_EQ(stopped.at(0).size(), 4u);
    for (const auto& run : stopped[0]) EXPECT_EQ(run.status, "interrupted");
    EXPECT_FALSE(p.Evaluate(x, false).ok);
    EXPECT_FALSE(p.Evaluate(x, true).ok);  // the Jet runs too

    UncertaintySpec verify = spec.uncertainty;
    verify.seed = 7;
    const Verification v = VerifyOnHeldOutPlants(p, verify, x, x, 2);
    EXPECT_EQ(v.initial.ok, 0);
    EXPECT_EQ(v.best.ok, 0);
    ASSERT_EQ(v.best.failures.size(), 1u);
    EXPECT_EQ(v.best.failures[0].first, "interrupted");
    EXPECT_EQ(v.integration.best.status_refined, "interrupted (line)");
  }
}

// What `optimize` (the command and the Python module) runs after the solve: the held-out
// flights of the initial and the reported point, unless there is no point, verify.samples
// is 0, or the run was interrupted (the solver's status, or a raised stop the solver did not
// see, which then marks the summary interrupted).
TEST(Verification, AfterASolveUnlessInterruptedOrWithoutAPoint) {
  const TiltrotorProblem p(RobustSpec(0));
  UncertaintySpec verify = RobustSpec(3).uncertainty;
  verify.seed = 7;
  const Eigen::VectorXd x = p.initial_point();
  SolverSummary converged;
  converged.status = TerminationStatus::kConverged;
  converged.message = "done";

  SolverSummary s = converged;
  bool interrupted = true;
  Verification v = VerifyAfterSolve(p, verify, x, 1, &s, &interrupted);
  EXPECT_FALSE(interrupted);
  EXPECT_EQ(v.samples, 3);
  EXPECT_EQ(v.best.ok, 3);  // these plants fly at the initial point (Stop test above)
  EXPECT_EQ(s.status, TerminationStatus::kConverged);
  EXPECT_EQ(s.message, "done");

  v = VerifyAfterSolve(p, verify, Eigen::VectorXd(), 1, &s, &interrupted);  // no point
  EXPECT_EQ(v.samples, 0);
  EXPECT_FALSE(interrupted);
  UncertaintySpec off = verify;
  off.samples = 0;
  EXPECT_EQ(VerifyAfterSolve(p, off, x, 1, &s, &interrupted).samples, 0);
  EXPECT_FALSE(interrupted);
  EXPECT_EQ(s.status, TerminationStatus::kConverged);

  s.status = TerminationStatus::kInterrupted;  // the solver saw the stop
  s.message = "stopped";
  EXPECT_EQ(VerifyAfterSolve(p, verify, x, 1, &s, &interrupted).samples, 0);
  EXPECT_TRUE(interrupted);
  EXPECT_EQ(s.message, "stopped");

  TiltrotorProblem signalled(RobustSpec(0));  // a stop after the solver's last evaluation
  std::atomic<bool> stop{true};
  signalled.set_stop(&stop);
  s = converged;
  EXPECT_EQ(VerifyAfterSolve(signalled, verify, x, 1, &s, &interrupted).samples, 0);
  EXPECT_TRUE(interrupted);
  EXPECT_EQ(s.status, TerminationStatus::kInterrupted);
  EXPECT_EQ(s.message, "done; interrupted after the solve (no held-out flights)");
}

}  // namespace
}  // namespace tiltopt::opt
