// Gait schedules (33)-(34) at and around every switch instant, and their breakpoints.
#include "tiltopt/core/gait.h"

#include <gtest/gtest.h>

namespace tiltopt {
namespace {

Gait<double> MakeGait(const char* type, double amplitude, double period) {
  GaitConfig c;
  c.type = type;
  c.amplitude = amplitude;
  c.period = period;
  return Gait<double>::FromConfig(c);
}

TEST(Gait, FixedGaitFromRhoAndFromExplicitAngles) {
  GaitConfig c;
  c.rho = 0.4;
  const Gait<double> g = Gait<double>::FromConfig(c);
  // (21)-(24) with the (31)-(32) erratum: (-rho, -rho, rho, rho).
  EXPECT_EQ(g.Tilt(3.7), Eigen::Vector4d(-0.4, -0.4, 0.4, 0.4));
  EXPECT_FALSE(g.TimeVarying());
  EXPECT_EQ(g.NextBreakpoint(1.0), std::numeric_limits<double>::infinity());
  c.angles = Eigen::Vector4d(0.1, 0.2, 0.3, 0.4);
  EXPECT_EQ(Gait<double>::FromConfig(c).Tilt(0.0), *c.angles);
}

TEST(Gait, InstantSwitchAtAndAroundEverySwitchInstant) {
  const double a = 0.65, period = 2.0, eps = 1e-9;
  const Gait<double> g = MakeGait("cat_trot_instant", a, period);
  for (int n = 0; n < 5; ++n) {
    const double t0 = n * period;
    // (33): [nT, nT + T/2] -> +A (closed at both ends), (nT + T/2, (n+1)T) -> -A.
    EXPECT_EQ(g.Rho(t0, t0), a) << n;
    EXPECT_EQ(g.Rho(t0 + eps, t0 + eps), a) << n;
    EXPECT_EQ(g.Rho(t0 + 0.5 * period - eps, t0 + 0.5 * period - eps), a) << n;
    EXPECT_EQ(g.Rho(t0 + 0.5 * period, t0 + 0.5 * period), a) << n;
    EXPECT_EQ(g.Rho(t0 + 0.5 * period + eps, t0 + 0.5 * period + eps), -a) << n;
    EXPECT_EQ(g.Rho(t0 + period - eps, t0 + period - eps), -a) << n;
    if (n > 0) {
      EXPECT_EQ(g.Rho(t0 - eps, t0 - eps), -a) << n;
    }
    // A step starting at a switch instant evaluates its first stage on the new piece.
    EXPECT_EQ(g.Rho(t0 + 0.5 * period, t0 + 0.5 * period + 0.0025), -a) << n;
    EXPECT_EQ(g.Rho(t0 + period, t0 + period + 0.0025), a) << n;
  }
  EXPECT_EQ(g.Tilt(0.5), Eigen::Vector4d(-a, -a, a, a));
  EXPECT_EQ(g.Tilt(1.5), Eigen::Vector4d(a, a, -a, -a));
}

TEST(Gait, ContinuousSwitchIsTheTriangleWaveOf34) {
  const double a = 0.5, period = 3.0;
  const Gait<double> g = MakeGait("cat_trot_continuous", a, period);
  for (int n = 0; n < 4; ++n) {
    const double t0 = n * period;
    // Values of (34) at quarter periods, and the linear pieces in between.
    EXPECT_NEAR(g.Rho(t0, t0), a, 1e-12);
    EXPECT_NEAR(g.Rho(t0 + 0.25 * period, t0 + 0.25 * period), 0.0, 1e-12);
    EXPECT_NEAR(g.Rho(t0 + 0.5 * period, t0 + 0.5 * period), -a, 1e-12);
    EXPECT_NEAR(g.Rho(t0 + 0.75 * period, t0 + 0.75 * period), 0.0, 1e-12);
    EXPECT_NEAR(g.Rho(t0 + 0.1 * period, t0 + 0.1 * period), a - 2 * a * 2 * 0.1, 1e-12);
    EXPECT_NEAR(g.Rho(t0 + 0.6 * period, t0 + 0.6 * period), -a + 2 * a * 2 * 0.1, 1e-12);
    // Continuous across both kinks, whichever piece evaluates it.
    for (double k : {0.5, 1.0}) {
      const double t = t0 + k * period;
      EXPECT_NEAR(g.Rho(t, t - 1e-3), g.Rho(t, t + 1e-3), 1e-12) << t;
    }
  }
}

TEST(Gait, BreakpointsAreTheMultiplesOfHalfAPeriod) {
  const Gait<double> g = MakeGait("cat_trot_instant", 0.65, 0.8);
  EXPECT_DOUBLE_EQ(g.NextBreakpoint(0.0), 0.4);
  EXPECT_DOUBLE_EQ(g.NextBreakpoint(0.1), 0.4);
  EXPECT_DOUBLE_EQ(g.NextBreakpoint(0.4), 0.8);          // strictly after t
  EXPECT_DOUBLE_EQ(g.NextBreakpoint(0.8 - 1e-15), 1.2);  // rounding below a multiple
  EXPECT_DOUBLE_EQ(g.NextBreakpoint(10.0), 10.4);
  const Gait<double> c = MakeGait("cat_trot_continuous", 0.65, 2.0);
  EXPECT_DOUBLE_EQ(c.NextBreakpoint(2.5), 3.0);
}

}  // namespace
}  // namespace tiltopt
