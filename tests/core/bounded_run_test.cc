// Every run is bounded and reports only states it accepted: impossible and unbounded
// settings are rejected by Validate() before a run, the step cap and the stop flag end a
// run with a status, a failed step never becomes the reported state, and `check` judges (20)
// by the run's own normalized margin.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "tiltopt/core/closed_loop.h"
#include "tiltopt/core/conditions.h"
#include "tiltopt/core/config.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/core/simulation.h"

namespace tiltopt {
namespace {

// The keys of Validate()'s issues.
std::vector<std::string> IssueKeys(const Config& c) {
  std::vector<std::string> keys;
  for (const ConfigIssue& i : Validate(c)) keys.push_back(i.key);
  return keys;
}

bool HasIssue(const Config& c, const std::string& key) {
  for (const std::string& k : IssueKeys(c)) {
    if (k == key) return true;
  }
  return false;
}

// The fixed tilt angles of issue 8: det of the near-hover decoupling matrix ~ 1e-6 of its
// untilted value.
const Eigen::Vector4d kNearSingularAngles(1.205548, 0.3, -0.4, 0.5);

TEST(Validate, NonFiniteRejectedOnEveryListedKey) {
  // The 11 keys that accepted NaN/inf before, each with NaN, +inf and -inf in one entry.
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(),
                        std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity()};
  for (const double v : bad) {
    struct Case {
      const char* key;
      void (*set)(Config*, double);
    };
    const Case cases[] = {
        {"controller.yaw_reference", [](Config* c, double x) { c->controller.yaw_reference = x; }},
        {"reference.setpoint.position",
         [](Config* c, double x) { c->reference.setpoint.position[1] = x; }},
        {"reference.line.start", [](Config* c, double x) { c->reference.line.start[2] = x; }},
        {"reference.line.velocity", [](Config* c, double x) { c->reference.line.velocity[0] = x; }},
        {"reference.circle.center", [](Config* c, double x) { c->reference.circle.center[0] = x; }},
        {"reference.circle.angular_rate",
         [](Config* c, double x) { c->reference.circle.angular_rate = x; }},
        {"initial.position", [](Config* c, double x) { c->initial.position[0] = x; }},
        {"initial.velocity", [](Config* c, double x) { c->initial.velocity[1] = x; }},
        {"initial.attitude", [](Config* c, double x) { c->initial.attitude[2] = x; }},
        {"initial.body_rates", [](Config* c, double x) { c->initial.body_rates[0] = x; }},
        {"initial.rotor_speed", [](Config* c, double x) { c->initial.rotor_speed[1] = x; }},
    };
    for (const Case& k : cases) {
      SCOPED_TRACE(std::string(k.key) + " = " + std::to_string(v));
      Config c;
      k.set(&c, v);
      // Alone: the other checks would only repeat the same non-finite value.
      EXPECT_EQ(IssueKeys(c), std::vector<std::string>{k.key});
    }
  }
}

TEST(Validate, MaxAttitudeMustStayBelowHalfPi) {
  // The roll/pitch bound is checked through R's last row, valid below pi/2 only.
  Config c;
  c.sim.max_attitude = 2.0;
  EXPECT_TRUE(HasIssue(c, "sim.max_attitude"));
  c.sim.max_attitude = 1.5707963267948966;  // pi/2 itself
  EXPECT_TRUE(HasIssue(c, "sim.max_attitude"));
  c.sim.max_attitude = 1.5;
  EXPECT_FALSE(HasIssue(c, "sim.max_attitude"));
}

TEST(Validate, SettingsThatNeedMoreThanMaxStepsAreRejected) {
  // The default (100 s at 5 ms: 2e4 steps) is well inside the default cap of 1e7.
  EXPECT_TRUE(Validate(Config{}).empty());
  const auto rejected = [](void (*set)(Config*), const std::string& key) {
    Config c;
    c.sim.integrator = "rk4";  // sim.step counts steps for rk4 only
    set(&c);
    const std::vector<ConfigIssue> issues = Validate(c);
    ASSERT_FALSE(issues.empty()) << key;
    EXPECT_EQ(issues.front().key, key);
    // The message says which settings to change.
    EXPECT_NE(issues.front().message.find("sim.max_steps"), std::string::npos)
        << issues.front().message;
  };
  rejected([](Config* c) { c->sim.step = 1e-15; }, "sim.step");
  // 1e-19 s over 100 s: 1e21 steps, which used to overflow lround into one 100 s step.
  rejected([](Config* c) { c->sim.step = 1e-19; }, "sim.step");
  rejected([](Config* c) { c->sim.duration = 1e308; }, "sim.step");
  rejected(
      [](Config* c) {
        c->sim.integrator = "dopri5";
        c->sim.max_step = 1e-300;
      },
      "sim.max_step");
  rejected(
      [](Config* c) {
        c->gait.type = "cat_trot_instant";
        c->gait.period = 1e-7;
      },
      "gait.period");
  rejected([](Config* c) { c->output.interval = 1e-10; }, "output.interval");
  // The bound is the configured cap: 2e4 steps (rk4 at 5 ms) pass a cap of 2e4 and fail one
  // of 1e4.
  Config c;
  c.sim.integrator = "rk4";
  c.sim.max_steps = 20000;
  EXPECT_TRUE(Validate(c).empty());
  c.sim.max_steps = 10000;
  EXPECT_TRUE(HasIssue(c, "sim.step"));
  c.sim.max_steps = 0;
  EXPECT_TRUE(HasIssue(c, "sim.max_steps"));
  // A trajectory has a row at t = 0 and one at the end.
  Config rows;
  rows.output.max_rows = 2;
  EXPECT_TRUE(Validate(rows).empty());
  rows.output.max_rows = 1;
  EXPECT_TRUE(HasIssue(rows, "output.max_rows"));
}

TEST(RunClosedLoop, StepCapEndsTheRunWithAStatus) {
  // rk4 takes exactly one step per 5 ms here (no breakpoint in a fixed gait before
  // settle_time = 50 s), so a cap of 100 steps stops it at t = 0.5 s.
  Config c;
  c.sim.integrator = "rk4";
  c.sim.max_steps = 100;
  const RunSummary s = Simulate(c);
  EXPECT_EQ(s.status, RunStatus::kStepLimit);
  EXPECT_EQ(s.steps, 100);
  EXPECT_NEAR(s.t_end, 100 * c.sim.step, 1e-12);
  EXPECT_NE(s.cause.find("sim.max_steps"), std::string::npos) << s.cause;
  EXPECT_STREQ(RunStatusName(s.status), "step_limit");
}

TEST(RunClosedLoop, StepCapCountsRejectedDopri5Steps) {
  // Tight tolerances: dopri5 would need far more than 50 steps for 100 s; accepted plus
  // rejected steps stop at the cap.
  Config c;
  c.sim.integrator = "dopri5";
  c.sim.rtol = c.sim.atol = 1e-12;
  c.sim.max_steps = 50;
  const RunSummary s = Simulate(c);
  EXPECT_EQ(s.status, RunStatus::kStepLimit);
  EXPECT_EQ(s.steps + s.rejected_steps, 50);
  EXPECT_LT(s.t_end, c.sim.duration);
}

TEST(RunClosedLoop, RaisedStopFlagInterruptsBeforeTheFirstStep) {
  Config c;
  std::atomic<bool> stop{true};
  const RunSummary s = Simulate(c, nullptr, &stop);
  EXPECT_EQ(s.status, RunStatus::kInterrupted);
  EXPECT_EQ(s.steps, 0);
  EXPECT_EQ(s.t_end, 0.0);
  EXPECT_STREQ(RunStatusName(s.status), "interrupted");
}

TEST(RunClosedLoop, SingularStepReportsTheLastAcceptedState) {
  // The first step goes through a near-singular decoupling matrix and its end state is
  // garbage (the fuzzed run reported final_error ~ 1e27 m). The run must report the state it
  // last accepted, the initial one: at rest at the origin on the setpoint at the origin, so
  // the error is exactly zero, and so are the integrals. rk4 judges its first step; dopri5
  // must judge f at the start itself (it would reject every garbage trial step and shrink it
  // down to an underflow, status diverged, never accepting one to judge).
  for (const char* integrator : {"rk4", "dopri5", "dop853"}) {
    SCOPED_TRACE(integrator);
    Config c;
    c.sim.integrator = integrator;
    c.gait.angles = kNearSingularAngles;
    ASSERT_TRUE(Validate(c).empty());
    const RunSummary s = Simulate(c);
    ASSERT_EQ(s.status, RunStatus::kSingular) << s.cause;
    EXPECT_EQ(s.t_end, 0.0);
    EXPECT_EQ(s.final_error, Eigen::Vector3d::Zero());
    EXPECT_EQ(s.ise, 0.0);
    EXPECT_EQ(s.iae, 0.0);
    EXPECT_LT(s.min_decoupling_margin, c.sim.min_decoupling_margin);
    EXPECT_EQ(s.rejected_steps, 0);
  }
}

TEST(Condition20Check, JudgedByTheRunsNormalizedMargin) {
  // Independent computations of the same number: `check` takes Eigen's 4x4 determinant of
  // the near-hover matrix over its untilted value; the run takes the controller's cofactor
  // formula of det Delta over its untilted hover value. For a level vehicle at its hover
  // rotor speed (where Delta's speed factors equal the normalization's) they must agree to
  // rounding (1e-9 relative; both are a few dozen flops on O(1) numbers).
  Config c;
  c.gait.angles = Eigen::Vector4d(0.3, -0.2, 0.5, 0.1);
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
  ClosedLoopState<double> x = model.InitialState(c.initial);
  const double hover = model.vehicle().HoverRotorSpeed();
  x.segment<4>(StateIndex::kRotorSpeed) << -hover, hover, -hover, hover;
  ClosedLoopWorkspace<double> ws;
  ClosedLoopState<double> xdot;
  model.Derivative(0.0, 0.0, x, &xdot, &ws);
  const CheckReport r = CheckConditions(c);
  EXPECT_NEAR(r.invertibility.min_normalized, ws.decoupling_margin, 1e-9 * ws.decoupling_margin);

  // The angles of issue 8: normalized ~3e-7, below the run's 1e-3, so (20) fails in `check`
  // just as the run goes singular; a margin of 0 would let it pass.
  c.gait.angles = kNearSingularAngles;
  const CheckReport singular = CheckConditions(c);
  EXPECT_LT(singular.invertibility.min_normalized, 1e-5);
  EXPECT_EQ(singular.invertibility.margin, c.sim.min_decoupling_margin);
  EXPECT_FALSE(singular.invertibility.holds);
  EXPECT_FALSE(singular.all_hold);
  EXPECT_EQ(Simulate(c).status, RunStatus::kSingular);
  c.sim.min_decoupling_margin = 0.0;
  EXPECT_TRUE(CheckConditions(c).invertibility.holds);
}

}  // namespace
}  // namespace tiltopt
