// Fig. 4 regression: the setpoint steady-state errors for five fixed tilts and both
// decouplers, from full simulations and from the algebraic steady state (docs/conventions.md).
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>

#include "tiltopt/core/simulate.h"

namespace tiltopt {
namespace {

struct Fig4Point {
  const char* label;
  const char* decoupler;
  double rho;
  double e_x, e_y;  // printed in Fig. 4 (labels A/B as the numbers settle it, docs/conventions.md)
};

// A: conventional decoupler (7)-(8); B: modified decoupler (9)-(11).
const Fig4Point kFig4[] = {
    {"A1", "conventional", 0.65, 3.35, -3.56},  {"A2", "conventional", 0.325, 1.61, -1.64},
    {"A3", "conventional", 0.0, 0.0, 0.0},      {"A4", "conventional", -0.325, -1.61, 1.64},
    {"A5", "conventional", -0.65, -3.35, 3.56}, {"B1", "modified", 0.65, -0.38, 0.17},
    {"B2", "modified", 0.325, -0.04, 0.02},     {"B3", "modified", 0.0, 0.0, 0.0},
    {"B4", "modified", -0.325, 0.04, -0.02},    {"B5", "modified", -0.65, 0.38, -0.17},
};

// The paper prints two decimals: a value rounds to the print when within half a unit.
constexpr double kPrintTolerance = 0.005;

// The steady state at rest, solved here without the simulator: unknowns w (4 thrust
// parameters varpi|varpi|) and roll, pitch; equations tau(alpha) w = 0 (3) and
// F(alpha) w = m g R(roll, pitch, 0)^T e_z (3). Written from (2), (3), (5) directly and
// solved by Newton with a forward-difference Jacobian.
Eigen::Vector2d AlgebraicSteadyStateError(const char* decoupler, double rho) {
  const VehicleConfig v;
  const PositionGains k;
  const double kf = v.thrust_coefficient, km = v.drag_coefficient, l = v.arm_length;
  const Eigen::Vector4d alpha(-rho, -rho, rho, rho);
  Eigen::Vector4d s, c;
  for (int i = 0; i < 4; ++i) {
    s[i] = std::sin(alpha[i]);
    c[i] = std::cos(alpha[i]);
  }
  Eigen::Matrix<double, 3, 4> f, tau;
  f << 0, kf * s[1], 0, -kf * s[3], kf * s[0], 0, -kf * s[2], 0, -kf * c[0], kf * c[1], -kf * c[2],
      kf * c[3];
  tau << 0, l * kf * c[1] - km * s[1], 0, -l * kf * c[3] + km * s[3],  //
      l * kf * c[0] + km * s[0], 0, -l * kf * c[2] - km * s[2], 0,     //
      l * kf * s[0] - km * c[0], -l * kf * s[1] - km * c[1], l * kf * s[2] - km * c[2],
      -l * kf * s[3] - km * c[3];
  const double mg = v.mass * v.gravity;
  auto residual = [&](const Eigen::Matrix<double, 6, 1>& u) {
    const Eigen::Vector4d w = u.head<4>();
    const double phi = u[4], theta = u[5];
    // Third row of R (2) with psi = 0, i.e. R^T e_z.
    const Eigen::Vector3d down(-std::sin(theta), std::sin(phi) * std::cos(theta),
                               std::cos(phi) * std::cos(theta));
    Eigen::Matrix<double, 6, 1> r;
    r.head<3>() = tau * w / (l * kf * 1e5);  // scaled to order 1
    r.tail<3>() = (f * w - mg * down) / mg;
    return r;
  };
  const double w0 = mg / (4 * kf);
  Eigen::Matrix<double, 6, 1> u;
  u << -w0, w0, -w0, w0, 0, 0;
  for (int it = 0; it < 50; ++it) {
    const Eigen::Matrix<double, 6, 1> r = residual(u);
    if (r.norm() < 1e-14) break;
    Eigen::Matrix<double, 6, 6> jac;
    for (int j = 0; j < 6; ++j) {
      Eigen::Matrix<double, 6, 1> du = u;
      const double step = 1e-7 * std::max(1.0, std::abs(u[j]));
      du[j] += step;
      jac.col(j) = (residual(du) - r) / step;
    }
    u -= jac.fullPivLu().solve(r);
  }
  EXPECT_LT(residual(u).norm(), 1e-10);
  const double phi = u[4], theta = u[5];
  // The decoupler at rest: phi = phi_r, theta = theta_r; with psi_r = 0 and zero velocity,
  // (28) gives X''_d = K_X2 e_X, Y''_d = K_Y2 e_Y, and (29)-(30) invert for the errors.
  double fx = 0.0, fy = 0.0;
  if (std::string(decoupler) == "modified") {
    // (11): hover thrust vector of [I^-1 tau; e_z^T F / m], then its lateral force.
    Eigen::Matrix4d d;
    for (int i = 0; i < 3; ++i) d.row(i) = tau.row(i) / v.inertia[i];
    d.row(3) = f.row(2) / v.mass;
    const Eigen::Vector4d w_star = d.fullPivLu().solve(Eigen::Vector4d(0, 0, 0, v.gravity));
    fx = (f * w_star)[0];
    fy = (f * w_star)[1];
  }
  const double e_x = (theta + fx / mg) * v.gravity / k.k2[0];
  const double e_y = -(phi - fy / mg) * v.gravity / k.k2[1];
  return Eigen::Vector2d(e_x, e_y);
}

TEST(Fig4, FullSimulationReachesThePrintedSteadyStateErrors) {
  for (const Fig4Point& p : kFig4) {
    Config c;
    c.gait.type = "fixed";
    c.gait.rho = p.rho;
    c.controller.decoupler = p.decoupler;
    c.reference.type = "setpoint";
    const RunSummary s = Simulate(c);
    ASSERT_EQ(s.status, RunStatus::kOk) << p.label << ": " << s.cause;
    EXPECT_NEAR(s.final_error[0], p.e_x, kPrintTolerance) << p.label;
    EXPECT_NEAR(s.final_error[1], p.e_y, kPrintTolerance) << p.label;
    // Settled: the altitude error is gone and the planar error no longer moves (sup over
    // the second half equals the final value to 1e-6 m).
    EXPECT_LT(std::abs(s.final_error[2]), 1e-6) << p.label;
    EXPECT_NEAR(s.sup_error, s.final_error.head<2>().norm(), 1e-6) << p.label;
  }
}

TEST(Fig4, AlgebraicSteadyStateGivesThePrintedValues) {
  for (const Fig4Point& p : kFig4) {
    const Eigen::Vector2d e = AlgebraicSteadyStateError(p.decoupler, p.rho);
    EXPECT_NEAR(e[0], p.e_x, kPrintTolerance) << p.label;
    EXPECT_NEAR(e[1], p.e_y, kPrintTolerance) << p.label;
  }
}

// The two independent computations agree far better than the print: the simulator's
// steady state is the algebraic one, to the residual transient after 100 s (~1e-6 m).
TEST(Fig4, SimulationAgreesWithTheAlgebraicSteadyState) {
  for (const Fig4Point& p : kFig4) {
    Config c;
    c.gait.rho = p.rho;
    c.controller.decoupler = p.decoupler;
    const RunSummary s = Simulate(c);
    const Eigen::Vector2d e = AlgebraicSteadyStateError(p.decoupler, p.rho);
    EXPECT_NEAR(s.final_error[0], e[0], 1e-5) << p.label;
    EXPECT_NEAR(s.final_error[1], e[1], 1e-5) << p.label;
  }
}

}  // namespace
}  // namespace tiltopt
