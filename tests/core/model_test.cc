// Model: eqs. (1)-(5), the hover equilibrium, and the determinant behind condition (20).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <random>
#include <unsupported/Eigen/MatrixFunctions>

#include "tiltopt/core/closed_loop.h"
#include "tiltopt/core/conditions.h"
#include "tiltopt/core/config.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/core/vehicle.h"

namespace tiltopt {
namespace {

// The paper's parameters, typed in again here (section 2), so that a wrong default in
// config.h is caught.
constexpr double kMass = 0.429, kArm = 0.1785, kG = 9.8, kKf = 8.048e-6, kKm = 2.423e-7;
const Eigen::Vector3d kInertia(2.24e-3, 2.99e-3, 4.80e-3);

TEST(Model, DefaultsAreThePapersParameters) {
  const VehicleConfig v;
  EXPECT_EQ(v.mass, kMass);
  EXPECT_EQ(v.arm_length, kArm);
  EXPECT_EQ(v.gravity, kG);
  EXPECT_EQ(v.thrust_coefficient, kKf);
  EXPECT_EQ(v.drag_coefficient, kKm);
  EXPECT_EQ(v.inertia, kInertia);
}

// F(alpha) and tau(alpha) entry by entry against (3) and (5) evaluated by hand at one tilt
// vector with all four angles different (so a swapped index shows). Tolerance: 1e-15
// relative, a few roundings of the same products.
TEST(Model, ThrustAndTorqueMatricesMatchEquations3And5) {
  const Eigen::Vector4d alpha(0.3, -0.7, 0.45, -0.2);
  const Vehicle<double> v = Vehicle<double>::FromConfig(VehicleConfig{});
  const TiltTrig<double> trig = TiltTrig<double>::Of(alpha);
  const Mat34<double> f = ThrustMatrix(v, trig);
  const Mat34<double> tau = TorqueMatrix(v, trig);
  const double s1 = std::sin(0.3), s2 = std::sin(-0.7), s3 = std::sin(0.45), s4 = std::sin(-0.2);
  const double c1 = std::cos(0.3), c2 = std::cos(-0.7), c3 = std::cos(0.45), c4 = std::cos(-0.2);
  Mat34<double> f_hand;
  f_hand << 0, kKf * s2, 0, -kKf * s4, kKf * s1, 0, -kKf * s3, 0, -kKf * c1, kKf * c2, -kKf * c3,
      kKf * c4;
  const double l = kArm * kKf;
  Mat34<double> tau_hand;
  tau_hand << 0, l * c2 - kKm * s2, 0, -l * c4 + kKm * s4,  //
      l * c1 + kKm * s1, 0, -l * c3 - kKm * s3, 0,          //
      l * s1 - kKm * c1, -l * s2 - kKm * c2, l * s3 - kKm * c3, -l * s4 - kKm * c4;
  EXPECT_LE((f - f_hand).norm(), 1e-15 * f_hand.norm());
  EXPECT_LE((tau - tau_hand).norm(), 1e-15 * tau_hand.norm());
}

// With alpha = 0 and |varpi_i| = sqrt(m g / (4 K_f)) (signs as in (1)), level and at rest,
// every derivative of the closed loop vanishes: forces balance gravity, torques cancel
// (including the drag moments, since the rotors spin in opposite pairs), and the controller
// asks for no rotor acceleration. Tolerance: 1e-9 of the scale of each quantity (g for the
// acceleration, rotor speed / s for U), a few hundred roundings.
TEST(Model, UntiltedHoverIsAnEquilibriumAtTheAnalyticRotorSpeed) {
  Config c;
  c.gait.rho = 0.0;
  c.controller.decoupler = "modified";
  const ClosedLoop<double> loop = ClosedLoop<double>::FromConfig(c);
  const double hover = std::sqrt(kMass * kG / (4.0 * kKf));
  EXPECT_NEAR(loop.vehicle().HoverRotorSpeed(), hover, 1e-12 * hover);
  EXPECT_NEAR(hover, 361.4, 0.1);  // docs/conventions.md: "about 361 rad/s"
  InitialConfig init;
  init.rotor_speed << -hover, hover, -hover, hover;
  const ClosedLoopState<double> x = loop.InitialState(init);
  ClosedLoopState<double> xdot;
  ClosedLoopWorkspace<double> ws;
  loop.Derivative(0.0, 0.0, x, &xdot, &ws);
  EXPECT_LE(xdot.segment<3>(StateIndex::kVelocity).norm(), 1e-9 * kG);
  EXPECT_LE(xdot.segment<3>(StateIndex::kOmega).norm(), 1e-9);
  EXPECT_LE(xdot.segment<4>(StateIndex::kRotorSpeed).norm(), 1e-9 * hover);
  EXPECT_NEAR(ws.decoupling_margin, 1.0, 1e-12);  // the margin's normalization point
}

// The control law at a tilted, rotated, spinning, moving state, rebuilt here from the
// paper's equations without any of controller.h: (28) for the planar acceleration, the
// modified decoupler (9)-(11) with w* from the near-hover matrix, (26)-(27) for v, the drift
// Ma of (18), and U = Delta^-1 (v - [0 0 0 Ma]) by a pivoting LU of the assembled 4x4 Delta.
// The controller solves by its cofactor block formula; the two agree to roundoff (1e-9
// relative: Delta has a condition number of ~1e4 here).
TEST(Model, ControlLawMatchesTheEquationsAssembledByHand) {
  Config c;
  c.gait.angles = Eigen::Vector4d(0.3, -0.5, 0.2, 0.6);
  const ClosedLoop<double> loop = ClosedLoop<double>::FromConfig(c);
  InitialConfig init;
  init.attitude << 0.1, -0.2, 0.3;
  init.body_rates << 0.5, -0.3, 0.2;
  init.rotor_speed << -350, 370, -330, 390;
  init.position << 0.3, -0.2, 0.1;
  init.velocity << 0.2, -0.1, 0.05;
  const ClosedLoopState<double> x = loop.InitialState(init);
  ClosedLoopState<double> xdot;
  ClosedLoopWorkspace<double> ws;
  loop.Derivative(0.0, 0.0, x, &xdot, &ws);

  const double roll = init.attitude[0], pitch = init.attitude[1], yaw = init.attitude[2];
  const Mat3<double> r = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                             .toRotationMatrix();  // (2), Z-Y-X
  EXPECT_LE((ws.plant.R_WB - r).norm(), 1e-12);
  const Vehicle<double>& v = loop.vehicle();
  const TiltTrig<double> trig = TiltTrig<double>::Of(*c.gait.angles);
  const Mat34<double> f = ThrustMatrix(v, trig);  // checked against (3) above
  const Mat34<double> tau = TorqueMatrix(v, trig);
  Eigen::Vector4d w;
  for (int i = 0; i < 4; ++i) w[i] = init.rotor_speed[i] * std::abs(init.rotor_speed[i]);
  const Eigen::Vector3d omega = init.body_rates;
  const Eigen::Vector3d omega_dot = kInertia.cwiseInverse().cwiseProduct(tau * w);  // (4)
  const Eigen::Vector3d accel = r * f * w / kMass - Eigen::Vector3d(0, 0, kG);      // (1)

  // (28) towards the setpoint at the origin, then the modified decoupler with psi_r = 0:
  // phi_r = -a_Y / g + F_Y / (m g), theta_r = a_X / g - F_X / (m g), where (F_X, F_Y) are
  // the first two rows of F w* and w* solves [I_B^-1 tau; [0 0 1] F / m] w* = (0, 0, 0, g).
  const ControllerConfig& k = c.controller;
  const Eigen::Vector2d a_d = -k.position.k1.cwiseProduct(init.velocity.head<2>()) -
                              k.position.k2.cwiseProduct(init.position.head<2>());
  Eigen::Matrix4d hover;
  for (int i = 0; i < 3; ++i) hover.row(i) = tau.row(i) / kInertia[i];
  hover.row(3) = f.row(2) / kMass;
  const Eigen::Vector4d w_star = hover.partialPivLu().solve(Eigen::Vector4d(0, 0, 0, kG));
  const Eigen::Vector3d f_star = f * w_star;
  const double phi_r = -a_d[1] / kG + f_star[1] / (kMass * kG);
  const double theta_r = a_d[0] / kG - f_star[0] / (kMass * kG);
  EXPECT_NEAR(ws.control.attitude_reference[0], phi_r, 1e-12);
  EXPECT_NEAR(ws.control.attitude_reference[1], theta_r, 1e-12);

  // (26) with zero reference derivatives, (27) with Z_r = 0, and the drift of the exact
  // altitude row: Z''' = [0 0 1] R (omega^ F w + F 2 diag|varpi| U) / m = Ma + Delta_4 U.
  const Eigen::Vector3d angle_error(phi_r - roll, theta_r - pitch, 0.0 - yaw);
  Eigen::Vector4d demand;
  demand.head<3>() = -k.attitude.k1.cwiseProduct(omega_dot) - k.attitude.k2.cwiseProduct(omega) +
                     k.attitude.k3.cwiseProduct(angle_error);
  demand[3] = -k.altitude.k1 * accel[2] - k.altitude.k2 * init.velocity[2] -
              k.altitude.k3 * init.position[2];
  const double ma = (r * omega.cross(f * w))[2] / kMass;
  const Eigen::Vector4d two_abs = 2.0 * init.rotor_speed.cwiseAbs();
  Eigen::Matrix4d delta;
  for (int i = 0; i < 3; ++i) delta.row(i) = tau.row(i) / kInertia[i];
  delta.row(3) = (r * f).row(2) / kMass;
  delta = delta * two_abs.asDiagonal();
  const Eigen::Vector4d u_hand = delta.partialPivLu().solve(demand - Eigen::Vector4d(0, 0, 0, ma));
  const Eigen::Vector4d u = xdot.segment<4>(StateIndex::kRotorSpeed);
  EXPECT_LE((u - u_hand).norm(), 1e-9 * u_hand.norm())
      << u.transpose() << " vs " << u_hand.transpose();
  EXPECT_GT(std::abs(ma), 1e-2 * std::abs(demand[3]));  // the drift matters at this state
  EXPECT_NEAR(ws.control.determinant, delta.determinant(), 1e-10 * std::abs(delta.determinant()));
}

// The altitude row of (18) is exact (docs/conventions.md): with the drift Ma subtracted, the
// altitude error of a setpoint run obeys e''' + k1 e'' + k2 e' + k3 e = 0 exactly (fixed
// gait: alpha' = 0, so (17) drops nothing), whatever the attitude loop does, and on a flight
// with large body rates (the modified decoupler tilts the vehicle by ~0.4 rad in the first
// second, from initial body rates (0.5, -0.3, 0.2) rad/s) Ma is large. The closed form
// e(t) = [1 0 0] exp(A t) (e(0), e'(0), e''(0)), A the companion matrix, starts from
// e = e' = 0 and e'' = -Z''(0) = g - 4 K_f 300^2 cos(rho) / m (level, |varpi_i| = 300,
// alpha = (-rho, -rho, rho, rho)). The simulation's distance from it is the RK4 error alone:
// 1.4e-5, 7.8e-7 and 4.6e-8 m at h = 5, 2.5 and 1.25 ms (fourth order), so at h = 1.25 ms
// a tolerance of 1e-6 m has a factor 20 of room, and a wrong drift (sign flipped) is off by
// far more.
TEST(Model, AltitudeErrorFollowsItsLinearClosedLoopOnAFlightWithBodyRates) {
  Config c;  // fixed gait rho = 0.65, modified decoupler, setpoint at the origin
  c.initial.body_rates << 0.5, -0.3, 0.2;
  c.sim.duration = 5.0;
  c.sim.step = 1.25e-3;
  c.output.interval = 0.05;
  const double rho = c.gait.rho;
  const AltitudeGains& k = c.controller.altitude;
  Eigen::Matrix3d a;
  a << 0, 1, 0, 0, 0, 1, -k.k3, -k.k2, -k.k1;
  const Eigen::Vector3d e0(0.0, 0.0, kG - 4.0 * kKf * 300.0 * 300.0 * std::cos(rho) / kMass);
  double max_error = 0.0, max_attitude = 0.0;
  const RunSummary s = Simulate(c, [&](const TrajectorySample& row) {
    const Eigen::Matrix3d at = a * row.t;
    const double expected = (at.exp() * e0)[0];
    EXPECT_NEAR(row.error[2], expected, 1e-6) << "t = " << row.t;
    max_error = std::max(max_error, std::abs(expected));
    max_attitude = std::max(max_attitude, row.attitude.head<2>().cwiseAbs().maxCoeff());
  });
  ASSERT_EQ(s.status, RunStatus::kOk) << s.cause;
  EXPECT_GT(max_error, 0.1);     // a real altitude transient, not a flat line
  EXPECT_GT(max_attitude, 0.2);  // and a real attitude manoeuvre during it
}

// Condition (20): the normalized determinant against its 16-term expansion. Each column of
// D(alpha) = [I_B^-1 tau; [0 0 1] F / m] is c_i a_i + s_i b_i, so det D is the sum over the
// 16 choices of (c_i or s_i) per column of the product times det of the chosen a's and b's.
// The columns a_i, b_i are written here from (3) and (5), independently of vehicle.h.
struct Expansion {
  double coefficient[16];  // bit i of the index set: column i takes s_i (else c_i)
};

Expansion ExpandCondition20() {
  const double l = kArm * kKf;
  Eigen::Matrix4d a, b;  // cos parts and sin parts of the columns
  // rows: tau_x / I_x, tau_y / I_y, tau_z / I_z, F_z / m
  a.col(0) << 0, l / kInertia[1], -kKm / kInertia[2], -kKf / kMass;
  b.col(0) << 0, kKm / kInertia[1], l / kInertia[2], 0;
  a.col(1) << l / kInertia[0], 0, -kKm / kInertia[2], kKf / kMass;
  b.col(1) << -kKm / kInertia[0], 0, -l / kInertia[2], 0;
  a.col(2) << 0, -l / kInertia[1], -kKm / kInertia[2], -kKf / kMass;
  b.col(2) << 0, -kKm / kInertia[1], l / kInertia[2], 0;
  a.col(3) << -l / kInertia[0], 0, -kKm / kInertia[2], kKf / kMass;
  b.col(3) << kKm / kInertia[0], 0, -l / kInertia[2], 0;
  Expansion e;
  const double d0 = a.determinant();
  for (int mask = 0; mask < 16; ++mask) {
    Eigen::Matrix4d m;
    for (int i = 0; i < 4; ++i) m.col(i) = (mask >> i & 1) ? b.col(i) : a.col(i);
    e.coefficient[mask] = 4.0 * m.determinant() / d0;  // (20) is scaled to 4 c1c2c3c4
  }
  return e;
}

double EvaluateExpansion(const Expansion& e, const Eigen::Vector4d& alpha) {
  double sum = 0.0;
  for (int mask = 0; mask < 16; ++mask) {
    double p = e.coefficient[mask];
    for (int i = 0; i < 4; ++i) p *= (mask >> i & 1) ? std::sin(alpha[i]) : std::cos(alpha[i]);
    sum += p;
  }
  return sum;
}

int Mask(const char* term) {  // "s1c2c3s4" -> bits of the sines
  int mask = 0;
  for (int i = 0; i < 4; ++i) mask |= (term[2 * i] == 's' ? 1 : 0) << i;
  return mask;
}

TEST(Condition20, ModelDeterminantEqualsTheSixteenTermExpansion) {
  const Expansion e = ExpandCondition20();
  std::mt19937 rng(20);
  std::uniform_real_distribution<double> angle(-1.5, 1.5);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector4d alpha(angle(rng), angle(rng), angle(rng), angle(rng));
    // 1e-12 absolute on values of order 1-20: different summation orders only.
    EXPECT_NEAR(InvertibilityValue(VehicleConfig{}, alpha), EvaluateExpansion(e, alpha), 1e-12)
        << "alpha = " << alpha.transpose();
  }
}

// The expansion's coefficients against the printed (20), to the printed digits (half a unit
// of the last printed digit), with the correction of the 0.9716 group in docs/conventions.md: the
// model gives s1s2c3c4 and s1c2c3s4 where the paper prints s1c2s3s4 and s1s2c3s4.
TEST(Condition20, CoefficientsMatchThePrintedPolynomialUpToTheNotedMisprint) {
  const Expansion e = ExpandCondition20();
  struct Term {
    const char* product;
    double printed;
    double half_unit;
  };
  const Term terms[] = {
      {"c1c2c3c4", 4.000, 5e-4},  {"c1c2c3s4", 5.592, 5e-4},   {"c1c2s3c4", -5.592, 5e-4},
      {"c1s2c3c4", 5.592, 5e-4},  {"s1c2c3c4", -5.592, 5e-4},  {"c1c2s3s4", 0.9716, 5e-5},
      {"c1s2s3c4", 0.9716, 5e-5}, {"s1s2c3c4", 0.9716, 5e-5},  {"s1c2c3s4", 0.9716, 5e-5},
      {"c1s2c3s4", -2.000, 5e-4}, {"s1c2s3c4", -2.000, 5e-4},  {"c1s2s3s4", -0.1687, 5e-5},
      {"s1c2s3s4", 0.1687, 5e-5}, {"s1s2c3s4", -0.1687, 5e-5}, {"s1s2s3c4", 0.1687, 5e-5},
      {"s1s2s3s4", 0.0, 1e-12},
  };
  for (const Term& t : terms) {
    EXPECT_NEAR(e.coefficient[Mask(t.product)], t.printed, t.half_unit) << t.product;
  }
}

// Proposition 3, eq. (25): the cat-trot tilt (-rho, -rho, rho, rho) gives 4 cos^2(rho).
TEST(Condition20, CatTrotGivesFourCosSquaredRho) {
  for (double rho = -1.5; rho <= 1.5; rho += 0.05) {
    EXPECT_NEAR(InvertibilityValue(VehicleConfig{}, Eigen::Vector4d(-rho, -rho, rho, rho)),
                4.0 * std::cos(rho) * std::cos(rho), 1e-12)
        << "rho = " << rho;
  }
}

}  // namespace
}  // namespace tiltopt
