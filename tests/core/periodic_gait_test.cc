// The periodic gait (docs/gaits.md): the paper's two cat trots as special cases (whole
// simulations), breakpoints where the waveform has a jump, kink or curvature jump and
// nowhere else, tilt rates against closed forms and against differences of the schedule,
// condition (20) over the visited set, and strict validation.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "tiltopt/core/conditions.h"
#include "tiltopt/core/gait.h"
#include "tiltopt/core/simulate.h"

namespace tiltopt {
namespace {

constexpr double kPi = 3.141592653589793;

GaitConfig Periodic(const char* waveform, double amplitude, double period) {
  GaitConfig g;
  g.type = "periodic";
  g.waveform = waveform;
  g.amplitude = amplitude;
  g.period = period;
  return g;
}

// Every summary number of two runs agrees to `tol` (absolute; the quantities are O(1)-O(1e3)
// and the two runs differ only by rounding in the schedule, ~1e-16 relative per step).
void ExpectSameRun(const RunSummary& a, const RunSummary& b, double tol) {
  ASSERT_EQ(a.status, RunStatus::kOk) << a.cause;
  ASSERT_EQ(b.status, RunStatus::kOk) << b.cause;
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_NEAR(a.sup_error, b.sup_error, tol);
  EXPECT_NEAR(a.ise, b.ise, tol);
  EXPECT_NEAR(a.iae, b.iae, tol);
  EXPECT_NEAR(a.effort, b.effort, tol * std::max(1.0, std::abs(b.effort)));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a.final_error[i], b.final_error[i], tol);
  EXPECT_NEAR(a.min_decoupling_margin, b.min_decoupling_margin, tol);
  EXPECT_NEAR(a.max_rotor_speed, b.max_rotor_speed, tol * 1e3);
  EXPECT_EQ(a.max_tilt_rate, b.max_tilt_rate);
}

// The cat-trot pattern with the square and triangle waveforms is (33) and (34): whole
// simulations (line reference, both decouplers, two periods) agree to 1e-12.
TEST(PeriodicGait, CatTrotPatternIsThePapersTwoGaits) {
  const struct {
    const char* paper;
    const char* waveform;
  } cases[] = {{"cat_trot_instant", "square"}, {"cat_trot_continuous", "triangle"}};
  for (const auto& c : cases) {
    for (double period : {2.0, 1.5}) {
      for (const char* decoupler : {"modified", "conventional"}) {
        Config paper;
        paper.reference.type = "line";
        paper.controller.decoupler = decoupler;
        paper.gait.type = c.paper;
        paper.gait.period = period;
        Config general = paper;
        general.gait = Periodic(c.waveform, paper.gait.amplitude, period);
        general.gait.pattern = "cat_trot";
        ASSERT_TRUE(IsValid(general));
        SCOPED_TRACE(std::string(c.waveform) + " T=" + std::to_string(period) + " " + decoupler);
        ExpectSameRun(Simulate(general), Simulate(paper), 1e-12);
      }
    }
  }
}

// The schedule itself: explicit amplitudes/phases equal to the pattern's give the same
// angles, and a quarter-period phase moves rotor 2 by T/4.
TEST(PeriodicGait, PatternsAndPhases) {
  GaitConfig g = Periodic("triangle", 0.5, 2.0);
  const Gait<double> preset = Gait<double>::FromConfig(g);
  EXPECT_LT((preset.Tilt(0.3) - Eigen::Vector4d(-0.2, -0.2, 0.2, 0.2)).norm(), 1e-15);
  g.pattern = "pair_13_24";
  EXPECT_EQ(Gait<double>::FromConfig(g).Tilt(0.0), Eigen::Vector4d(-0.5, 0.5, -0.5, 0.5));
  g.pattern = "wave";
  const Gait<double> wave = Gait<double>::FromConfig(g);
  for (double t : {0.1, 0.7, 1.3}) {
    for (int i = 1; i < 4; ++i) {
      // alpha_i(t) = alpha_1(t + i T / 4).
      EXPECT_NEAR(wave.Tilt(t)[i], wave.Tilt(t + 0.5 * i)[0], 1e-12) << t << " " << i;
    }
  }
  g.bias << 0.1, 0.0, -0.1, 0.0;
  g.amplitudes = Eigen::Vector4d(1.0, 0.5, 0.0, -1.0);
  g.phases = Eigen::Vector4d(0.0, 0.0, 0.0, 0.5);
  const Gait<double> custom = Gait<double>::FromConfig(g);
  EXPECT_NEAR(custom.Tilt(0.0)[0], 0.1 + 0.5, 1e-15);
  EXPECT_NEAR(custom.Tilt(0.0)[1], 0.25, 1e-15);
  EXPECT_NEAR(custom.Tilt(0.0)[2], -0.1, 1e-15);
  EXPECT_NEAR(custom.Tilt(0.0)[3], 0.5, 1e-15);  // -1 * w(1/2) = +1
}

// The waveform shapes at their defining points, and smooth_square's C^1 ramps.
TEST(PeriodicGait, WaveformShapes) {
  const Harmonics<double> h = Harmonics<double>::Unit(0);
  auto w = [&](WaveformType type, double s, double x) {
    return WaveformValue<double>(type, s, h, x, x);
  };
  EXPECT_EQ(w(WaveformType::kSquare, 0, 0.5), 1.0);
  EXPECT_EQ(w(WaveformType::kSquare, 0, 0.5 + 1e-12), -1.0);
  EXPECT_NEAR(w(WaveformType::kTriangle, 0, 0.25), 0.0, 1e-15);
  EXPECT_NEAR(w(WaveformType::kSine, 0, 0.125), std::sqrt(0.5), 1e-15);
  // fourier with a1 = 1 is the sine waveform.
  EXPECT_NEAR(w(WaveformType::kFourier, 0, 0.3), w(WaveformType::kSine, 0, 0.3), 1e-15);
  for (double s : {0.05, 0.3, 1.0}) {
    // Plateau, ramp through zero at its middle, the square wave's value at the ramp ends.
    EXPECT_EQ(w(WaveformType::kSmoothSquare, s, 0.5 - 0.5 * s - 1e-9), 1.0) << s;
    EXPECT_NEAR(w(WaveformType::kSmoothSquare, s, 0.5 - 0.25 * s), 0.0, 1e-12) << s;
    EXPECT_NEAR(w(WaveformType::kSmoothSquare, s, 1.0 - 0.25 * s), 0.0, 1e-12) << s;
    // C^1 at every ramp end: value and slope from both sides agree, to what the probes' offset
    // eps gives with w'' = 24 / s^2 on the ramp: 12 eps^2 / s^2 and 24 eps / s^2.
    const double eps = 1e-7;
    for (double b : {0.5 - 0.5 * s, 0.5, 1.0 - 0.5 * s, 1.0}) {
      const double left = w(WaveformType::kSmoothSquare, s, b - eps);
      const double right = w(WaveformType::kSmoothSquare, s, b + eps);
      EXPECT_NEAR(left, right, 1e-8) << s << " " << b;
      EXPECT_NEAR(WaveformSlope<double>(WaveformType::kSmoothSquare, s, h, b - eps, b - eps),
                  WaveformSlope<double>(WaveformType::kSmoothSquare, s, h, b + eps, b + eps),
                  1e-4 / (s * s))
          << s << " " << b;
    }
  }
  // s = 1 crosses zero where the triangle does and has its extremes.
  EXPECT_NEAR(w(WaveformType::kSmoothSquare, 1.0, 0.25), 0.0, 1e-15);
  EXPECT_NEAR(w(WaveformType::kSmoothSquare, 1.0, 0.0), 1.0, 1e-15);
}

// Breakpoints: rotor i's waveform breakpoints b at t = (k + b - phase_i) T, listed here from
// the definition and compared with the sequence NextBreakpoint walks.
TEST(PeriodicGait, BreakpointsAtEveryKinkOrJumpAndNowhereElse) {
  const double period = 2.0, s = 0.4;
  GaitConfig c = Periodic("smooth_square", 0.5, period);
  c.switch_fraction = s;
  c.phases = Eigen::Vector4d(0.0, 0.1, 0.25, 0.1);
  const Gait<double> g = Gait<double>::FromConfig(c);
  std::vector<double> expected;
  for (int i = 0; i < 4; ++i) {
    for (double b : {0.0, 0.5 - s / 2, 0.5, 1.0 - s / 2}) {
      for (int k = -1; k < 8; ++k) {
        const double t = (k + b - (*c.phases)[i]) * period;
        if (t > 1e-9 && t < 10.0) expected.push_back(t);
      }
    }
  }
  std::sort(expected.begin(), expected.end());
  expected.erase(std::unique(expected.begin(), expected.end(),
                             [](double a, double b) { return std::abs(a - b) < 1e-9; }),
                 expected.end());
  std::vector<double> walked;
  for (double t = g.NextBreakpoint(0.0); t < 10.0; t = g.NextBreakpoint(t)) walked.push_back(t);
  ASSERT_EQ(walked.size(), expected.size());
  for (size_t i = 0; i < walked.size(); ++i) EXPECT_NEAR(walked[i], expected[i], 1e-12) << i;

  // Square and triangle: T/2 apart; a phase of 0.3 shifts them by -0.3 T.
  GaitConfig sq = Periodic("square", 0.5, period);
  sq.phases = Eigen::Vector4d::Constant(0.3);
  EXPECT_NEAR(Gait<double>::FromConfig(sq).NextBreakpoint(0.0), 0.4, 1e-12);  // (0.5-0.3) T
  EXPECT_NEAR(Gait<double>::FromConfig(sq).NextBreakpoint(0.4), 1.4, 1e-12);
  // Smooth waveforms: none.
  for (const char* smooth : {"sine", "fourier"}) {
    EXPECT_EQ(Gait<double>::FromConfig(Periodic(smooth, 0.5, period)).NextBreakpoint(0.3),
              std::numeric_limits<double>::infinity())
        << smooth;
  }
  // A rotor that does not move adds none.
  GaitConfig still = Periodic("square", 0.5, period);
  still.amplitudes = Eigen::Vector4d(1.0, 0.0, 0.0, 0.0);
  still.phases = Eigen::Vector4d(0.0, 0.1, 0.2, 0.3);
  EXPECT_NEAR(Gait<double>::FromConfig(still).NextBreakpoint(0.0), 1.0, 1e-12);
}

// sup |alpha'| against the closed forms 2 pi A / T (sine), 6 A / (s T) (smooth_square),
// 4 A / T (triangle), and against the largest difference quotient of the sampled schedule
// (an independent estimate: 1e-5 of spacing, relative error ~1e-4 from curvature).
TEST(PeriodicGait, TiltRateMatchesClosedFormsAndTheSchedule) {
  const double a = 0.6, period = 1.7;
  struct Case {
    const char* waveform;
    double s;
    double closed_form;
  };
  const Case cases[] = {{"sine", 0.5, 2 * kPi * a / period},
                        {"triangle", 0.5, 4 * a / period},
                        {"smooth_square", 0.3, 6 * a / (0.3 * period)},
                        {"smooth_square", 1.0, 6 * a / period}};
  for (const Case& k : cases) {
    GaitConfig c = Periodic(k.waveform, a, period);
    c.switch_fraction = k.s;
    const Gait<double> g = Gait<double>::FromConfig(c);
    EXPECT_NEAR(g.MaxTiltRate(), k.closed_form, 1e-12 * k.closed_form) << k.waveform << k.s;
    double sampled = 0.0;
    const double dt = 1e-5;
    for (double t = 0.0; t < period; t += dt) {
      sampled = std::max(sampled, (g.Tilt(t + dt) - g.Tilt(t)).cwiseAbs().maxCoeff() / dt);
    }
    EXPECT_NEAR(sampled, k.closed_form, 1e-4 * k.closed_form) << k.waveform << k.s;
    // What `tiltopt check` reports and what a run reports for an ideal servo.
    Config config;
    config.gait = c;
    EXPECT_NEAR(CheckConditions(config).max_tilt_rate, k.closed_form, 1e-12 * k.closed_form);
    config.sim.duration = 0.05;
    config.sim.settle_time = 0.0;
    EXPECT_NEAR(Simulate(config).max_tilt_rate, k.closed_form, 1e-12 * k.closed_form);
  }
  // fourier: a1 = 1, b2 = 0.3: w' = -2 pi sin(2 pi x) + 1.2 pi cos(4 pi x), whose maximum
  // is located here by brute force on a fine grid.
  GaitConfig f = Periodic("fourier", 0.4, 1.0);
  f.harmonics << 1.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0;
  double brute = 0.0;
  for (int i = 0; i < 1000000; ++i) {
    const double x = i * 1e-6;
    brute = std::max(
        brute, std::abs(-2 * kPi * std::sin(2 * kPi * x) + 1.2 * kPi * std::cos(4 * kPi * x)));
  }
  EXPECT_NEAR(Gait<double>::FromConfig(f).MaxTiltRate(), 0.4 * brute, 1e-9);
  EXPECT_EQ(Gait<double>::FromConfig(Periodic("square", 0.4, 1.0)).MaxTiltRate(),
            std::numeric_limits<double>::infinity());
}

// Condition (20) over the visited set: the cat-trot pattern gives the cat trot's 4 cos^2(A)
// (the square wave's jump included, swept by a real servo); a phase-shifted pattern is
// compared with a brute-force minimum over its sampled schedule.
TEST(PeriodicGait, InvertibilityOverTheVisitedTilts) {
  for (const char* waveform : {"square", "triangle", "smooth_square"}) {
    Config c;
    c.gait = Periodic(waveform, 0.65, 2.0);
    const InvertibilityReport inv = CheckConditions(c).invertibility;
    EXPECT_NEAR(inv.min_abs_value, 4 * std::pow(std::cos(0.65), 2), 1e-9) << waveform;
    EXPECT_TRUE(inv.holds);
  }
  Config c;
  c.gait = Periodic("sine", 0.8, 2.0);
  c.gait.pattern = "wave";
  const Gait<double> g = Gait<double>::FromConfig(c.gait);
  double brute = std::numeric_limits<double>::infinity();
  for (int i = 0; i <= 20000; ++i) {
    brute = std::min(brute, std::abs(InvertibilityValue(c.vehicle, g.Tilt(2.0 * i / 20000))));
  }
  const InvertibilityReport inv = CheckConditions(c).invertibility;
  EXPECT_NEAR(inv.min_abs_value, brute, 1e-4 * brute);  // 2001 vs 20001 samples
}

// A square wave's jump is swept by a real servo, so (20) is judged on the straight segment
// between its two sides too. Pattern in_phase with A = 0.5 rad and bias (-0.4, -0.6, 0.4, 0)
// (found by a scan of such gaits): both plateaus have |(20)| >= 0.325 and the same sign, but
// on the segment between them (20) passes through zero; its minimum |(20)| over 1001 points
// of the segment is computed here (below 0.001). `check` must fail this gait, and report a
// minimum near the segment's (it samples the segment at 1/250 of its length; 0.02 allows
// for that, far below the plateaus' 0.325); judged on the plateaus alone it would pass.
TEST(PeriodicGait, InvertibilityAcrossAJumpIsJudgedOnTheSweptSegment) {
  Config c;
  c.gait = Periodic("square", 0.5, 2.0);
  c.gait.pattern = "in_phase";
  c.gait.bias << -0.4, -0.6, 0.4, 0.0;
  const Eigen::Vector4d high = c.gait.bias + Eigen::Vector4d::Constant(0.5);
  const Eigen::Vector4d low = c.gait.bias - Eigen::Vector4d::Constant(0.5);
  const double value_high = InvertibilityValue(c.vehicle, high);
  const double value_low = InvertibilityValue(c.vehicle, low);
  ASSERT_GT(std::min(std::abs(value_high), std::abs(value_low)), 0.3);
  ASSERT_GT(value_high * value_low, 0.0);  // the plateaus agree in sign
  double segment = std::numeric_limits<double>::infinity();
  for (int k = 0; k <= 1000; ++k) {
    const Eigen::Vector4d alpha = low + (high - low) * (k / 1000.0);
    segment = std::min(segment, std::abs(InvertibilityValue(c.vehicle, alpha)));
  }
  ASSERT_LT(segment, 0.001);
  const InvertibilityReport inv = CheckConditions(c).invertibility;
  EXPECT_NEAR(inv.min_abs_value, segment, 0.02);
  EXPECT_FALSE(inv.holds);
}

TEST(PeriodicGait, ValidationCoversTheWholeWaveform) {
  Config c;
  c.gait = Periodic("fourier", 1.2, 2.0);
  EXPECT_TRUE(IsValid(c));    // max |w| = 1: reaches 1.2 rad
  c.gait.harmonics[4] = 0.5;  // a3 = 0.5: max |w| = 1.5 at x = 0
  const std::vector<ConfigIssue> issues = Validate(c);
  ASSERT_EQ(issues.size(), 4u);
  EXPECT_EQ(issues[0].key, "gait.amplitude");
  EXPECT_NE(issues[0].message.find("1.8"), std::string::npos) << issues[0].message;
  c.gait = Periodic("sine", 0.5, 2.0);
  c.gait.bias << 1.2, 0, 0, 0;  // 1.2 + 0.5 > pi/2
  ASSERT_EQ(Validate(c).size(), 1u);
  EXPECT_EQ(Validate(c)[0].key, "gait.amplitude");
  c.gait.bias << 1.6, 0, 0, 0;
  EXPECT_EQ(Validate(c)[0].key, "gait.bias");
  c.gait = Periodic("smooth_square", 0.5, 2.0);
  for (double bad : {0.0, -0.1, 1.01}) {
    c.gait.switch_fraction = bad;
    ASSERT_EQ(Validate(c).size(), 1u) << bad;
    EXPECT_EQ(Validate(c)[0].key, "gait.switch_fraction");
  }
  c.gait.switch_fraction = 1.0;
  EXPECT_TRUE(IsValid(c));
  c.gait.phases = Eigen::Vector4d(0, 0, NAN, 0);
  EXPECT_FALSE(IsValid(c));
}

// A run must be bounded before it starts: every breakpoint ends a step, so the validator
// counts a periodic gait's breakpoints per period (not the cat trots' two half periods).
// Square wave, phases (0, 0.1, 0.2, 0.3): the jumps of rotor i sit at (k + {0, 1/2} -
// phase_i) T, i.e. at 0, 0.5, 0.9, 0.4, 0.8, 0.3, 0.7, 0.2 of each period, 8 distinct (the
// cat-trot pattern's phases 0 give 2). With T = 0.01 s over 10 s, 8000 breakpoints exceed
// sim.max_steps = 5000 (the 5000 RK4 steps of 2 ms alone fit), 2000 do not; and the run,
// allowed more steps, does take at least 8000 (each breakpoint ends one).
TEST(PeriodicGait, BoundedWorkCountsEveryBreakpoint) {
  Config c;
  c.gait = Periodic("square", 0.05, 0.01);
  c.sim.duration = 10.0;
  c.sim.settle_time = 0.0;
  c.sim.step = 0.002;
  c.sim.max_steps = 5000;
  c.output.trajectory = false;
  c.output.plot = false;
  std::string why;
  EXPECT_TRUE(IsValid(c, &why)) << why;  // cat-trot pattern: 2 per period
  c.gait.phases = Eigen::Vector4d(0.0, 0.1, 0.2, 0.3);
  const std::vector<ConfigIssue> issues = Validate(c);
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_EQ(issues[0].key, "gait.period");
  EXPECT_NE(issues[0].message.find("needs 8000 gait breakpoints"), std::string::npos)
      << issues[0].message;
  c.sim.max_steps = 1000000;
  const RunSummary run = Simulate(c);
  ASSERT_EQ(run.status, RunStatus::kOk) << run.cause;
  EXPECT_GE(run.steps, 8000);
}

}  // namespace
}  // namespace tiltopt
