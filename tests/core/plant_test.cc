// The plant is not the model (plant.h): a mismatched true vehicle, lagging rate-limited tilt
// servos and saturating rotors, each checked against a closed form or an independent
// computation from the trajectory.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "tiltopt/core/closed_loop.h"
#include "tiltopt/core/simulate.h"

namespace tiltopt {
namespace {

// The paper's line experiment (42) with a cat trot of period 2 s, short enough for a test.
Config LineConfig(const char* gait, double duration) {
  Config c;
  c.reference.type = "line";
  c.gait.type = gait;
  c.sim.duration = duration;
  c.sim.settle_time = 0.0;
  return c;
}

std::vector<TrajectorySample> Trajectory(Config c) {
  c.output.interval = 0.0;  // every integrator step
  std::vector<TrajectorySample> out;
  Simulate(c, [&](const TrajectorySample& s) { out.push_back(s); });
  return out;
}

void ExpectSameSummary(const RunSummary& a, const RunSummary& b) {
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.t_end, b.t_end);
  EXPECT_EQ(a.final_error, b.final_error);
  EXPECT_EQ(a.sup_error, b.sup_error);
  EXPECT_EQ(a.ise, b.ise);
  EXPECT_EQ(a.iae, b.iae);
  EXPECT_EQ(a.effort, b.effort);
  EXPECT_EQ(a.min_decoupling_margin, b.min_decoupling_margin);
  EXPECT_EQ(a.max_rotor_speed, b.max_rotor_speed);
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.rejected_steps, b.rejected_steps);
}

// A plant block that repeats the vehicle's values runs through the plant's own dynamics
// (PlantConfig::OverridesVehicle) and must give the ideal model's numbers exactly: the same
// operations on the same values. Both integrators, all three gaits.
TEST(Plant, ExplicitPlantEqualToTheVehicleGivesTheSameNumbersExactly) {
  for (const char* integrator : {"rk4", "dopri5", "dop853"}) {
    for (const char* gait : {"fixed", "cat_trot_instant", "cat_trot_continuous"}) {
      Config ideal = LineConfig(gait, 10.0);
      ideal.sim.integrator = integrator;
      Config explicit_plant = ideal;
      const VehicleConfig& v = ideal.vehicle;
      explicit_plant.plant.mass = v.mass;
      explicit_plant.plant.arm_length = v.arm_length;
      explicit_plant.plant.gravity = v.gravity;
      explicit_plant.plant.thrust_coefficient = v.thrust_coefficient;
      explicit_plant.plant.drag_coefficient = v.drag_coefficient;
      explicit_plant.plant.inertia = v.inertia;
      ASSERT_TRUE(explicit_plant.plant.OverridesVehicle());
      SCOPED_TRACE(std::string(integrator) + " " + gait);
      ExpectSameSummary(Simulate(ideal), Simulate(explicit_plant));
    }
  }
}

// A plant key left unset takes the controller's vehicle value, not the built-in default:
// with a vehicle that differs from the defaults in every key and a plant that sets one key
// to the vehicle's own value, the numbers are the ideal model's exactly.
TEST(Plant, UnsetPlantKeysTakeTheVehiclesValues) {
  Config ideal = LineConfig("cat_trot_continuous", 10.0);
  VehicleConfig& v = ideal.vehicle;
  v.mass *= 1.1;
  v.arm_length *= 0.95;
  v.thrust_coefficient *= 1.05;
  v.drag_coefficient *= 0.9;
  v.inertia *= 1.2;
  Config one_key = ideal;
  one_key.plant.gravity = v.gravity;
  ASSERT_TRUE(one_key.plant.OverridesVehicle());
  ExpectSameSummary(Simulate(ideal), Simulate(one_key));
}

// Mass mismatch at a setpoint. At rest (U = 0, so v = 0 in (18)) the altitude row of (27)
// reads 0 = k1 (0 - Z''_model) + k3 (Z_r - Z), where the controller's model computes
// Z''_model = [0 0 1] R F w / m_c - g from the measured rotor speeds. The plant at rest has
// [0 0 1] R F w = m_p g, so Z''_model = g (m_p / m_c - 1) and
//   e_Z = Z_r - Z = (k1 / k3) g (m_p / m_c - 1):
// a heavier plant than the controller believes hangs below the setpoint, a lighter one
// above. A controller that read the plant's own acceleration would show no offset at all.
TEST(Plant, MassMismatchMovesTheAltitudeSteadyStateAsDerived) {
  for (double ratio : {1.05, 0.95}) {
    Config c;  // the setpoint at the origin, fixed gait rho = 0.65, 100 s
    c.plant.mass = ratio * c.vehicle.mass;
    const RunSummary s = Simulate(c);
    ASSERT_EQ(s.status, RunStatus::kOk);
    const AltitudeGains& k = c.controller.altitude;
    const double predicted = k.k1 / k.k3 * c.vehicle.gravity * (ratio - 1.0);
    EXPECT_GT(s.final_error[2] * (ratio - 1.0), 0.0) << "direction";
    // After 100 s the altitude loop (s^3 + 10 s^2 + 5 s + 10, slowest poles -0.21 +- 1.0i:
    // e^-21 = 1e-9 left) has converged; 1e-6 relative covers the residue and the rounding.
    EXPECT_NEAR(s.final_error[2], predicted, 1e-6 * std::abs(predicted)) << "ratio " << ratio;
  }
}

// A center-of-mass offset c adds -c x (F w) to the torque about the center of mass. An
// untilted vehicle at its hover speed has F w = (0, 0, m g) and tau(0) w = 0, so the plant
// pitches at omega_y' = (-c x (0, 0, m g))_y / I_y = c_x m g / I_y.
TEST(Plant, CenterOfMassOffsetAddsTheLeverArmOfTheThrust) {
  Config c;
  c.gait.rho = 0.0;
  c.plant.center_of_mass << 0.01, 0.0, 0.0;
  const double hover =
      std::sqrt(c.vehicle.mass * c.vehicle.gravity / (4.0 * c.vehicle.thrust_coefficient));
  c.initial.rotor_speed << -hover, hover, -hover, hover;
  const ClosedLoop<double> loop = ClosedLoop<double>::FromConfig(c);
  ClosedLoopWorkspace<double> ws;
  ClosedLoopState<double> xdot;
  loop.Derivative(0.0, 0.0, loop.InitialState(c.initial), &xdot, &ws);
  const double expected = 0.01 * c.vehicle.mass * c.vehicle.gravity / c.vehicle.inertia[1];
  // Rounding of the hover speed only: 1e-9 relative.
  EXPECT_NEAR(xdot[StateIndex::kOmega + 1], expected, 1e-9 * expected);
  EXPECT_NEAR(xdot[StateIndex::kOmega + 0], 0.0, 1e-9 * expected);
  EXPECT_NEAR(xdot[StateIndex::kOmega + 2], 0.0, 1e-9 * expected);
}

// A first-order servo lags its command by about its time constant, so the run's error
// moves by O(time constant) from the ideal servo's: halving it halves the difference.
TEST(Plant, ServoWithVanishingTimeConstantConvergesToTheIdealServo) {
  Config ideal = LineConfig("cat_trot_continuous", 6.0);
  ideal.sim.step = 1e-3;
  const RunSummary reference = Simulate(ideal);
  ASSERT_EQ(reference.status, RunStatus::kOk);
  std::vector<double> difference;
  for (double tc : {0.02, 0.01, 0.005}) {
    Config c = ideal;
    c.plant.servo.time_constant = tc;
    const RunSummary s = Simulate(c);
    ASSERT_EQ(s.status, RunStatus::kOk);
    difference.push_back((s.final_error - reference.final_error).norm());
  }
  for (size_t i = 1; i < difference.size(); ++i) {
    // First order: the ratio is 1/2 up to O(tc) terms; [0.35, 0.65] leaves room for them.
    const double ratio = difference[i] / difference[i - 1];
    EXPECT_GT(ratio, 0.35) << i;
    EXPECT_LT(ratio, 0.65) << i;
  }
  EXPECT_LT(difference.back(), 0.3 * difference.front());  // 1/4 for exactly first order
}

// Through a 3 rad/s rate limit the instant switch of rho from +A to -A at t = T/2 becomes a
// ramp: saturated while |alpha_cmd - alpha| > rate_limit * time_constant, i.e. for
// (2 A - 3 * 0.02) / 3 = 0.4133 s, then the exponential tail. Checked on the integrated
// angles, step by step, not on the rates the model computes.
TEST(Plant, RateLimitedServoRespectsItsLimitAlongTheWholeRun) {
  Config c = LineConfig("cat_trot_instant", 4.0);
  c.sim.integrator = "rk4";  // the step-by-step reading below is RK4's (5 ms steps)
  c.plant.servo.time_constant = 0.02;
  c.plant.servo.rate_limit = 3.0;
  const std::vector<TrajectorySample> run = Trajectory(c);
  ASSERT_GT(run.size(), 100u);
  double max_rate = 0.0, ramp_end = -1.0;
  const double switch_time = 0.5 * c.gait.period;
  for (size_t k = 1; k < run.size(); ++k) {
    const double dt = run[k].t - run[k - 1].t;
    if (dt <= 0.0) continue;
    max_rate = std::max(max_rate, (run[k].tilt - run[k - 1].tilt).cwiseAbs().maxCoeff() / dt);
    const double lag = (run[k].tilt_command - run[k].tilt).cwiseAbs().maxCoeff();
    if (ramp_end < 0.0 && run[k].t > switch_time && lag <= 3.0 * 0.02) ramp_end = run[k].t;
  }
  // RK4 averages stage rates that are each within the limit: rounding only.
  EXPECT_LE(max_rate, 3.0 * (1.0 + 1e-9));
  EXPECT_GE(max_rate, 3.0 * (1.0 - 1e-9));  // the limit is reached: the test is not vacuous
  const double ramp = (2.0 * c.gait.amplitude - 3.0 * 0.02) / 3.0;
  // The saturated stretch is integrated exactly; the step where it ends is 5 ms long.
  EXPECT_NEAR(ramp_end - switch_time, ramp, c.sim.step + 1e-9);
  const RunSummary s = Simulate(c);
  EXPECT_LE(s.max_tilt_rate, 3.0);
  EXPECT_GE(s.max_tilt_rate, 3.0 * (1.0 - 1e-9));
}

// The largest |varpi_i'| between step ends and the largest |varpi_i| at step ends.
std::pair<double, double> RotorExtremes(const Config& c) {
  double max_rate = 0.0, max_abs_speed = 0.0;
  const std::vector<TrajectorySample> run = Trajectory(c);
  for (size_t k = 1; k < run.size(); ++k) {
    const double dt = run[k].t - run[k - 1].t;
    if (dt <= 0.0) continue;
    const Eigen::Vector4d change = run[k].rotor_speed - run[k - 1].rotor_speed;
    max_rate = std::max(max_rate, change.cwiseAbs().maxCoeff() / dt);
    max_abs_speed = std::max(max_abs_speed, run[k].rotor_speed.cwiseAbs().maxCoeff());
  }
  return {max_rate, max_abs_speed};
}

// Rotor acceleration and speed limits clip what the plant does, the run goes on, and the
// time spent at a limit is reported. Checked on the integrated rotor speeds.
TEST(Plant, RotorLimitsClipAndAreReported) {
  Config free_rotors = LineConfig("cat_trot_continuous", 6.0);
  const RunSummary unlimited = Simulate(free_rotors);
  ASSERT_EQ(unlimited.status, RunStatus::kOk);
  EXPECT_EQ(unlimited.rotor_saturation_time, 0.0);

  // The start from 300 rad/s to hover (361 rad/s) asks for several thousand rad/s^2.
  Config c = free_rotors;
  const double max_acceleration = 0.5 * unlimited.max_rotor_acceleration;
  c.plant.rotor.max_acceleration = max_acceleration;
  RunSummary s = Simulate(c);
  ASSERT_EQ(s.status, RunStatus::kOk) << s.cause;
  EXPECT_LE(s.max_rotor_acceleration, max_acceleration);
  EXPECT_GT(s.rotor_saturation_time, 0.0);
  EXPECT_LT(s.rotor_saturation_time, s.t_end);
  // Each RK4 stage applies at most the limit: rounding only.
  const double max_rate = RotorExtremes(c).first;
  EXPECT_LE(max_rate, max_acceleration * (1.0 + 1e-9));
  EXPECT_GE(max_rate, max_acceleration * (1.0 - 1e-9));

  c = free_rotors;
  const double max_speed = 0.99 * unlimited.max_rotor_speed;
  c.plant.rotor.max_speed = max_speed;
  s = Simulate(c);
  ASSERT_EQ(s.status, RunStatus::kOk) << s.cause;
  EXPECT_LE(s.max_rotor_speed, max_speed);
  EXPECT_GT(s.rotor_saturation_time, 0.0);
  // Projected back to the limit after each step: the speed sits at it exactly.
  const double max_abs_speed = RotorExtremes(c).second;
  EXPECT_LE(max_abs_speed, max_speed);
  EXPECT_GE(max_abs_speed, max_speed * (1.0 - 1e-12));
}

// plant.rotor.min_speed is the fault threshold that zero is by default: starting above hover
// speed, the rotors slow down to it; a threshold above the slowest speed of the free run
// stops the run `diverged` with the rotor named, one below lets it finish.
TEST(Plant, RotorMinimumSpeedEndsTheRun) {
  Config c = LineConfig("cat_trot_continuous", 6.0);
  c.initial.rotor_speed << -400.0, 400.0, -400.0, 400.0;
  double slowest = std::numeric_limits<double>::infinity();
  for (const TrajectorySample& s : Trajectory(c)) {
    slowest = std::min(slowest, s.rotor_speed.cwiseAbs().minCoeff());
  }
  ASSERT_LT(slowest, 390.0);
  c.plant.rotor.min_speed = slowest - 1.0;
  EXPECT_EQ(Simulate(c).status, RunStatus::kOk);
  c.plant.rotor.min_speed = slowest + 1.0;
  const RunSummary s = Simulate(c);
  EXPECT_EQ(s.status, RunStatus::kDiverged);
  EXPECT_STREQ(FailureCause(s.status, s.cause), "rotor_speed") << s.cause;
}

}  // namespace
}  // namespace tiltopt
