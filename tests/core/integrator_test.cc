// Integrator order of convergence, breakpoint alignment, the adaptive integrator, and the
// accuracy of the default settings.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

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
  c.sim.integrator = "rk4";  // the order tests below are about RK4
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

// The default settings (dop853, rtol = atol = 1e-6) on the default run: accurate to 1e-6 m
// (the README's promise) at the end and during the start-up transient (0.5 s, 2 s), where the
// integration error is largest (RK4 at 5 ms, an earlier default, is off by 5.3e-6 and 9.2e-6
// m there and fails). The reference is the same pair with rtol = atol = 1e-12 (its own error
// far below 1e-9 m, see Dop853ErrorFollowsItsTolerance).
TEST(Integrator, DefaultSettingsAreAccurateToOneMicrometre) {
  for (double duration : {0.5, 2.0, 100.0}) {
    Config c;
    c.sim.duration = duration;
    if (duration < c.sim.settle_time) c.sim.settle_time = 0.0;
    const RunSummary coarse = Simulate(c);
    Config fine = c;
    fine.sim.rtol = fine.sim.atol = 1e-12;
    const RunSummary reference = Simulate(fine);
    ASSERT_EQ(coarse.status, RunStatus::kOk) << duration;
    ASSERT_EQ(reference.status, RunStatus::kOk) << duration;
    EXPECT_LT((coarse.final_error - reference.final_error).norm(), 1e-6) << duration;
    EXPECT_GT(reference.final_error.norm(), 0.05) << duration;  // an error worth resolving
  }
}

// Issue 11's accuracy goal on the hardest paper flights (the instant switch, where RK4 at
// 5 ms is off by 1.3e-5 m at the end and its 5 ms samples of sup_error by 5.8e-6 m, and the
// continuous one), line reference, both decouplers: the defaults' final error and sup_error
// within 1e-6 m of RK4 at h = 0.2 ms computed here (its own error: (0.2 / 5)^4 x 1.3e-5 m =
// 3e-11 m; its sup_error samples every 0.2 ms, off by |e''| h^2 / 8 < 1e-8 m). Measured with
// dop853 at 1e-6: at most 5.5e-9 m final, 1.7e-8 m sup; with its sup_error taken at the step
// ends only (steps up to 0.2 s) it was off by 8e-5 to 1.4e-4 m and failed. sup_error is
// taken on the dense output for that reason.
void ExpectMatchesAConvergedReference(Config c) {
  c.output.trajectory = false;
  const RunSummary s = Simulate(c);
  Config fine = c;
  fine.sim.integrator = "rk4";
  fine.sim.step = 2e-4;
  const RunSummary reference = Simulate(fine);
  ASSERT_EQ(s.status, RunStatus::kOk) << s.cause;
  ASSERT_EQ(reference.status, RunStatus::kOk) << reference.cause;
  EXPECT_LT((s.final_error - reference.final_error).norm(), 1e-6);
  EXPECT_NEAR(s.sup_error, reference.sup_error, 1e-6);
  EXPECT_GT(reference.sup_error, 1e-3);  // a peak worth resolving
}

TEST(Integrator, DefaultsMatchAConvergedReferenceOnThePaperCatTrots) {
  for (const char* gait : {"cat_trot_instant", "cat_trot_continuous"}) {
    for (const char* decoupler : {"conventional", "modified"}) {
      Config c;
      c.gait.type = gait;
      c.controller.decoupler = decoupler;
      c.reference.type = "line";
      SCOPED_TRACE(std::string(gait) + " " + decoupler);
      ExpectMatchesAConvergedReference(c);
    }
  }
}

// The same on the paper's circle (configs/paper/circle_instant_T2_modified.yaml: section
// 6.3, starting on the circle at rest, 150 s, settled after 50 s), the cat-trot flight whose
// defaults were least accurate in bench_kernel under dopri5 (4.4e-7 m final, 2.1e-8 m sup;
// dop853: 3.9e-9 and 7.7e-9 m): its sup_error is found on the dense output with the
// reference walked from sample to sample (below).
TEST(Integrator, DefaultsMatchAConvergedReferenceOnThePaperCircle) {
  Config c;
  c.gait.type = "cat_trot_instant";
  c.controller.decoupler = "modified";
  c.reference.type = "circle";
  c.initial.position = Eigen::Vector3d(5.0, 0.0, 0.0);
  c.sim.duration = 150.0;
  c.sim.settle_time = 50.0;
  ExpectMatchesAConvergedReference(c);
}

// dopri5 at its former defaults (rtol = atol = 3e-7, steps up to 0.05 s: the integration
// check's reference, opt/verification.h) meets the same goal on the same flights. Measured:
// at most 4.4e-7 m final, 2.4e-8 m sup.
TEST(Integrator, Dopri5AtItsFormerDefaultsMatchesAConvergedReference) {
  for (const char* gait : {"cat_trot_instant", "cat_trot_continuous"}) {
    for (const char* decoupler : {"conventional", "modified"}) {
      Config c;
      c.gait.type = gait;
      c.controller.decoupler = decoupler;
      c.reference.type = "line";
      c.sim.integrator = "dopri5";
      c.sim.rtol = c.sim.atol = 3e-7;
      c.sim.max_step = 0.05;
      SCOPED_TRACE(std::string(gait) + " " + decoupler);
      ExpectMatchesAConvergedReference(c);
    }
  }
}

// DenseSupError walks the reference from sample to sample (the circle turned by one rotation
// per sample instead of a sin/cos each): every walked position agrees with the closed forms
// (41)-(43) (Reference::At). Tolerance 1e-12 m over 200 samples of a fast circle (radius
// 5 m, 3 rad/s, 2 ms apart, off-center): the walk accumulates about one ulp of the radius
// per sample (200 x 5 m x 1.1e-16 = 1e-13 m); a wrong sign or turn is off by millimetres.
TEST(Integrator, DenseSupErrorsReferenceWalkMatchesTheClosedForms) {
  for (const char* type : {"setpoint", "line", "circle"}) {
    ReferenceConfig rc;
    rc.type = type;
    rc.setpoint.position = Eigen::Vector3d(1.0, -2.0, 3.0);
    rc.line.start = Eigen::Vector3d(0.5, -1.0, 2.0);
    rc.circle.center = Eigen::Vector3d(2.0, -1.0, 4.0);
    rc.circle.angular_rate = 3.0;
    const Reference<double> reference = Reference<double>::FromConfig(rc);
    const double t0 = 7.3, dt = 0.002;
    PlanarReferenceWalk walk(reference, t0, dt);
    for (int i = 0; i < 200; ++i) {
      const Vec2<double> expected = reference.At(t0 + i * dt).position.head<2>();
      ASSERT_LT((walk.Next() - expected).norm(), 1e-12) << type << ", sample " << i;
    }
  }
}

// A scalar ODE with a closed-form solution for the Dormand-Prince pieces: y' = y cos t,
// y = y0 exp(sin t - sin t0).
struct ScalarOde {
  using State = Eigen::Matrix<double, 1, 1>;
  void Derivative(double t, double, const State& y, State* ydot, int* evaluations) const {
    (*ydot)[0] = y[0] * std::cos(t);
    ++*evaluations;
  }
  int MovingStates() const { return 1; }
};

// dense_error(h, theta, &at_end): a continuous extension's error at t0 + theta h inside one
// step of size h, and in *at_end its miss of the step's end. At three instants inside the
// step it meets the end (up to the rounding of its polynomial) and halving h divides its
// error by 2^order (log2 within `tolerance` of `order`), above roundoff.
template <class DenseError>
void ExpectErrorOrderInsideTheStep(DenseError&& dense_error, double h, double order,
                                   double tolerance) {
  for (double theta : {0.3, 0.5, 0.8}) {
    double end1 = 0.0, end2 = 0.0;
    const double e1 = dense_error(h, theta, &end1), e2 = dense_error(0.5 * h, theta, &end2);
    EXPECT_NEAR(end1, 0.0, 1e-15);
    EXPECT_GT(std::abs(e2), 1e-15) << "errors at roundoff level";
    EXPECT_NEAR(std::log2(std::abs(e1 / e2)), order, tolerance) << theta << ": " << e1 << " " << e2;
  }
}

// The dense output is the order-4 continuous extension: it meets both ends exactly, and its
// error inside a step is O(h^5), so halving h divides it by 32 (log2 within 0.5 of 5; a
// wrong coefficient d_i leaves an O(h^2) or O(h^3) error and fails).
TEST(Integrator, Dopri5DenseOutputIsFourthOrderInsideTheStep) {
  const ScalarOde ode;
  const double t0 = 0.3;
  const auto exact = [t0](double t) { return std::exp(std::sin(t) - std::sin(t0)); };
  const auto dense_error = [&](double h, double theta, double* at_end) {
    ScalarOde::State y(1.0), y_next;
    Dopri5Stages<ScalarOde::State> k;
    int evaluations = 0;
    ode.Derivative(t0, t0, y, &k.k1, &evaluations);
    Dopri5Step(ode, t0, h, y, &k, &y_next, &evaluations, 1e-6, 1e-6);
    EXPECT_EQ(evaluations, 7);  // k1 and six more: k7 is f at the end (first same as last)
    ScalarOde::State f_end;
    ode.Derivative(t0 + h, t0, y_next, &f_end, &evaluations);
    EXPECT_DOUBLE_EQ(k.k7[0], f_end[0]);
    EXPECT_EQ(Dopri5DenseOutput<1>(y, y_next, k, h, 0.0)[0], y[0]);
    *at_end = Dopri5DenseOutput<1>(y, y_next, k, h, 1.0)[0] - y_next[0];
    return Dopri5DenseOutput<1>(y, y_next, k, h, theta)[0] - exact(t0 + theta * h);
  };
  ExpectErrorOrderInsideTheStep(dense_error, 0.05, 5.0, 0.5);
}

// DOP853 is eighth order: n fixed steps of Dop853Step over [0.3, 2.3] on the scalar ODE,
// the error at the end against the closed form divided by about 2^8 = 256 when h halves
// (log2 within 0.6 of 8 for the pre-asymptotic h = 0.5; a wrong a_ij, b_i or c_i leaves an
// order of 4 or less and fails). Each step makes twelve evaluations (k2..k13), and k13 is f
// at the step's end.
TEST(Integrator, Dop853IsEighthOrder) {
  const ScalarOde ode;
  const double t0 = 0.3, t1 = 2.3;
  const auto error_at_end = [&](int n) {
    const double h = (t1 - t0) / n;
    ScalarOde::State y(1.0), y_next;
    Dop853Stages<ScalarOde::State> k;
    int evaluations = 0;
    for (int i = 0; i < n; ++i) {
      const double t = t0 + i * h;
      ode.Derivative(t, t, y, &k.k1, &evaluations);
      Dop853Step(ode, t, h, y, &k, &y_next, &evaluations, 1e-6, 1e-6);
      ScalarOde::State f_end;
      ode.Derivative(t + h, t, y_next, &f_end, &evaluations);
      EXPECT_DOUBLE_EQ(k.k13[0], f_end[0]);
      y = y_next;
    }
    EXPECT_EQ(evaluations, 14 * n);  // k1, the step's twelve, and the check above
    return y[0] - std::exp(std::sin(t1) - std::sin(t0));
  };
  const double e4 = error_at_end(4), e8 = error_at_end(8), e16 = error_at_end(16);
  EXPECT_GT(std::abs(e16), 1e-14) << "errors at roundoff level: the order would be meaningless";
  EXPECT_NEAR(std::log2(std::abs(e4 / e8)), 8.0, 0.6) << e4 << " " << e8;
  EXPECT_NEAR(std::log2(std::abs(e8 / e16)), 8.0, 0.6) << e8 << " " << e16;
}

// The error norm follows the tolerance, as dopri5's (Dopri5ErrorFollowsItsTolerance): the
// final position within 100 tol of the converged one, and closer for each tighter tolerance.
TEST(Integrator, Dop853ErrorFollowsItsTolerance) {
  Config c = ShortRun("cat_trot_instant", "line");
  const Eigen::Vector3d ref = FinalPosition(c, 0.02 / 64.0, true);
  double previous = 1.0;
  for (double tol : {1e-4, 1e-6, 1e-8}) {
    c.sim.integrator = "dop853";
    c.sim.rtol = tol;
    c.sim.atol = tol;
    const double err = (FinalPosition(c, 0.01, true) - ref).norm();
    EXPECT_LT(err, 100.0 * tol) << "tol " << tol;
    EXPECT_LT(err, previous) << "tol " << tol;
    previous = err;
  }
}

// The quintic Hermite behind dop853's sup_error (PositionQuintic) reproduces polynomials of
// degree 5 from values and first and second derivatives at both ends of a step of h = 0.7 s,
// to rounding (1e-12 of values of order 10); a wrong basis function is off by order one.
TEST(Integrator, QuinticHermiteReproducesQuintics) {
  using V = Eigen::Matrix<double, 1, 1>;
  const double t0 = 0.4, h = 0.7;
  const auto p = [](double t) { return 1.0 - 2.0 * t + 0.5 * t * t * t - 0.3 * std::pow(t, 5); };
  const auto dp = [](double t) { return -2.0 + 1.5 * t * t - 1.5 * std::pow(t, 4); };
  const auto ddp = [](double t) { return 3.0 * t - 6.0 * t * t * t; };
  const QuinticHermite<double, 1> quintic(V(p(t0)), V(dp(t0)), V(ddp(t0)), V(p(t0 + h)),
                                          V(dp(t0 + h)), V(ddp(t0 + h)), h);
  for (double theta : {0.0, 0.2, 0.5, 0.9, 1.0}) {
    EXPECT_NEAR(quintic.At(theta)[0], p(t0 + theta * h), 1e-12) << theta;
  }
}

// DOP853's continuous extension is of order 7: it meets both ends, and its error inside a
// step is O(h^8), so halving h divides it by about 256 (log2 within 1 of 8; a wrong
// coefficient leaves a lower order and fails).
TEST(Integrator, Dop853DenseOutputIsSeventhOrderInsideTheStep) {
  const ScalarOde ode;
  const double t0 = 0.3;
  const auto exact = [t0](double t) { return std::exp(std::sin(t) - std::sin(t0)); };
  const auto dense_error = [&](double h, double theta, double* at_end) {
    ScalarOde::State y(1.0), y_next;
    Dop853Stages<ScalarOde::State> k;
    int evaluations = 0;
    ode.Derivative(t0, t0, y, &k.k1, &evaluations);
    Dop853Step(ode, t0, h, y, &k, &y_next, &evaluations, 1e-6, 1e-6);
    const Dop853DenseOutput<ScalarOde::State> dense(ode, t0, h, y, y_next, k, &evaluations);
    EXPECT_EQ(evaluations, 16);  // k1, twelve for the step, three for the dense output
    EXPECT_EQ(dense.At(0.0)[0], y[0]);
    *at_end = dense.At(1.0)[0] - y_next[0];
    return dense.At(theta)[0] - exact(t0 + theta * h);
  };
  ExpectErrorOrderInsideTheStep(dense_error, 0.4, 8.0, 1.0);
}

// y0' = y1, y1' = -y0 cos t, and a third state that never moves (as an ideal plant's servo
// angles): with MovingStates() = 2 the steps copy it.
struct OdeWithAConstant {
  using State = Eigen::Vector3d;
  int moving = 3;
  void Derivative(double t, double, const State& y, State* ydot, int*) const {
    *ydot << y[1], -y[0] * std::cos(t), 0.0;
  }
  int MovingStates() const { return moving; }
};

// The error norm covers the moving states alone, and the states that do not move keep their
// values, also in state vectors that held NaNs (reused storage). For rk4, dopri5 and dop853
// on doubles, which sum every state (a Jet step copies the constant ones:
// opt.JetIntegrator.AJetStepCopiesTheStatesThatDoNotMove).
TEST(Integrator, AStepCopiesTheStatesThatDoNotMove) {
  const double t = 0.3, h = 0.25, nan = std::numeric_limits<double>::quiet_NaN();
  const OdeWithAConstant::State y(1.0, 0.5, 0.7);
  int unused = 0;
  const auto step = [&](int moving, double* norm) {
    OdeWithAConstant ode;
    ode.moving = moving;
    OdeWithAConstant::State next = OdeWithAConstant::State::Constant(nan);
    Rk4Stages<OdeWithAConstant::State> rk4;
    rk4.x_stage.setConstant(nan);
    Rk4Step(ode, t, h, y, &next, &unused, &rk4);
    Eigen::Matrix<double, 3, 3> out;
    out.col(0) = next;
    Dopri5Stages<OdeWithAConstant::State> dopri5;
    dopri5.x_stage.setConstant(nan);
    ode.Derivative(t, t, y, &dopri5.k1, &unused);
    next.setConstant(nan);
    norm[0] = Dopri5Step(ode, t, h, y, &dopri5, &next, &unused, 1e-6, 1e-6);
    out.col(1) = next;
    Dop853Stages<OdeWithAConstant::State> dop853;
    dop853.x_stage.setConstant(nan);
    dop853.slope.setConstant(nan);
    ode.Derivative(t, t, y, &dop853.k1, &unused);
    next.setConstant(nan);
    norm[1] = Dop853Step(ode, t, h, y, &dop853, &next, &unused, 1e-6, 1e-6);
    out.col(2) = next;
    EXPECT_EQ(dop853.slope[2], 0.0);  // the dense output reads it
    return out;
  };
  double norm_all[2], norm_moving[2];
  const Eigen::Matrix<double, 3, 3> all = step(3, norm_all), moving = step(2, norm_moving);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(moving(2, c), 0.7) << "integrator " << c;
    for (int r = 0; r < 3; ++r) EXPECT_EQ(moving(r, c), all(r, c)) << r << ", " << c;
  }
  EXPECT_NE(all(0, 0), y[0]);  // the moving states did move
  // Both norms are root means over the states they cover, and the constant one adds a zero
  // error: leaving it out scales them by sqrt(3 / 2) (to rounding, 1e-14).
  for (int i = 0; i < 2; ++i) {
    EXPECT_GT(norm_all[i], 0.0);
    EXPECT_NEAR(norm_moving[i], std::sqrt(1.5) * norm_all[i], 1e-14 * norm_all[i]) << i;
  }
}

// c's flight from its initial state with its own sim settings, no observer.
RunResult<double> RunOf(const Config& c) {
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
  return RunClosedLoop(model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim),
                       [](double, const auto&) {});
}

// First same as last: an accepted step's k7 is the next step's k1, so a dopri5 run costs six
// evaluations per trial step, plus one k1 at the start of each smooth piece (the fixed gait
// has two: before and after settle_time). Recomputing k1 would cost seven per trial.
TEST(Integrator, Dopri5ReusesTheLastStageAsTheNextFirst) {
  Config c;
  c.reference.type = "line";
  c.sim.integrator = "dopri5";
  const RunResult<double> r = RunOf(c);
  ASSERT_EQ(r.status, RunStatus::kOk) << r.cause;
  EXPECT_EQ(r.rhs_evaluations, 6 * (r.steps + r.rejected_steps) + 2);
}

// A step cut short by a breakpoint says nothing against the step size it was meant to have:
// the next one starts from that size (the step control would shrink it to about 0.7 h).
TEST(Integrator, AStepCutByABreakpointDoesNotShrinkTheNext) {
  StepSizeControl control = StepSizeControl::Dopri5();
  EXPECT_EQ(NextAdaptiveStep(0.01, 0.04, 0.05, 0.5, &control), 0.04);
  StepSizeControl uncut = StepSizeControl::Dopri5();
  const double next = NextAdaptiveStep(0.04, 0.04, 0.05, 0.5, &uncut);
  EXPECT_LT(next, 0.04);  // an error norm of 0.5 with no history asks for a smaller step
  EXPECT_GT(next, 0.2 * 0.04);
}

// The elementary controller's size for the first trial after a breakpoint: h at its fixed
// point err = 0.9^5, the clamps beyond it.
TEST(Integrator, ElementaryStepHasItsFixedPointAndClamps) {
  EXPECT_NEAR(StepSizeControl::Dopri5().Elementary(0.01, std::pow(0.9, 5)), 0.01, 1e-15);
  EXPECT_EQ(StepSizeControl::Dopri5().Elementary(0.01, 0.0), 0.1);
  EXPECT_EQ(StepSizeControl::Dopri5().Elementary(0.01, 1e9), 0.2 * 0.01);
}

// First same as last with dop853: twelve evaluations per trial (k2..k13, k13 the next k1),
// plus one k1 at the start of each smooth piece (two on the fixed-gait line flight).
TEST(Integrator, Dop853ReusesItsLastStageAsTheNextFirst) {
  Config c;
  c.reference.type = "line";
  c.sim.integrator = "dop853";
  const RunResult<double> r = RunOf(c);
  ASSERT_EQ(r.status, RunStatus::kOk) << r.cause;
  EXPECT_EQ(r.rhs_evaluations, 12 * (r.steps + r.rejected_steps) + 2);
}

// Each switch of the instant cat trot (every T/2 = 1 s) starts the same transient: a piece
// after a breakpoint starts with the previous piece's first step, so that only the first
// switch rejects trials. Without it the step of the smooth flight before the switch was
// rejected 2-3 times per switch (299 rejected trials here, 40300 evaluations; now 6, 38542).
TEST(Integrator, Dopri5StartsAfterABreakpointWithThePreviousPiecesFirstStep) {
  Config c;
  c.sim.integrator = "dopri5";
  c.gait.type = "cat_trot_instant";
  c.controller.decoupler = "modified";
  c.reference.type = "line";
  const RunResult<double> r = RunOf(c);
  ASSERT_EQ(r.status, RunStatus::kOk) << r.cause;
  EXPECT_LT(r.rejected_steps, 20);
}

}  // namespace
}  // namespace tiltopt
