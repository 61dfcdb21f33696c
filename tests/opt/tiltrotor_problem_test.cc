// The tilt-rotor problem: parameter paths, validation, constraint values against closed
// forms, and automatic-differentiation gradients of whole simulations against central
// differences.
#include "tiltopt/opt/tiltrotor_problem.h"

#include <gtest/gtest.h>

#include <cmath>
#include <optional>

#include "tiltopt/core/conditions.h"

namespace tiltopt::opt {
namespace {

TEST(SetConfigParameter, ScalarsVectorsIndicesAndRho) {
  Config c;
  EXPECT_TRUE(SetConfigParameter(&c, "gait.period", 3.5));
  EXPECT_EQ(c.gait.period, 3.5);
  EXPECT_TRUE(SetConfigParameter(&c, "controller.attitude.k1", 7.0));
  EXPECT_EQ(c.controller.attitude.k1, Eigen::Vector3d(7, 7, 7));
  EXPECT_TRUE(SetConfigParameter(&c, "controller.attitude.k2[1]", 9.0));
  EXPECT_EQ(c.controller.attitude.k2, Eigen::Vector3d(1200, 9, 1200));
  EXPECT_TRUE(SetConfigParameter(&c, "vehicle.inertia[2]", 5e-3));
  EXPECT_EQ(c.vehicle.inertia[2], 5e-3);
  EXPECT_FALSE(SetConfigParameter(&c, "controller.attitude.k2[3]", 1.0));  // out of range
  EXPECT_FALSE(SetConfigParameter(&c, "vehicle.mas", 1.0));
  EXPECT_FALSE(SetConfigParameter(&c, "gait.type", 1.0));  // not numeric
  EXPECT_FALSE(SetConfigParameter(&c, "gait.period[0]", 1.0));
}

ProblemSpec LineSpec() {
  ProblemSpec spec;
  ScenarioSpec s;
  s.name = "line";
  s.config.reference.type = "line";
  s.config.gait.type = "cat_trot_continuous";
  s.config.sim.duration = 8.0;
  s.config.sim.settle_time = 2.0;
  s.config.sim.integrator = "rk4";  // fixed steps for AD against differences (problems/README.md)
  spec.scenarios.push_back(s);
  spec.parameters.push_back({"position_k2",
                             {"controller.position.k2[0]", "controller.position.k2[1]"},
                             0.2,
                             5.0,
                             1.0,
                             false});
  spec.parameters.push_back({"attitude_k3_rp",
                             {"controller.attitude.k3[0]", "controller.attitude.k3[1]"},
                             2000.0,
                             20000.0,
                             8000.0,
                             true});
  spec.parameters.push_back({"amplitude", {"gait.amplitude"}, 0.1, 1.0, 0.65, false});
  spec.objective = {{"ise", 1.0}, {"sup_error", 0.5}};
  spec.constraints.max_rotor_speed = 900.0;
  spec.constraints.metric_bounds.push_back({"sup_error", "", 2.0});
  return spec;
}

TEST(ProblemSpecValidation, RejectsWhatCannotBeOptimized) {
  EXPECT_TRUE(ValidateProblemSpec(LineSpec()).empty());
  ProblemSpec bad = LineSpec();
  bad.parameters[0].paths = {"controller.position.kk"};
  bad.parameters[1].lower = bad.parameters[1].upper;  // empty bounds
  bad.parameters[2].initial = 2.0;                    // outside
  bad.objective.push_back({"speed", 1.0});            // unknown metric
  const std::vector<std::string> issues = ValidateProblemSpec(bad);
  ASSERT_EQ(issues.size(), 4u);
  EXPECT_NE(issues[0].find("controller.position.kk"), std::string::npos);
  EXPECT_NE(issues[1].find("empty bounds"), std::string::npos);
  EXPECT_NE(issues[2].find("outside"), std::string::npos);
  EXPECT_NE(issues[3].find("speed"), std::string::npos);
}

TEST(TiltrotorProblem, ConstraintValuesMatchTheClosedForms) {
  ProblemSpec spec = LineSpec();
  spec.constraints.max_tilt_rate = 2.0;
  const TiltrotorProblem p(spec);
  const Evaluation e = p.Evaluate(p.initial_point(), false);
  ASSERT_TRUE(e.ok) << e.status;
  const std::vector<std::string> names = p.constraint_names();
  ASSERT_EQ(static_cast<int>(names.size()), e.constraints.size());
  auto value = [&](const std::string& name) {
    for (size_t i = 0; i < names.size(); ++i) {
      if (names[i] == name) return e.constraints[static_cast<Eigen::Index>(i)];
    }
    ADD_FAILURE() << "no constraint " << name;
    return 0.0;
  };
  // Continuous gait: tilt rate 4 A / T = 4 * 0.65 / 2 = 1.3 rad/s.
  EXPECT_NEAR(value("max_tilt_rate[line]"), 2.0 - 1.3, 1e-12);
  // (20) over rho in [-0.65, 0.65]: smallest at the ends, 4 cos^2(0.65), margin 0.1.
  EXPECT_NEAR(value("invertibility(20)[line]"), 4 * std::pow(std::cos(0.65), 2) - 0.1, 1e-9);
  // (38) for roll with the default gains: 60 * 1200 - 8000, margin 1e-3.
  EXPECT_NEAR(value("routh(38)[roll]"), 60.0 * 1200.0 - 8000.0 - 1e-3, 1e-9);
  EXPECT_NEAR(value("routh(40)[y]"), 1.0 - 1e-3, 1e-12);
  // The printed paper gains violate (38) on roll: the constraint is negative there.
  ProblemSpec printed = spec;
  printed.scenarios[0].config.controller.attitude.k1 << 1, 1, 1;
  printed.scenarios[0].config.controller.attitude.k2 << 10, 10, 1;
  printed.parameters[1].initial = 50.0;
  printed.parameters[1].lower = 1.0;
  const TiltrotorProblem pp(printed);
  const Evaluation ep = pp.Evaluate(pp.initial_point(), false);
  const auto it = std::find(names.begin(), names.end(), "routh(38)[roll]");
  EXPECT_LT(ep.constraints[it - names.begin()], 0.0);
  EXPECT_FALSE(ep.ok);  // and the run diverges: a finite penalty, not a crash
  EXPECT_TRUE(std::isfinite(ep.objective));
}

// Exact gradients (ceres::Jet through the simulation) against central differences of the
// double simulation with relative step 1e-6: truncation ~1e-12 and roundoff
// ~1e-16 / 1e-6 = 1e-10 relative to the function, so 1e-5 relative (of the larger of the
// derivative and the function scale) bounds both with room; the nonsmooth metrics
// (sup_error, min decoupling margin) are piecewise smooth and agree away from a switch of
// their argmax, which a step of 1e-6 does not cross here.
// AD against central differences of the same evaluation: the objective to 1e-12 relative
// (the same flight in Jet and in double arithmetic, atan vs atan2 shortcuts), its gradient
// to 1e-5 and the constraint Jacobian to 1e-4 of each entry's scale (the tolerances both
// callers used before they shared this).
void ExpectAdMatchesDifferences(const TiltrotorProblem& p, const Evaluation& ad,
                                const Evaluation& fd, const std::string& label) {
  EXPECT_NEAR(ad.objective, fd.objective, 1e-12 * std::abs(fd.objective)) << label;
  for (int j = 0; j < p.num_variables(); ++j) {
    const double scale =
        std::max(std::abs(fd.objective_gradient[j]), 1e-3 * std::abs(fd.objective));
    EXPECT_NEAR(ad.objective_gradient[j], fd.objective_gradient[j], 1e-5 * scale)
        << label << " " << p.variable_names()[j];
  }
  const std::vector<std::string> names = p.constraint_names();
  for (int i = 0; i < p.num_constraints(); ++i) {
    for (int j = 0; j < p.num_variables(); ++j) {
      const double d = fd.constraint_jacobian(i, j);
      const double scale = std::max({std::abs(d), 1e-3 * std::abs(fd.constraints[i]), 1e-9});
      EXPECT_NEAR(ad.constraint_jacobian(i, j), d, 1e-4 * scale)
          << label << " " << names[i] << " / " << p.variable_names()[j];
    }
  }
}

TEST(TiltrotorProblem, AutomaticGradientsMatchCentralDifferences) {
  const TiltrotorProblem p(LineSpec());
  const Eigen::VectorXd x = p.initial_point();
  const Evaluation ad = p.Evaluate(x, true);
  const Evaluation fd = p.EvaluateFiniteDifference(x);
  ASSERT_TRUE(ad.ok) << ad.status;
  ExpectAdMatchesDifferences(p, ad, fd, "line");
  EXPECT_NE(ad.objective_gradient[0], 0.0);
}

// Least squares: 1/2 |r|^2 samples the planar errors every 50 ms with weight interval, so it
// approximates 1/2 of the planar ise: a Riemann sum of a smooth error with 121 samples over
// [2, 8] s, both ends included, is off by about dt (e(2)^2 + e(8)^2) / 2 / ise ~ 1 % plus
// O(dt^2); 5 % leaves room. The planar ise comes independently from the trajectory (every
// step a row, trapezoid rule, as Simulate.MetricsAgreeWithTheTrajectory checks).
TEST(TiltrotorProblem, ResidualsApproximateHalfThePlanarIseAndHaveExactJacobians) {
  ProblemSpec spec = LineSpec();
  spec.scenarios[0].config.reference.line.velocity << 1.5, 1.5, 0;  // planar motion
  const TiltrotorProblem p(spec);
  const Eigen::VectorXd x = p.initial_point();
  Eigen::VectorXd r;
  Eigen::MatrixXd jac;
  ASSERT_TRUE(p.EvaluateResiduals(x, &r, &jac));
  ASSERT_EQ(r.size(), p.num_residuals());
  EXPECT_EQ(p.num_residuals(), 2 * (static_cast<int>(std::floor(6.0 / 0.05 + 1e-9)) + 1));
  Config c = p.ConfigsAt(x)[0];
  c.output.interval = 0.0;
  double planar_ise = 0.0, t_prev = 0.0, e2_prev = 0.0;
  Simulate(c, [&](const TrajectorySample& row) {
    const double e2 = row.error.head<2>().squaredNorm();
    if (t_prev >= c.sim.settle_time - 1e-12) planar_ise += 0.5 * (row.t - t_prev) * (e2 + e2_prev);
    t_prev = row.t;
    e2_prev = e2;
  });
  ASSERT_GT(planar_ise, 0.0);
  EXPECT_NEAR(0.5 * r.squaredNorm(), 0.5 * planar_ise, 0.05 * 0.5 * planar_ise);
  for (int j = 0; j < p.num_variables(); ++j) {
    const double h = 1e-6 * std::max(1.0, std::abs(x[j]));
    Eigen::VectorXd xp = x, xm = x, rp, rm;
    xp[j] += h;
    xm[j] -= h;
    ASSERT_TRUE(p.EvaluateResiduals(xp, &rp, nullptr));
    ASSERT_TRUE(p.EvaluateResiduals(xm, &rm, nullptr));
    const Eigen::VectorXd fd = (rp - rm) / (2 * h);
    EXPECT_LE((jac.col(j) - fd).norm(), 1e-5 * std::max(fd.norm(), 1e-3 * r.norm()))
        << p.variable_names()[j];
  }
}

// Every numeric key of the periodic gait is a parameter path; an unset gait.amplitudes or
// gait.phases entry starts from the pattern's, the others keep it.
TEST(SetConfigParameter, PeriodicGaitKeys) {
  Config c;
  c.gait.type = "periodic";
  EXPECT_TRUE(SetConfigParameter(&c, "gait.switch_fraction", 0.3));
  EXPECT_EQ(c.gait.switch_fraction, 0.3);
  EXPECT_TRUE(SetConfigParameter(&c, "gait.phases[2]", 0.25));
  EXPECT_EQ(*c.gait.phases, Eigen::Vector4d(0, 0, 0.25, 0));
  EXPECT_TRUE(SetConfigParameter(&c, "gait.amplitudes[0]", 0.5));
  EXPECT_EQ(*c.gait.amplitudes, Eigen::Vector4d(0.5, -1, 1, 1));  // cat_trot's signs
  EXPECT_TRUE(SetConfigParameter(&c, "gait.bias[3]", -0.1));
  EXPECT_EQ(c.gait.bias[3], -0.1);
  EXPECT_TRUE(SetConfigParameter(&c, "gait.harmonics[7]", 0.2));
  EXPECT_EQ(c.gait.harmonics[7], 0.2);
  EXPECT_FALSE(SetConfigParameter(&c, "gait.harmonics[8]", 0.2));
  EXPECT_FALSE(SetConfigParameter(&c, "gait.switch_fraction[0]", 0.2));
}

// AD through the smooth waveforms and the exact decoupler, against central differences
// (tolerances as in AutomaticGradientsMatchCentralDifferences): for fourier (no breakpoints)
// a phase, a harmonic, a bias and the amplitude; for smooth_square also the keys that move
// its breakpoints and with them the step grid (switch fraction, a phase, the period), which
// the run carries as T (Gait::NextBreakpoint): with the breakpoints as plain doubles their
// columns are off by more than the tolerance.
// A phase of rotor 2 of 0.1 period breaks the pattern's symmetry enough that both
// decouplers lose the flight (a rotor speed crosses zero at 1.44 s); 0.02 flies.
TEST(TiltrotorProblem, GradientsThroughSmoothWaveformsAndTheExactDecoupler) {
  for (const char* waveform : {"smooth_square", "fourier"}) {
    ProblemSpec spec = LineSpec();
    Config& c = spec.scenarios[0].config;
    c.gait.type = "periodic";
    c.gait.waveform = waveform;
    c.gait.switch_fraction = 0.6;
    c.gait.harmonics << 1.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0;
    c.gait.phases = Eigen::Vector4d(0.0, 0.02, 0.0, 0.0);
    c.controller.decoupler = "exact";
    spec.parameters = {{"amplitude", {"gait.amplitude"}, 0.1, 1.0, 0.65, false},
                       {"bias_1", {"gait.bias[0]"}, -0.2, 0.2, 0.05, false}};
    spec.parameters.push_back({"phase_2", {"gait.phases[1]"}, -0.5, 0.5, 0.02, false});
    if (std::string(waveform) == "fourier") {
      spec.parameters.push_back({"a3", {"gait.harmonics[4]"}, -0.3, 0.3, 0.1, false});
    } else {
      spec.parameters.push_back(
          {"switch_fraction", {"gait.switch_fraction"}, 0.1, 1.0, 0.6, false});
      spec.parameters.push_back({"period", {"gait.period"}, 0.5, 6.0, 2.0, false});
    }
    spec.constraints.max_tilt_rate = 10.0;
    const TiltrotorProblem p(spec);
    const Eigen::VectorXd x = p.initial_point();
    const Evaluation ad = p.Evaluate(x, true);
    const Evaluation fd = p.EvaluateFiniteDifference(x);
    ASSERT_TRUE(ad.ok) << waveform << ": " << ad.status;
    ExpectAdMatchesDifferences(p, ad, fd, waveform);
  }
}

// More parameters than one Jet has derivative slots (16): every attitude, altitude and
// position gain on its own, the gait amplitude, the mass and the yaw reference (whose column
// no Jet run sees), 19 in all, so the Jets run in two chunks of 16 and 3.
ProblemSpec ManyParameterSpec() {
  ProblemSpec spec = LineSpec();
  spec.scenarios[0].config.reference.line.velocity << 1.5, 1.5, 0;  // planar motion
  spec.parameters.clear();
  const Config c;
  auto add = [&](const std::string& path, double value, bool log_scale) {
    spec.parameters.push_back({path, {path}, 0.5 * value, 2.0 * value, value, log_scale});
  };
  for (const char* gain : {"k1", "k2", "k3"}) {
    const Eigen::Vector3d& k = gain[1] == '1'   ? c.controller.attitude.k1
                               : gain[1] == '2' ? c.controller.attitude.k2
                                                : c.controller.attitude.k3;
    for (int i = 0; i < 3; ++i) {
      add(std::string("controller.attitude.") + gain + "[" + std::to_string(i) + "]", k[i], i == 2);
    }
  }
  add("controller.altitude.k1", c.controller.altitude.k1, false);
  add("controller.altitude.k2", c.controller.altitude.k2, false);
  add("controller.altitude.k3", c.controller.altitude.k3, false);
  for (int i = 0; i < 2; ++i) {
    add("controller.position.k1[" + std::to_string(i) + "]", c.controller.position.k1[i], false);
    add("controller.position.k2[" + std::to_string(i) + "]", c.controller.position.k2[i], false);
  }
  add("gait.amplitude", 0.65, false);
  add("vehicle.mass", c.vehicle.mass, false);
  // A small yaw reference: a large step from yaw 0 drives a rotor speed through zero.
  spec.parameters.push_back({"yaw", {"controller.yaw_reference"}, -0.5, 0.5, 0.02, false});
  return spec;
}

// With 19 parameters the residual Jacobian (two Jet runs of 16 and 3 directions, plus the
// yaw column by differences) matches central differences column by column, with the
// tolerance of the test above; and asking for the Jacobian leaves the residuals as the
// double run gives them (1e-10 relative: the same flight in Jet and double arithmetic, which
// agree to ~1e-12; a Jet written past its slots moved them by 6e-6 in issue 8).
TEST(TiltrotorProblem, ResidualJacobianWithMoreParametersThanJetSlotsMatchesDifferences) {
  const TiltrotorProblem p(ManyParameterSpec());
  ASSERT_EQ(p.num_variables(), 19);
  const Eigen::VectorXd x = p.initial_point();
  Eigen::VectorXd r, r_plain;
  Eigen::MatrixXd jac;
  ASSERT_TRUE(p.EvaluateResiduals(x, &r, &jac));
  ASSERT_TRUE(p.EvaluateResiduals(x, &r_plain, nullptr));
  ASSERT_EQ(r.size(), r_plain.size());
  EXPECT_LE((r - r_plain).norm(), 1e-10 * r_plain.norm());
  ASSERT_EQ(jac.cols(), 19);
  for (int j = 0; j < p.num_variables(); ++j) {
    const double h = 1e-6 * std::max(1.0, std::abs(x[j]));
    Eigen::VectorXd xp = x, xm = x, rp, rm;
    xp[j] += h;
    xm[j] -= h;
    ASSERT_TRUE(p.EvaluateResiduals(xp, &rp, nullptr));
    ASSERT_TRUE(p.EvaluateResiduals(xm, &rm, nullptr));
    const Eigen::VectorXd fd = (rp - rm) / (2 * h);
    EXPECT_GT(fd.norm(), 0.0) << p.variable_names()[j];  // every column carries information
    EXPECT_LE((jac.col(j) - fd).norm(), 1e-5 * std::max(fd.norm(), 1e-3 * r.norm()))
        << p.variable_names()[j];
  }
}

// The same problem through Evaluate: exact gradients in chunks instead of the former
// fall-back to differences, against EvaluateFiniteDifference (tolerances as above).
TEST(TiltrotorProblem, GradientWithMoreParametersThanJetSlotsMatchesDifferences) {
  const TiltrotorProblem p(ManyParameterSpec());
  const Eigen::VectorXd x = p.initial_point();
  const Evaluation ad = p.Evaluate(x, true);
  const Evaluation fd = p.EvaluateFiniteDifference(x);
  ASSERT_TRUE(ad.ok) << ad.status;
  EXPECT_NEAR(ad.objective, fd.objective, 1e-12 * std::abs(fd.objective));
  for (int j = 0; j < p.num_variables(); ++j) {
    const double scale =
        std::max(std::abs(fd.objective_gradient[j]), 1e-3 * std::abs(fd.objective));
    EXPECT_NEAR(ad.objective_gradient[j], fd.objective_gradient[j], 1e-5 * scale)
        << p.variable_names()[j];
  }
  for (int i = 0; i < p.num_constraints(); ++i) {
    for (int j = 0; j < p.num_variables(); ++j) {
      const double d = fd.constraint_jacobian(i, j);
      const double scale = std::max({std::abs(d), 1e-3 * std::abs(fd.constraints[i]), 1e-9});
      EXPECT_NEAR(ad.constraint_jacobian(i, j), d, 1e-4 * scale)
          << p.constraint_names()[i] << " / " << p.variable_names()[j];
    }
  }
}

TEST(SetConfigParameter, PlantKeysStartFromTheVehicle) {
  Config c;
  EXPECT_TRUE(SetConfigParameter(&c, "plant.inertia[1]", 4e-3));
  EXPECT_EQ(*c.plant.inertia, Eigen::Vector3d(2.24e-3, 4e-3, 4.80e-3));
  EXPECT_FALSE(c.plant.mass.has_value());  // only the key set is filled in
  EXPECT_TRUE(SetConfigParameter(&c, "plant.mass", 0.5));
  EXPECT_EQ(c.plant.mass, std::optional<double>(0.5));
  EXPECT_EQ(c.vehicle.mass, 0.429);
  EXPECT_TRUE(SetConfigParameter(&c, "plant.servo.time_constant", 0.03));
  EXPECT_EQ(c.plant.servo.time_constant, 0.03);
  EXPECT_TRUE(SetConfigParameter(&c, "plant.center_of_mass[2]", 0.01));
  EXPECT_EQ(c.plant.center_of_mass[2], 0.01);
  EXPECT_FALSE(SetConfigParameter(&c, "plant.mas", 1.0));
}

// Plant keys are Jet-seeded like vehicle keys. With a plant of its own (here: its inertia
// set), an unset plant key follows the vehicle, so d/d vehicle.mass must move the plant's
// mass too; forgetting that shows as an AD gradient that differences do not confirm.
TEST(TiltrotorProblem, PlantKeyGradientsMatchCentralDifferences) {
  ProblemSpec spec = LineSpec();
  Config& c = spec.scenarios[0].config;
  c.plant.inertia = Eigen::Vector3d(2.4e-3, 2.9e-3, 5.0e-3);
  c.plant.servo.time_constant = 0.05;
  // plant.mass stays unset (the parameters write their paths into the configs).
  spec.parameters = {{"plant_arm", {"plant.arm_length"}, 0.15, 0.2, 0.18, false},
                     {"vehicle_mass", {"vehicle.mass"}, 0.3, 0.6, 0.429, false},
                     {"servo", {"plant.servo.time_constant"}, 0.02, 0.1, 0.05, false},
                     {"com_x", {"plant.center_of_mass[0]"}, -0.02, 0.02, 0.002, false}};
  spec.objective = {{"ise", 1.0}};
  spec.constraints = ConstraintSpec{};
  ASSERT_TRUE(ValidateProblemSpec(spec).empty());
  const TiltrotorProblem p(spec);
  const Eigen::VectorXd x = p.initial_point();
  const Evaluation ad = p.Evaluate(x, true);
  const Evaluation fd = p.EvaluateFiniteDifference(x);
  ASSERT_TRUE(ad.ok) << ad.status;
  for (int j = 0; j < p.num_variables(); ++j) {
    // Central differences with h = 1e-6: truncation and rounding near 1e-6 relative.
    const double scale =
        std::max(std::abs(fd.objective_gradient[j]), 1e-3 * std::abs(fd.objective));
    EXPECT_NEAR(ad.objective_gradient[j], fd.objective_gradient[j], 1e-5 * scale)
        << p.variable_names()[j];
    EXPECT_NE(ad.objective_gradient[j], 0.0) << p.variable_names()[j];
  }
}

}  // namespace
}  // namespace tiltopt::opt
