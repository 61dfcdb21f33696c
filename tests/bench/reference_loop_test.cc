// The hand-written loop of bench/ (the reference of every speed ratio) computes the same
// flight as the toolkit's closed loop: same equations, same step grid, different code (plain
// arrays, a 4x4 partial-pivot solve instead of the block formula of TiltTerms, no model or
// workspace). They differ only by rounding, which this contracting closed loop keeps small:
// measured about 2e-15 m after 10 s, so the bound of 1e-9 m leaves six orders of
// magnitude for other compilers and libms, while a gain 1 % off moves the end point by
// more than 1e-6 m (the control test at the end).
#include "reference_loop.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "tiltopt/core/simulation.h"

namespace tiltopt {
namespace {

struct Both {
  RunResult<double> toolkit;
  tiltopt_bench::HandLoopOutput hand;
};

Config LineFlight(const std::string& gait, const std::string& decoupler) {
  Config c;
  c.gait.type = gait;
  c.controller.decoupler = decoupler;
  c.reference.type = "line";
  c.sim.duration = 10.0;
  c.sim.settle_time = 5.0;  // a multiple of T/2, so the metrics' window starts on both grids
  return c;
}

Both RunBoth(const Config& c) {
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
  Both b;
  b.toolkit = RunClosedLoop(model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim),
                            [](double, const auto&) {});
  b.hand = tiltopt_bench::RunHandWrittenLoop(tiltopt_bench::HandLoopInputFromConfig(c));
  return b;
}

class ReferenceLoop : public ::testing::TestWithParam<std::tuple<const char*, const char*>> {};

TEST_P(ReferenceLoop, AgreesWithTheToolkitToOneNanometreOverTenSeconds) {
  const Config c = LineFlight(std::get<0>(GetParam()), std::get<1>(GetParam()));
  const Both b = RunBoth(c);
  ASSERT_EQ(b.toolkit.status, RunStatus::kOk) << b.toolkit.cause;
  EXPECT_EQ(b.hand.steps, b.toolkit.steps);
  EXPECT_EQ(b.hand.evaluations, b.toolkit.rhs_evaluations);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(b.hand.state[i], b.toolkit.final_state[StateIndex::kPosition + i], 1e-9) << i;
    EXPECT_NEAR(b.hand.final_error[i], b.toolkit.final_error[i], 1e-9) << i;
    // Velocities and body rates of 1 m/s or 1 rad/s scale: the same bound.
    EXPECT_NEAR(b.hand.state[3 + i], b.toolkit.final_state[StateIndex::kVelocity + i], 1e-9);
    EXPECT_NEAR(b.hand.state[10 + i], b.toolkit.final_state[StateIndex::kOmega + i], 1e-9);
  }
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(b.hand.state[6 + i], b.toolkit.final_state[StateIndex::kQuaternion + i], 1e-9);
    // Rotor speeds are ~360 rad/s: 1e-9 relative.
    EXPECT_NEAR(b.hand.state[13 + i], b.toolkit.final_state[StateIndex::kRotorSpeed + i], 4e-7);
  }
  EXPECT_NEAR(b.hand.sup_error, b.toolkit.sup_error, 1e-9);
  EXPECT_NEAR(b.hand.ise, b.toolkit.ise, 1e-9 * std::max(1.0, b.toolkit.ise));
  EXPECT_NEAR(b.hand.iae, b.toolkit.iae, 1e-9 * std::max(1.0, b.toolkit.iae));
  EXPECT_NEAR(b.hand.effort, b.toolkit.effort, 1e-9 * std::max(1.0, b.toolkit.effort));
  EXPECT_GT(b.toolkit.sup_error, 1e-3) << "a flight with nothing to track checks little";
}

INSTANTIATE_TEST_SUITE_P(EveryGait, ReferenceLoop,
                         ::testing::Combine(::testing::Values("fixed", "cat_trot_instant",
                                                              "cat_trot_continuous"),
                                            ::testing::Values("modified", "conventional")),
                         [](const auto& info) {
                           return std::string(std::get<0>(info.param)) + "_" +
                                  std::get<1>(info.param);
                         });

// The comparison sees a change of the flight: a gain 1 % off moves the end point by far
// more than the bound above.
TEST(ReferenceLoopControl, ADifferentGainIsSeen) {
  Config c = LineFlight("cat_trot_continuous", "modified");
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
  const RunResult<double> toolkit =
      RunClosedLoop(model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim),
                    [](double, const auto&) {});
  c.controller.position.k2[0] *= 1.01;
  const tiltopt_bench::HandLoopOutput hand =
      tiltopt_bench::RunHandWrittenLoop(tiltopt_bench::HandLoopInputFromConfig(c));
  EXPECT_GT(std::abs(hand.state[0] - toolkit.final_state[StateIndex::kPosition]), 1e-6);
}

TEST(ReferenceLoopControl, RefusesWhatItDoesNotModel) {
  Config c;
  c.plant.servo.time_constant = 0.02;
  EXPECT_THROW(tiltopt_bench::HandLoopInputFromConfig(c), std::invalid_argument);
  Config d;
  d.gait.angles = Eigen::Vector4d(0.1, 0.2, 0.3, 0.4);
  EXPECT_THROW(tiltopt_bench::HandLoopInputFromConfig(d), std::invalid_argument);
}

}  // namespace
}  // namespace tiltopt
