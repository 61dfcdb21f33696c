// Model: eqs. (1)-(5), the hover equilibrium, and the determinant behind condition (20).
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <random>

#include "tiltopt/core/closed_loop.h"
#include "tiltopt/core/conditions.h"
#include "tiltopt/core/config.h"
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
  EXPECT_NEAR(hover, 361.4, 0.1);  // NOTES: "the hover speed is about 361 rad/s"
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

// The controller's block solve of Delta U = v (cofactor formula, controller.h) against a
// pivoting LU of the assembled 4x4 Delta, at a tilted, rotated, spinning state.
TEST(Model, DecouplingSolveMatchesLuOfTheAssembledMatrix) {
  Config c;
  c.gait.angles = Eigen::Vector4d(0.3, -0.5, 0.2, 0.6);
  const ClosedLoop<double> loop = ClosedLoop<double>::FromConfig(c);
  InitialConfig init;
  init.attitude << 0.1, -0.2, 0.3;
  init.body_rates << 0.5, -0.3, 0.2;
  init.rotor_speed << -350, 370, -330, 390;
  init.position << 0.3, -0.2, 0.1;
  const ClosedLoopState<double> x = loop.InitialState(init);
  ClosedLoopState<double> xdot;
  ClosedLoopWorkspace<double> ws;
  loop.Derivative(0.0, 0.0, x, &xdot, &ws);
  // Assemble Delta and the drift Ma of (18) independently from F, tau and R.
  const Vehicle<double>& v = loop.vehicle();
  const TiltTrig<double> trig = TiltTrig<double>::Of(*c.gait.angles);
  const Mat34<double> f = ThrustMatrix(v, trig);
  const Mat34<double> tau = TorqueMatrix(v, trig);
  const Mat3<double> r = ws.plant.R_WB;
  Eigen::Matrix4d delta;
  Eigen::Vector4d w;
  for (int i = 0; i < 4; ++i) w[i] = init.rotor_speed[i] * std::abs(init.rotor_speed[i]);
  const Eigen::Vector4d two_abs = 2.0 * init.rotor_speed.cwiseAbs();
  for (int i = 0; i < 3; ++i) delta.row(i) = tau.row(i) / v.inertia[i];
  delta.row(3) = (r * f).row(2) / v.mass;
  delta = delta * two_abs.asDiagonal();
  const Eigen::Vector4d u = xdot.segment<4>(StateIndex::kRotorSpeed);
  // Delta U + [0 0 0 Ma] is the third derivative the controller demanded; recover the
  // demand from U and compare with Delta^-1 applied to it.
  const double ma = (r * Hat<double>(init.body_rates) * f * w)[2] / v.mass;
  Eigen::Vector4d demand = delta * u;
  demand[3] += ma;
  Eigen::Vector4d u_lu = delta.partialPivLu().solve(demand - Eigen::Vector4d(0, 0, 0, ma));
  EXPECT_LE((u - u_lu).norm(), 1e-9 * u.norm());
  EXPECT_NEAR(ws.control.determinant, delta.determinant(), 1e-10 * std::abs(delta.determinant()));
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
// of the last printed digit), with NOTES' correction of the 0.9716 group: the model gives
// s1s2c3c4 and s1c2c3s4 where the paper prints s1c2s3s4 and s1s2c3s4.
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
