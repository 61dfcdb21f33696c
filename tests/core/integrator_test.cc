// Integrator order of convergence, breakpoint alignment, the adaptive integrator, and the
// accuracy of the default settings.
#include <gtest/gtest.h>

#include <cmath>

#include "tiltopt/core/simulation.h"

namespace tiltopt {
namespace {

// Final position of a run, with the given integrator settings.
Eigen::Vector3d FinalPosition(const Config& c, double step, bool align = true) {
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
  RunOptions o = RunOptions::FromConfig(c.sim);
  o.step = step;
  o.align_breakpoints = align;
  const RunResult<double> r =
      RunClosedLoop(model, model.InitialState(c.initial), o, [](double, const auto&) {});
  EXPECT_EQ(r.status, RunStatus::kOk) << r.cause;
  return r.final_state.segment<3>(StateIndex::kPosition);
}

// Observed order from errors at h, h/2, h/4 against a reference at h/64:
// log2(e(h) / e(h/2)), averaged over the two halvings.
double ObservedOrder(const Config& c, double h, bool align) {
  const Eigen::Vector3d ref = FinalPosition(c, h / 64.0, true);
  const double e1 = (FinalPosition(c, h, align) - ref).norm();
  const double e2 = (FinalPosition(c, h / 2.0, align) - ref).norm();
  const double e3 = (FinalPosition(c, h / 4.0, align) - ref).norm();
  EXPECT_GT(e3, 1e-13) << "errors at roundoff level: the order would be meaningless";
  return 0.5 * (std::log2(e1 / e2) + std::log2(e2 / e3));
}

Config ShortRun(const char* gait, const char* reference) {
  Config c;
  c.gait.type = gait;
  c.gait.period = 0.6366;  // T/2 = 0.3183 s is no multiple of the steps tried below
  c.reference.type = reference;
  c.sim.duration = 2.0;
  c.sim.settle_time = 0.0;
  return c;
}

// RK4 is fourth order; a measured order within 0.4 of 4 allows for the pre-asymptotic
// regime at the largest step (the fastest closed-loop pole is -20, h = 0.02 gives h*20 = 0.4).
TEST(Integrator, Rk4IsFourthOrderOnASmoothRun) {
  const double order = ObservedOrder(ShortRun("fixed", "line"), 0.02, true);
  EXPECT_NEAR(order, 4.0, 0.4);
}

TEST(Integrator, Rk4KeepsFourthOrderAcrossInstantSwitchesWhenStepsEndAtThem) {
  const double order = ObservedOrder(ShortRun("cat_trot_instant", "line"), 0.02, true);
  EXPECT_NEAR(order, 4.0, 0.4);
}

// The negative control: steps that straddle a switch drop to first order (docs/conventions.md),
// which is why the run loop ends steps at the switch instants.
TEST(Integrator, StepsStraddlingSwitchesDropToFirstOrder) {
  const double order = ObservedOrder(ShortRun("cat_trot_instant", "line"), 0.02, false);
  EXPECT_LT(order, 2.0);
}

TEST(Integrator, Rk4IsFourthOrderOnTheContinuousGait) {
  const double order = ObservedOrder(ShortRun("cat_trot_continuous", "line"), 0.02, true);
  EXPECT_NEAR(order, 4.0, 0.4);
}

// Dormand-Prince 5(4) with error control: the error against a fine RK4 reference shrinks
// with the tolerance and stays within a small multiple of it (the tolerance bounds the
// local error; the global error of this contracting closed loop is of the same order).
TEST(Integrator, Dopri5ErrorFollowsItsTolerance) {
  Config c = ShortRun("cat_trot_instant", "line");
  const Eigen::Vector3d ref = FinalPosition(c, 0.02 / 64.0, true);
  double previous = 1.0;
  for (double tol : {1e-5, 1e-7, 1e-9}) {
    c.sim.integrator = "dopri5";
    c.sim.rtol = tol;
    c.sim.atol = tol;
    const Eigen::Vector3d x = FinalPosition(c, 0.01, true);
    const double err = (x - ref).norm();
    EXPECT_LT(err, 100.0 * tol) << "tol " << tol;
    EXPECT_LT(err, previous) << "tol " << tol;
    previous = err;
  }
}

// The README's figures for the default settings (RK4, h = 5 ms) on the default run: the
// final position error after 100 s is accurate to 1e-6 m, and during the start-up transient
// (at 0.5 s and 2 s), where the integrator's own error is largest, to 2e-5 m (measured
// 5.3e-6 and 9.2e-6 m; at 100 s the flight sits at its steady state, which any consistent
// integrator reaches, so only the transient tells a fourth-order RK4 from a worse one). The
// reference is independent of the RK4 code: Dormand-Prince 5(4) with rtol = atol = 1e-12
// (its own error is ~1e-11 m here, see Dopri5ErrorFollowsItsTolerance). An RK4 with wrong
// stages (the midpoint rule, second order) is off by 1e-3 m in the transient and fails.
TEST(Integrator, DefaultSettingsAreAccurateToOneMicrometreAtTheEnd) {
  for (double duration : {0.5, 2.0, 100.0}) {
    Config c;
    c.sim.duration = duration;
    if (duration < c.sim.settle_time) c.sim.settle_time = 0.0;
    const RunSummary coarse = Simulate(c);
    Config fine = c;
    fine.sim.integrator = "dopri5";
    fine.sim.rtol = fine.sim.atol = 1e-12;
    const RunSummary reference = Simulate(fine);
    ASSERT_EQ(coarse.status, RunStatus::kOk) << duration;
    ASSERT_EQ(reference.status, RunStatus::kOk) << duration;
    EXPECT_LT((coarse.final_error - reference.final_error).norm(), duration < 50 ? 2e-5 : 1e-6)
        << duration;
    EXPECT_GT(reference.final_error.norm(), 0.05) << duration;  // an error worth resolving
  }
}

}  // namespace
}  // namespace tiltopt
