// The exact decoupler (controller.decoupler: exact, docs/exact_decoupler.md): its attitude
// turns the hover force into the commanded direction (checked with rotation matrices built
// here), Fig. 4's setpoint errors vanish, the line error drops >= 5x below the modified
// decoupler's, and a command with no trim ends the run with a status, never a NaN.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "tiltopt/core/controller.h"
#include "tiltopt/core/simulate.h"

namespace tiltopt {
namespace {

// R = Rz(psi) Ry(theta) Rx(phi), eq. (2), from Eigen's angle-axis rotations.
Eigen::Matrix3d Rotation(double phi, double theta, double psi) {
  return (Eigen::AngleAxisd(psi, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// For tilts, commands and yaws nobody chose, R(phi_r, theta_r, psi_r) F(alpha) w* is parallel
// to (X''_d, Y''_d, g) (to 1e-13, roundoff of a few trigonometric functions), and the slack
// is 1 - n_y^2 - u_x^2 computed here from the definition.
TEST(ExactDecoupler, AttitudePointsTheHoverForceAlongTheCommand) {
  const Vehicle<double> v = Vehicle<double>::FromConfig(VehicleConfig{});
  std::srand(7);
  auto uniform = [](double lo, double hi) {
    return lo + (hi - lo) * static_cast<double>(std::rand()) / RAND_MAX;
  };
  for (int trial = 0; trial < 200; ++trial) {
    Eigen::Vector4d alpha;
    for (int i = 0; i < 4; ++i) alpha[i] = uniform(-1.2, 1.2);
    const Eigen::Vector2d accel(uniform(-6, 6), uniform(-6, 6));
    const double psi = uniform(-3, 3);
    const TiltTerms<double> tilt = TiltTerms<double>::Compute(v, alpha);
    const ExactAttitude<double> e =
        ExactAttitudeReference(v, tilt, accel, std::sin(psi), std::cos(psi));
    // The hover force from its definition: F w* with [I^-1 tau; e_z^T F / m] w* = (0,0,0,g).
    const TiltTrig<double> trig = TiltTrig<double>::Of(alpha);
    const Eigen::Matrix<double, 3, 4> f = ThrustMatrix(v, trig);
    const Eigen::Vector4d w_star = HoverDecouplingMatrix(v, f, TorqueMatrix(v, trig))
                                       .lu()
                                       .solve(Eigen::Vector4d(0, 0, 0, v.gravity));
    const Eigen::Vector3d force = f * w_star;
    const Eigen::Vector3d d(accel[0], accel[1], v.gravity);
    const Eigen::Vector3d n_yaw = Rotation(0, 0, psi).transpose() * d.normalized();
    const double u_x = force.normalized()[0];
    EXPECT_NEAR(e.slack, 1 - n_yaw[1] * n_yaw[1] - u_x * u_x, 1e-13) << trial;
    if (e.slack <= 0) continue;
    const Eigen::Vector3d produced = Rotation(e.roll, e.pitch, psi) * force;
    EXPECT_LT(produced.normalized().cross(d.normalized()).norm(), 1e-13) << trial;
    EXPECT_GT(produced.dot(d), 0.0) << trial;
  }
}

// Fig. 4 with the exact decoupler: the setpoint steady-state error is below 1e-6 m at every
// rho of the figure and between (the modified decoupler leaves up to 0.41 m).
TEST(ExactDecoupler, Fig4SteadyStateErrorVanishes) {
  for (double rho = -0.65; rho <= 0.65 + 1e-9; rho += 0.1625) {
    Config c;
    c.gait.rho = rho;
    c.controller.decoupler = "exact";
    const RunSummary s = Simulate(c);
    ASSERT_EQ(s.status, RunStatus::kOk) << rho << ": " << s.cause;
    EXPECT_LT(s.final_error.norm(), 1e-6) << rho;
    EXPECT_LT(s.sup_error, 1e-3) << rho;  // and settled by t = 50 s
  }
}

// Line, continuous cat trot, T = 2 s, default gains: the modified decoupler's sup error is
// the README's 0.21 m; the exact one at least 5x smaller.
TEST(ExactDecoupler, LineErrorFiveTimesBelowTheModifiedDecoupler) {
  Config c;
  c.reference.type = "line";
  c.gait.type = "cat_trot_continuous";
  c.controller.decoupler = "modified";
  const RunSummary modified = Simulate(c);
  c.controller.decoupler = "exact";
  const RunSummary exact = Simulate(c);
  ASSERT_EQ(modified.status, RunStatus::kOk) << modified.cause;
  ASSERT_EQ(exact.status, RunStatus::kOk) << exact.cause;
  EXPECT_NEAR(modified.sup_error, 0.21, 0.01);
  EXPECT_LT(5.0 * exact.sup_error, modified.sup_error)
      << "exact " << exact.sup_error << " m, modified " << modified.sup_error << " m";
}

// A setpoint 50 m to the side at rho = 0.65: (28) commands Y''_d = 50 m/s^2, so n_y^2 =
// 2500 / (2500 + 9.8^2) = 0.963, while the tilted hover force (F_X, F_Y, m g) = (-1.598,
// 1.598, 4.204) N has u_x^2 = 0.112 (both computed independently with numpy): n_y^2 + u_x^2
// > 1, no attitude produces that direction. The run stops at once with status singular and
// a cause, with a finite state.
TEST(ExactDecoupler, NoTrimIsAStatusNotANaN) {
  Config c;
  c.gait.rho = 0.65;
  c.controller.decoupler = "exact";
  c.reference.setpoint.position << 0.0, 50.0, 0.0;
  const Vehicle<double> v = Vehicle<double>::FromConfig(c.vehicle);
  const TiltTerms<double> tilt =
      TiltTerms<double>::Compute(v, Eigen::Vector4d(-0.65, -0.65, 0.65, 0.65));
  const ExactAttitude<double> e =
      ExactAttitudeReference(v, tilt, Eigen::Vector2d(0.0, 50.0), 0.0, 1.0);
  EXPECT_NEAR(e.slack, 1.0 - 2500.0 / (2500.0 + 9.8 * 9.8) - 0.1120889723, 1e-9);
  ASSERT_LT(e.slack, 0.0);
  EXPECT_TRUE(std::isfinite(e.roll) && std::isfinite(e.pitch));
  const RunSummary s = Simulate(c);
  EXPECT_EQ(s.status, RunStatus::kSingular);
  EXPECT_NE(s.cause.find("decoupler exact"), std::string::npos) << s.cause;
  EXPECT_TRUE(s.final_error.allFinite());
  EXPECT_LT(s.t_end, 0.01);
  // The same command is feasible untilted (u_x = 0): no such stop (the run diverges later,
  // as with any decoupler asked for a 79 degree roll).
  c.gait.rho = 0.0;
  EXPECT_EQ(Simulate(c).cause.find("decoupler exact"), std::string::npos);
}

}  // namespace
}  // namespace tiltopt
