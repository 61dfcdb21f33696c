// Runs that fault end with a status, never an exception; metrics mean what summary.json
// says they mean.
#include "tiltopt/core/simulate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "tiltopt/core/simulation.h"

namespace tiltopt {
namespace {

TEST(Simulate, PaperPrintedAttitudeGainsDivergeWithAStatus) {
  Config c;
  c.controller.attitude.k1 << 1, 1, 1;
  c.controller.attitude.k2 << 10, 10, 1;
  c.controller.attitude.k3 << 50, 50, 1;
  RunSummary s;
  ASSERT_NO_THROW(s = Simulate(c));
  // docs/conventions.md: attitude passes 1.5 rad within 0.5 s; sim.max_attitude = 1.2 rad stops it.
  EXPECT_NE(s.status, RunStatus::kOk);
  EXPECT_LT(s.t_end, 1.0);
  EXPECT_FALSE(s.cause.empty());
  EXPECT_TRUE(s.final_error.allFinite());
}

TEST(Simulate, CircleFromTheOriginWithModifiedDecouplerStopsSingular) {
  // docs/conventions.md: starting 5 m off the circle, a rotor speed crosses zero within 0.25 s and
  // the decoupling matrix, which carries 2|varpi_i|, becomes singular.
  Config c;
  c.reference.type = "circle";
  c.controller.decoupler = "modified";
  c.initial.position << 0, 0, 0;
  const RunSummary s = Simulate(c);
  EXPECT_NE(s.status, RunStatus::kOk);
  EXPECT_LT(s.t_end, 0.5);
  EXPECT_LT(s.min_decoupling_margin, 0.05);
}

TEST(Simulate, DecouplingMarginThresholdStopsTheRunAsSingular) {
  Config c;
  // The run starts at |varpi| = 300 < 361 rad/s with rho = 0.65: its margin is below 0.5.
  c.sim.min_decoupling_margin = 0.9;
  const RunSummary s = Simulate(c);
  EXPECT_EQ(s.status, RunStatus::kSingular);
  EXPECT_LE(s.t_end, c.sim.step + 1e-12);  // detected on the first step
  EXPECT_LT(s.min_decoupling_margin, 0.9);
}

// The check after every step (ClosedLoopRun::AfterStep) takes AllFinite for allFinite():
// against std::isfinite entry by entry (the definition), a state-sized vector with one entry
// at a time set to each special value, and all entries at DBL_MAX (whose sum overflows).
TEST(Simulate, AllFiniteIsEveryEntryFinite) {
  using Vec = Eigen::Matrix<double, StateIndex::kSize, 1>;
  const double inf = std::numeric_limits<double>::infinity();
  const double values[] = {inf,
                           -inf,
                           std::numeric_limits<double>::quiet_NaN(),
                           -0.0,
                           0.0,
                           std::numeric_limits<double>::denorm_min(),
                           1e308,
                           -std::numeric_limits<double>::max()};
  for (int i = 0; i < StateIndex::kSize; ++i) {
    for (double v : values) {
      Vec x = Vec::LinSpaced(-3.0, 5.0);
      x[i] = v;
      bool expected = true;
      for (int k = 0; k < StateIndex::kSize; ++k) expected = expected && std::isfinite(x[k]);
      EXPECT_EQ(AllFinite(x), expected) << "entry " << i << " = " << v;
    }
  }
  const Vec largest = Vec::Constant(std::numeric_limits<double>::max());
  EXPECT_TRUE(AllFinite(largest));
}

// A state that is not finite stops the run at once, as diverged for that cause, and the run
// reports the last accepted state: here an infinite initial velocity, which no other check
// would see (every comparison with NaN is false, so the run would fly on to the end).
TEST(Simulate, ANonFiniteStateStopsTheRun) {
  Config c;
  c.sim.integrator = "rk4";
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
  ClosedLoopState<double> x0 = model.InitialState(c.initial);
  x0[StateIndex::kVelocity] = std::numeric_limits<double>::infinity();
  const RunResult<double> r = RunClosedLoop(model, x0, RunOptions::FromConfig(c.sim),
                                            [](double, const ClosedLoopState<double>&) {});
  EXPECT_EQ(r.status, RunStatus::kDiverged);
  EXPECT_EQ(r.cause.rfind("non-finite state", 0), 0u) << r.cause;
  EXPECT_EQ(r.t_end, 0.0);
  EXPECT_EQ(r.final_state[StateIndex::kVelocity], x0[StateIndex::kVelocity]);
}

TEST(Simulate, RunStatusNames) {
  EXPECT_STREQ(RunStatusName(RunStatus::kOk), "ok");
  EXPECT_STREQ(RunStatusName(RunStatus::kDiverged), "diverged");
  EXPECT_STREQ(RunStatusName(RunStatus::kSingular), "singular");
}

// sup_error, ise and iae against the trajectory itself: with a row at every step
// (output.interval = 0), sup_error is the largest planar error over t >= settle_time and
// ise, iae are their integrals. The trapezoid rule on h = 5 ms rows differs from the
// integrator's own quadrature by O(h^2 |e''|) ~ 1e-5 relative on this run.
TEST(Simulate, MetricsAgreeWithTheTrajectory) {
  Config c;
  c.reference.type = "line";
  c.gait.type = "cat_trot_continuous";
  c.sim.duration = 20.0;
  c.sim.settle_time = 10.0;
  c.sim.integrator = "rk4";  // dopri5 takes sup_error between its rows, on the dense output
  c.output.interval = 0.0;
  std::vector<TrajectorySample> rows;
  const RunSummary s = Simulate(c, [&](const TrajectorySample& r) { rows.push_back(r); });
  ASSERT_EQ(s.status, RunStatus::kOk) << s.cause;
  ASSERT_EQ(static_cast<long>(rows.size()), s.steps + 1);
  double sup = 0.0, ise = 0.0, iae = 0.0;
  for (size_t i = 0; i < rows.size(); ++i) {
    const TrajectorySample& r = rows[i];
    EXPECT_LE((r.error - (r.reference - r.position)).norm(), 1e-12);
    if (r.t >= c.sim.settle_time) sup = std::max(sup, r.error.head<2>().norm());
    if (i > 0 && rows[i - 1].t >= c.sim.settle_time - 1e-12) {
      const double dt = r.t - rows[i - 1].t;
      ise += 0.5 * dt * (r.error.squaredNorm() + rows[i - 1].error.squaredNorm());
      iae += 0.5 * dt * (r.error.norm() + rows[i - 1].error.norm());
    }
  }
  EXPECT_DOUBLE_EQ(s.sup_error, sup);
  EXPECT_NEAR(s.ise, ise, 1e-4 * ise);
  EXPECT_NEAR(s.iae, iae, 1e-4 * iae);
  EXPECT_NEAR(rows.back().t, 20.0, 1e-12);
  EXPECT_DOUBLE_EQ(s.t_end, 20.0);
  EXPECT_EQ(s.final_error, rows.back().error);
}

// With dopri5 (the default) the rows come from the dense output, on the grid although the
// steps are up to 50 ms long and end off it.
TEST(Simulate, TrajectoryRowsFollowTheOutputInterval) {
  for (const char* integrator : {"dopri5", "dop853"}) {
    Config c;
    c.sim.integrator = integrator;
    c.sim.duration = 1.0;
    c.output.interval = 0.1;
    std::vector<double> t;
    Simulate(c, [&](const TrajectorySample& r) { t.push_back(r.t); });
    ASSERT_EQ(t.size(), 11u) << integrator;  // 0, 0.1, ..., 1.0
    for (size_t i = 0; i < t.size(); ++i) EXPECT_NEAR(t[i], 0.1 * i, 1e-9) << integrator;
  }
}

// A run gets a row at t = 0 and, writing every step (output.interval 0), one at each
// accepted step's end: steps + 1 rows; on the 0.1 s grid, 21 over 2 s. Capped at
// output.max_rows, the first max_rows - 1 of those rows are kept and the last row is the
// run's end.
TEST(Simulate, TrajectoryRowsStopAtMaxRows) {
  for (const double interval : {0.0, 0.1}) {
    SCOPED_TRACE(interval);
    Config c;
    c.sim.duration = 2.0;
    c.sim.settle_time = 0.0;
    c.output.interval = interval;
    std::vector<double> all;
    const RunSummary full = Simulate(c, [&](const TrajectorySample& r) { all.push_back(r.t); });
    ASSERT_EQ(full.status, RunStatus::kOk);
    EXPECT_EQ(static_cast<long>(all.size()), interval > 0 ? 21 : full.steps + 1);
    EXPECT_FALSE(full.trajectory_truncated);
    ASSERT_GT(all.size(), 10u);

    // Exactly as many rows as the run has: nothing is cut.
    c.output.max_rows = static_cast<int>(all.size());
    std::vector<double> fit;
    const RunSummary fits = Simulate(c, [&](const TrajectorySample& r) { fit.push_back(r.t); });
    EXPECT_FALSE(fits.trajectory_truncated);
    EXPECT_EQ(fit, all);

    c.output.max_rows = 10;
    std::vector<double> cut;
    const RunSummary s = Simulate(c, [&](const TrajectorySample& r) { cut.push_back(r.t); });
    EXPECT_TRUE(s.trajectory_truncated);
    ASSERT_EQ(cut.size(), 10u);
    for (size_t i = 0; i + 1 < cut.size(); ++i) EXPECT_EQ(cut[i], all[i]) << i;
    EXPECT_EQ(cut.back(), 2.0);
    EXPECT_EQ(s.t_end, 2.0);
    EXPECT_EQ(s.ise, full.ise);  // the rows do not touch the run
  }
}

// DOP853's trajectory rows come from its order-7 continuous extension: on the instant cat
// trot's line flight (rtol = atol = 1e-6, steps up to 0.2 s) every row agrees with RK4 at
// h = 0.2 ms (its own error about 3e-11 m, Integrator.DefaultsMatchAConvergedReference...)
// to 1e-6 m in position (issue 11's accuracy), 1e-5 in velocity [m/s] and attitude [rad],
// 1e-4 rad/s in body rates and 1e-2 rad/s in rotor speeds (of 300-400 rad/s: the tolerance
// is relative there). Measured: 6.5e-8 m, 1.4e-6 m/s, 1.3e-6 rad, 3.0e-5 rad/s, 2.1e-3
// rad/s (dopri5 at its default 3e-7: 6.4e-7 m, 3.6e-7 m/s, 4.6e-8 rad, 7.8e-7 rad/s, 7.1e-5
// rad/s); a Hermite cubic through the steps' ends was off by 1e-3 rad/s in body rates and
// 0.17 rad/s in rotor speeds and fails.
TEST(Simulate, Dop853TrajectoryRowsMatchAConvergedRun) {
  Config c;
  c.gait.type = "cat_trot_instant";
  c.controller.decoupler = "modified";
  c.reference.type = "line";
  c.sim.duration = 6.0;
  c.sim.settle_time = 0.0;
  c.output.interval = 0.01;
  const auto rows_of = [](const Config& config) {
    std::vector<TrajectorySample> rows;
    Simulate(config, [&](const TrajectorySample& r) { rows.push_back(r); });
    return rows;
  };
  Config dop853 = c;
  dop853.sim.integrator = "dop853";
  dop853.sim.rtol = dop853.sim.atol = 1e-6;
  dop853.sim.max_step = 0.2;
  c.sim.integrator = "rk4";
  c.sim.step = 2e-4;
  const std::vector<TrajectorySample> a = rows_of(dop853), b = rows_of(c);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_NEAR(a[i].t, b[i].t, 1e-9);
    EXPECT_LT((a[i].position - b[i].position).norm(), 1e-6) << a[i].t;
    EXPECT_LT((a[i].velocity - b[i].velocity).norm(), 1e-5) << a[i].t;
    EXPECT_LT((a[i].attitude - b[i].attitude).norm(), 1e-5) << a[i].t;
    EXPECT_LT((a[i].omega_B - b[i].omega_B).norm(), 1e-4) << a[i].t;
    EXPECT_LT((a[i].rotor_speed - b[i].rotor_speed).norm(), 1e-2) << a[i].t;
  }
}

TEST(Simulate, AdaptiveAndFixedStepIntegratorsAgree) {
  Config c;
  c.reference.type = "line";
  c.gait.type = "cat_trot_instant";
  c.sim.duration = 10.0;
  c.sim.integrator = "rk4";
  c.sim.step = 0.00125;  // RK4 error ~5e-8 m here (1.3e-5 m at 5 ms, h^4)
  const RunSummary rk4 = Simulate(c);
  c.sim.integrator = "dopri5";
  c.sim.rtol = c.sim.atol = 1e-10;
  const RunSummary dopri = Simulate(c);
  ASSERT_EQ(dopri.status, RunStatus::kOk) << dopri.cause;
  // Both are accurate to ~1e-7 m or better; 1e-6 m leaves room for either.
  EXPECT_LT((rk4.final_error - dopri.final_error).norm(), 1e-6);
}

// A rejected dopri5 trial step (here the first one after a switch of the instant cat trot,
// at t = 2 s) evaluates the model at states the solution never visits; its decoupling
// margin must not end the run. The same flight with RK4 stays above a margin of 0.1.
TEST(Simulate, RejectedDopri5TrialsDoNotCountTowardTheMargin) {
  Config c;
  c.gait.type = "cat_trot_instant";
  c.reference.type = "circle";
  c.initial.position << 5, 0, 0;
  c.sim.duration = 10.0;
  c.output.trajectory = false;
  c.sim.integrator = "rk4";
  const RunSummary rk4 = Simulate(c);
  ASSERT_EQ(rk4.status, RunStatus::kOk) << rk4.cause;
  EXPECT_GT(rk4.min_decoupling_margin, 0.1);
  c.sim.integrator = "dopri5";
  c.sim.rtol = c.sim.atol = 1e-7;
  const RunSummary s = Simulate(c);
  EXPECT_EQ(s.status, RunStatus::kOk) << s.cause << " at t = " << s.t_end;
  EXPECT_GT(s.rejected_steps, 0);
  // Accepted steps see the same flight: the margins agree to the integration accuracy.
  EXPECT_NEAR(s.min_decoupling_margin, rk4.min_decoupling_margin, 1e-3);
}

}  // namespace
}  // namespace tiltopt
