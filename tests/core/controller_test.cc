// The controller's options that the paper's figures never exercise, each against a reference
// derived here: the acceleration feed-forward (the closed form of the PD (28) tracking error
// on the circle) and a non-zero yaw reference (rotation invariance of the closed loop).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <complex>
#include <vector>

#include "tiltopt/core/simulate.h"

namespace tiltopt {
namespace {

// ---- Acceleration feed-forward on the circle ----------------------------------------------
//
// Untilted (fixed gait, rho = 0: no hover lateral force, both decouplers agree) the decoupler
// turns the commanded planar acceleration a_d of (28) into roll/pitch references
// a_d / g (small angles: the needed tilt is R w^2 / g = 5e-3 rad, whose tan-vs-angle error is
// 1e-5 relative), and the attitude loop (26) closes (s^3 + k1 s^2 + k2 s + k3) phi = k3 phi_r,
// so the planar acceleration is H(s) a_d with H = k3 / (s^3 + k1 s^2 + k2 s + k3). With
// z = X + iY, the circle z_r = R e^{iwt} and e = z_r - z:
//   s^2 z = H (f s^2 z_r + (p1 s + p2) e),  f = 1 with the feed-forward, 0 without,
// so at s = iw the steady error is e = s^2 (1 - f H) / (s^2 + H (p1 s + p2)) z_r, a circle of
// constant radius |e| (the sup error). Without feed-forward |e| ~ R w^2 / |p2 - w^2 + i p1 w|
// = 0.0502 m; with it only the attitude loop's lag is left, |1 - H| ~ w k2 / k3: 7.5e-4 m.
double PredictedCircleError(const Config& c, bool feedforward) {
  using C = std::complex<double>;
  const double w = c.reference.circle.angular_rate, radius = c.reference.circle.radius;
  const C s(0.0, w);
  const Eigen::Vector3d& k = c.controller.attitude.k1;  // roll = pitch gains here
  const double k1 = k[0], k2 = c.controller.attitude.k2[0], k3 = c.controller.attitude.k3[0];
  const C h = k3 / (s * s * s + k1 * s * s + k2 * s + k3);
  const double p1 = c.controller.position.k1[0], p2 = c.controller.position.k2[0];
  const C e = s * s * (1.0 - (feedforward ? 1.0 : 0.0) * h) / (s * s + h * (p1 * s + p2));
  return radius * std::abs(e);
}

Config UntiltedCircle(bool feedforward) {
  Config c;
  c.gait.type = "fixed";
  c.gait.rho = 0.0;
  c.reference.type = "circle";
  c.reference.acceleration_feedforward = feedforward;
  // Start on the circle with its velocity; the position loop's poles (-0.5 +- 0.87i) leave
  // e^-30 of the start-up transient by the window at 60 s.
  c.initial.position << 5.0, 0.0, 0.0;
  c.initial.velocity << 0.0, 0.5, 0.0;
  c.sim.duration = 90.0;
  c.sim.settle_time = 60.0;
  return c;
}

// Tolerance 2 % of each prediction: it neglects the tan-vs-angle error (1e-5), the altitude
// loop's response to the tilt (second order in the tilt angle, 2.5e-5), and the RK4 error
// (~1e-8 m); the two predictions differ by a factor 67, so any error in whether or how much
// the acceleration is fed forward (a sign, a factor) lands far outside.
TEST(Controller, AccelerationFeedForwardLeavesOnlyTheAttitudeLoopLagOnTheCircle) {
  const Config without = UntiltedCircle(false), with = UntiltedCircle(true);
  const RunSummary a = Simulate(without), b = Simulate(with);
  ASSERT_EQ(a.status, RunStatus::kOk) << a.cause;
  ASSERT_EQ(b.status, RunStatus::kOk) << b.cause;
  const double predicted_without = PredictedCircleError(without, false);
  const double predicted_with = PredictedCircleError(with, true);
  EXPECT_NEAR(predicted_without, 0.0502, 1e-4);  // R w^2 / |p2 - w^2 + i p1 w|, nearly
  EXPECT_NEAR(predicted_with, 7.5e-4, 1e-5);     // R w^2 |1 - H| / ..., nearly
  EXPECT_NEAR(a.sup_error, predicted_without, 0.02 * predicted_without);
  EXPECT_NEAR(b.sup_error, predicted_with, 0.02 * predicted_with);
}

// ---- Yaw reference ---------------------------------------------------------------------
//
// Nothing in the model or the controller prefers a heading: gravity is along Z, thrust and
// torques live in the body frame, (28) is written in the world frame, and the decoupler
// (7)-(8) rotates a_d by -psi_r before turning it into (phi_r, theta_r). So if (P, R) is a
// flight for yaw reference 0, setpoint P_r and start (P_0, R_0), then (Rz P, Rz R) is the
// flight for yaw reference psi_r, setpoint Rz P_r and start (Rz P_0, Rz R_0), Rz the rotation
// by psi_r about Z: the same rotor speeds and body rates, positions and errors rotated, yaw
// shifted by psi_r. The steady state of a setpoint run is unique (docs/conventions.md: it is
// algebraic), so from any start the psi_r run settles to the psi_r = 0 steady error rotated.
constexpr double kYaw = 0.5;

Eigen::Vector3d RotZ(const Eigen::Vector3d& v) {
  return Eigen::AngleAxisd(kYaw, Eigen::Vector3d::UnitZ()) * v;
}

std::vector<TrajectorySample> Rows(const Config& c) {
  std::vector<TrajectorySample> rows;
  const RunSummary s = Simulate(c, [&](const TrajectorySample& r) { rows.push_back(r); });
  EXPECT_EQ(s.status, RunStatus::kOk) << s.cause;
  return rows;
}

// Tolerance 1e-9 m, rad: the two runs differ by the rounding of the rotated inputs (1e-16
// relative), carried through a contracting closed loop over 2000 steps. On rk4's fixed grid:
// an adaptive pair chooses its steps from the rotated state's components, and the two runs
// then differ by the integration error (dop853 at its defaults: 3e-9 rad, 1e-5 rad/s).
TEST(Controller, YawReferenceRotatesTheWholeFlight) {
  // Both configs built afresh rather than copied: copying a Config's disengaged
  // std::optional<Eigen::Vector3d> draws a false -Wmaybe-uninitialized from GCC 12.
  const auto base = [] {
    Config c;
    c.reference.setpoint.position << 1.0, -2.0, 0.5;
    c.initial.position << 0.3, 0.2, 0.0;
    c.sim.duration = 10.0;
    c.sim.integrator = "rk4";
    c.output.interval = 0.1;
    return c;
  };
  const Config zero = base();
  Config yawed = base();
  yawed.controller.yaw_reference = kYaw;
  yawed.reference.setpoint.position = RotZ(zero.reference.setpoint.position);
  yawed.initial.position = RotZ(zero.initial.position);
  yawed.initial.attitude[2] = kYaw;
  const std::vector<TrajectorySample> a = Rows(zero), b = Rows(yawed);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.size(), 101u);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_LE((b[i].position - RotZ(a[i].position)).norm(), 1e-9) << "t = " << a[i].t;
    EXPECT_LE((b[i].error - RotZ(a[i].error)).norm(), 1e-9) << "t = " << a[i].t;
    EXPECT_NEAR(b[i].attitude[0], a[i].attitude[0], 1e-9) << "t = " << a[i].t;
    EXPECT_NEAR(b[i].attitude[1], a[i].attitude[1], 1e-9) << "t = " << a[i].t;
    EXPECT_NEAR(b[i].attitude[2], a[i].attitude[2] + kYaw, 1e-9) << "t = " << a[i].t;
    EXPECT_LE((b[i].rotor_speed - a[i].rotor_speed).norm(), 1e-6) << "t = " << a[i].t;
  }
  // The flight is not trivially level: the errors and angles the check compares are large.
  EXPECT_GT(a[10].error.head<2>().norm(), 0.1);
}

// From a start 0.1 rad off (level, yaw 0.4; a 0.5 rad step from yaw 0 asks the yaw loop for
// more torque than rotors starting at 300 rad/s give without one crossing zero, and the run
// stops diverged) the yaw settles to psi_r, and the steady setpoint error is the psi_r = 0
// one rotated. Tolerances 1e-6 rad and 1e-6 m: after 100 s both runs sit at their steady
// states to ~1e-14 (the transient decays at least as e^(-0.2 t)).
TEST(Controller, YawSettlesToItsReferenceAndTheSteadyErrorRotatesWithIt) {
  const auto base = [] {  // built afresh, not copied (see YawReferenceRotatesTheWholeFlight)
    Config c;             // fixed gait rho = 0.65, modified decoupler: Fig. 4's B1
    c.sim.duration = 100.0;
    return c;
  };
  const Config zero = base();
  Config yawed = base();
  yawed.controller.yaw_reference = kYaw;
  yawed.initial.attitude[2] = kYaw - 0.1;
  const std::vector<TrajectorySample> a = Rows(zero), b = Rows(yawed);
  ASSERT_FALSE(a.empty());
  ASSERT_FALSE(b.empty());
  EXPECT_NEAR(b.back().attitude[2], kYaw, 1e-6);
  EXPECT_NEAR(a.back().attitude[2], 0.0, 1e-6);
  EXPECT_LE((b.back().error - RotZ(a.back().error)).norm(), 1e-6);
  EXPECT_GT(a.back().error.head<2>().norm(), 0.3);  // B1: (-0.38, 0.17), far from zero
}

}  // namespace
}  // namespace tiltopt
