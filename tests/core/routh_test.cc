// Routh-Hurwitz (35)-(40) on polynomials whose roots are known, the paper's printed gains,
// and boundary cases.
#include <gtest/gtest.h>

#include <algorithm>
#include <complex>
#include <random>

#include "tiltopt/core/conditions.h"

namespace tiltopt {
namespace {

bool AllInLeftHalfPlane(const std::vector<std::complex<double>>& poles) {
  return std::all_of(poles.begin(), poles.end(),
                     [](const std::complex<double>& p) { return p.real() < 0.0; });
}

// Expanded from its roots in the test: (s - r1)(s - r2)(s - r3).
Eigen::Vector3d CubicFromRoots(std::complex<double> r1, std::complex<double> r2,
                               std::complex<double> r3) {
  const std::complex<double> k1 = -(r1 + r2 + r3);
  const std::complex<double> k2 = r1 * r2 + r1 * r3 + r2 * r3;
  const std::complex<double> k3 = -(r1 * r2 * r3);
  return Eigen::Vector3d(k1.real(), k2.real(), k3.real());
}

void ExpectPoles(const AxisStability& a, std::vector<std::complex<double>> expected, double tol) {
  ASSERT_EQ(a.poles.size(), expected.size());
  for (const auto& e : expected) {
    const bool found = std::any_of(a.poles.begin(), a.poles.end(),
                                   [&](const auto& p) { return std::abs(p - e) < tol; });
    EXPECT_TRUE(found) << "pole " << e << " missing on axis " << a.axis;
  }
}

TEST(Routh, StableCubicWithKnownRealRoots) {
  const Eigen::Vector3d k = CubicFromRoots(-1.0, -2.0, -3.0);  // s^3 + 6 s^2 + 11 s + 6
  const AxisStability a = ThirdOrderStability("roll", k[0], k[1], k[2]);
  EXPECT_TRUE(a.holds);
  ASSERT_EQ(a.inequalities.size(), 4u);
  EXPECT_DOUBLE_EQ(a.inequalities[3].value, 6.0 * 11.0 - 6.0);  // the margin of (38)
  ExpectPoles(a, {-1.0, -2.0, -3.0}, 1e-9);  // companion eigenvalues, well separated
}

TEST(Routh, TriplePoleDefaultGains) {
  // The default attitude gains are (s + 20)^3; a triple root is ill-conditioned, so the
  // eigenvalues scatter by ~cbrt(eps) * 20 ~ 1e-4.
  const AxisStability a = ThirdOrderStability("roll", 60, 1200, 8000);
  EXPECT_TRUE(a.holds);
  ExpectPoles(a, {-20.0, -20.0, -20.0}, 1e-3);
}

TEST(Routh, UnstableRealRootFailsCondition37) {
  const Eigen::Vector3d k = CubicFromRoots(1.0, -2.0, -3.0);  // k3 = -6
  const AxisStability a = ThirdOrderStability("pitch", k[0], k[1], k[2]);
  EXPECT_FALSE(a.holds);
  EXPECT_FALSE(a.inequalities[2].holds);  // (37)
  EXPECT_FALSE(AllInLeftHalfPlane(a.poles));
}

TEST(Routh, PositiveCoefficientsButUnstableComplexPairFailsCondition38) {
  // Roots -3 and 0.5 +- 2i: every coefficient is positive, only (38) catches it.
  const Eigen::Vector3d k =
      CubicFromRoots(-3.0, std::complex<double>(0.5, 2.0), std::complex<double>(0.5, -2.0));
  ASSERT_GT(k.minCoeff(), 0.0);
  const AxisStability a = ThirdOrderStability("yaw", k[0], k[1], k[2]);
  EXPECT_TRUE(a.inequalities[0].holds && a.inequalities[1].holds && a.inequalities[2].holds);
  EXPECT_FALSE(a.inequalities[3].holds);
  EXPECT_FALSE(a.holds);
  ExpectPoles(a, {-3.0, {0.5, 2.0}, {0.5, -2.0}}, 1e-9);
}

TEST(Routh, BoundaryPolesOnTheImaginaryAxisFail) {
  // (s + 1)(s^2 + 1): k1 k2 - k3 = 0 exactly; (38) is strict, so it fails.
  const AxisStability a = ThirdOrderStability("yaw", 1.0, 1.0, 1.0);
  EXPECT_EQ(a.inequalities[3].value, 0.0);
  EXPECT_FALSE(a.holds);
  ExpectPoles(a, {-1.0, {0.0, 1.0}, {0.0, -1.0}}, 1e-9);
  // A zero gain is a boundary of (35)-(37) too.
  EXPECT_FALSE(ThirdOrderStability("x", 0.0, 1.0, 0.0).holds);
  EXPECT_FALSE(SecondOrderStability("x", 1.0, 0.0).holds);
}

TEST(Routh, PrintedPaperAttitudeGainsFail) {
  // Section 3.4: K_P1 = diag(1,1,1), K_P2 = diag(10,10,1), K_P3 = diag(50,50,1).
  Config c;
  c.controller.attitude.k1 << 1, 1, 1;
  c.controller.attitude.k2 << 10, 10, 1;
  c.controller.attitude.k3 << 50, 50, 1;
  const CheckReport r = CheckConditions(c);
  EXPECT_FALSE(r.all_hold);
  ASSERT_EQ(r.axes.size(), 6u);
  EXPECT_EQ(r.axes[0].axis, "roll");
  EXPECT_FALSE(r.axes[0].holds);
  EXPECT_DOUBLE_EQ(r.axes[0].inequalities[3].value, 1.0 * 10.0 - 50.0);
  EXPECT_FALSE(r.axes[1].holds);                    // pitch, same gains
  EXPECT_FALSE(r.axes[2].holds);                    // yaw on the boundary 1*1 - 1
  EXPECT_TRUE(r.axes[3].holds);                     // altitude (10, 5, 10)
  EXPECT_TRUE(r.axes[4].holds && r.axes[5].holds);  // position (1, 1)
  EXPECT_FALSE(AllInLeftHalfPlane(r.axes[0].poles));
}

TEST(Routh, SecondOrderPositionLoop) {
  const AxisStability a = SecondOrderStability("x", 1.0, 1.0);  // s^2 + s + 1
  EXPECT_TRUE(a.holds);
  ExpectPoles(a, {{-0.5, std::sqrt(3.0) / 2}, {-0.5, -std::sqrt(3.0) / 2}}, 1e-12);
  EXPECT_FALSE(SecondOrderStability("y", -1.0, 1.0).holds);
}

// The Routh verdict agrees with the pole locations on random gains (an independent
// criterion), away from the boundary where rounding could decide either way.
TEST(Routh, VerdictAgreesWithPoleLocationsOnRandomGains) {
  std::mt19937 rng(35);
  std::uniform_real_distribution<double> gain(-5.0, 50.0);
  int stable = 0, unstable = 0;
  for (int i = 0; i < 2000; ++i) {
    const double k1 = gain(rng), k2 = gain(rng), k3 = gain(rng);
    const AxisStability a = ThirdOrderStability("roll", k1, k2, k3);
    double max_real = -1e300;
    for (const auto& p : a.poles) max_real = std::max(max_real, p.real());
    if (std::abs(max_real) < 1e-6) continue;
    EXPECT_EQ(a.holds, max_real < 0.0) << k1 << " " << k2 << " " << k3;
    (a.holds ? stable : unstable)++;
  }
  EXPECT_GT(stable, 100);  // both verdicts were exercised
  EXPECT_GT(unstable, 100);
}

TEST(Condition20Check, RangeOfTheCatTrotGaitAndFixedGait) {
  Config c;
  c.gait.type = "cat_trot_continuous";
  c.gait.amplitude = 0.65;
  const CheckReport r = CheckConditions(c, 101);
  // 4 cos^2 is smallest at the ends of the range, |rho| = 0.65.
  EXPECT_NEAR(r.invertibility.min_abs_value, 4.0 * std::pow(std::cos(0.65), 2), 1e-12);
  EXPECT_NEAR(std::abs(r.invertibility.rho_at_min), 0.65, 1e-12);
  EXPECT_FALSE(r.invertibility.sign_change);
  EXPECT_TRUE(r.invertibility.holds);
  EXPECT_TRUE(r.all_hold);  // default gains are stable
  // The margin is the run's normalized one, min |value| / 4 = cos^2(0.65) = 0.633: a
  // sim.min_decoupling_margin above it makes (20) fail, one below lets it hold.
  EXPECT_NEAR(r.invertibility.min_normalized, std::pow(std::cos(0.65), 2), 1e-12);
  c.sim.min_decoupling_margin = 0.64;
  EXPECT_FALSE(CheckConditions(c, 101).invertibility.holds);
  c.sim.min_decoupling_margin = 0.63;
  EXPECT_TRUE(CheckConditions(c, 101).invertibility.holds);
  c.sim.min_decoupling_margin = 1e-3;
  // A fixed gait visits one tilt vector: one sample, the value there.
  c.gait.type = "fixed";
  c.gait.angles = Eigen::Vector4d(1.2, -1.2, 1.2, -1.2);
  const double v = InvertibilityValue(c.vehicle, *c.gait.angles);
  const CheckReport f = CheckConditions(c);
  EXPECT_EQ(f.invertibility.samples, 1);
  EXPECT_DOUBLE_EQ(f.invertibility.value_at_min, v);
}

}  // namespace
}  // namespace tiltopt
