// The templated closed loop with a forward-mode dual number instead of double: it compiles
// (no branch on a scalar's value anywhere in the model, controller or integrator), and the
// derivatives that flow through a whole simulation agree with central finite differences
// of the double simulation. ceres::Jet, which a later optimizer uses, has the same
// interface as this minimal Dual (a value member `a`, ADL math functions).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "tiltopt/core/simulation.h"

namespace tiltopt_test {

// Value `a` and one directional derivative `v`.
struct Dual {
  double a = 0.0, v = 0.0;
  Dual() = default;
  Dual(double value) : a(value) {}  // NOLINT: implicit, as ceres::Jet
  Dual(double value, double derivative) : a(value), v(derivative) {}
  Dual& operator+=(const Dual& o) { return *this = *this + o; }
  Dual& operator-=(const Dual& o) { return *this = *this - o; }
  Dual& operator*=(const Dual& o) { return *this = *this * o; }
  Dual& operator/=(const Dual& o) { return *this = *this / o; }
  friend Dual operator+(const Dual& x, const Dual& y) { return {x.a + y.a, x.v + y.v}; }
  friend Dual operator-(const Dual& x, const Dual& y) { return {x.a - y.a, x.v - y.v}; }
  friend Dual operator-(const Dual& x) { return {-x.a, -x.v}; }
  friend Dual operator*(const Dual& x, const Dual& y) { return {x.a * y.a, x.a * y.v + x.v * y.a}; }
  friend Dual operator/(const Dual& x, const Dual& y) {
    return {x.a / y.a, (x.v * y.a - x.a * y.v) / (y.a * y.a)};
  }
  friend Dual sin(const Dual& x) { return {std::sin(x.a), std::cos(x.a) * x.v}; }
  friend Dual cos(const Dual& x) { return {std::cos(x.a), -std::sin(x.a) * x.v}; }
  friend Dual atan(const Dual& x) { return {std::atan(x.a), x.v / (1 + x.a * x.a)}; }
  friend Dual asin(const Dual& x) { return {std::asin(x.a), x.v / std::sqrt(1 - x.a * x.a)}; }
  friend Dual atan2(const Dual& y, const Dual& x) {
    return {std::atan2(y.a, x.a), (x.a * y.v - y.a * x.v) / (x.a * x.a + y.a * y.a)};
  }
  friend Dual sqrt(const Dual& x) {
    const double s = std::sqrt(x.a);
    return {s, x.v / (2 * s)};
  }
  friend Dual abs(const Dual& x) { return x.a < 0 ? -x : x; }  // as ceres::abs(Jet)
  friend Dual exp(const Dual& x) { return {std::exp(x.a), std::exp(x.a) * x.v}; }
  friend Dual log(const Dual& x) { return {std::log(x.a), x.v / x.a}; }
};

}  // namespace tiltopt_test

namespace Eigen {
template <>
struct NumTraits<tiltopt_test::Dual> : NumTraits<double> {
  using Real = tiltopt_test::Dual;
  using NonInteger = tiltopt_test::Dual;
  using Nested = tiltopt_test::Dual;
  using Literal = tiltopt_test::Dual;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,
    ReadCost = 2,
    AddCost = 2,
    MulCost = 4
  };
};
}  // namespace Eigen

namespace tiltopt {
namespace {

using tiltopt_test::Dual;

struct Metrics {
  double ise, iae, e_x;
};

Metrics RunDouble(const Config& c) {
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
  const RunResult<double> r =
      RunClosedLoop(model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim),
                    [](double, const auto&) {});
  EXPECT_EQ(r.status, RunStatus::kOk) << r.cause;
  return {r.ise, r.iae, r.final_error[0]};
}

// Derivatives of ise, iae and the final e_X with respect to one parameter, seeded by
// `seed` on a Dual model built from the same config.
template <class Seed>
Metrics RunDualDerivative(const Config& c, Seed seed) {
  Vehicle<Dual> vehicle = Vehicle<Dual>::FromConfig(c.vehicle);
  Gait<Dual> gait = Gait<Dual>::FromConfig(c.gait);
  ControllerParams<Dual> control = ControllerParams<Dual>::FromConfig(c.controller, c.reference);
  seed(&vehicle, &gait, &control);
  const ClosedLoop<Dual> model(vehicle, gait, control, Reference<Dual>::FromConfig(c.reference),
                               c.sim.settle_time);
  const RunResult<Dual> r =
      RunClosedLoop(model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim),
                    [](double, const auto&) {});
  EXPECT_EQ(r.status, RunStatus::kOk) << r.cause;
  return {r.ise.v, r.iae.v, r.final_error[0].v};
}

Config LineRun(const char* gait) {
  Config c;
  c.gait.type = gait;
  c.reference.type = "line";
  c.sim.duration = 10.0;
  c.sim.settle_time = 2.0;
  c.sim.integrator = "rk4";  // a fixed step grid, the same for both perturbations (below)
  return c;
}

// Central differences with relative step 1e-5 have truncation error ~1e-10 relative and
// roundoff ~1e-16 / 1e-5 = 1e-11 relative to the metric; the fixed-step grid is the same for
// both signs of the perturbation, so the dual derivative is the exact derivative of the same
// discrete map. 1e-6 relative (of the larger of derivative and metric) bounds both.
void ExpectMatchesCentralDifference(const Metrics& ad, const Metrics& plus, const Metrics& minus,
                                    const Metrics& base, double h, const char* what) {
  const double fd[3] = {(plus.ise - minus.ise) / (2 * h), (plus.iae - minus.iae) / (2 * h),
                        (plus.e_x - minus.e_x) / (2 * h)};
  const double adv[3] = {ad.ise, ad.iae, ad.e_x};
  const double scale[3] = {std::abs(base.ise), std::abs(base.iae), std::abs(base.e_x)};
  const char* names[3] = {"ise", "iae", "final e_X"};
  for (int i = 0; i < 3; ++i) {
    const double tol = 1e-6 * std::max({std::abs(fd[i]), scale[i] / h * 1e-5, 1e-12});
    EXPECT_NEAR(adv[i], fd[i], tol) << "d " << names[i] << " / d " << what;
  }
}

TEST(AutoDiff, GainDerivativesMatchFiniteDifferences) {
  const Config c = LineRun("cat_trot_continuous");
  const double k = c.controller.position.k2[0];
  const double h = 1e-5 * k;
  Config plus = c, minus = c;
  plus.controller.position.k2[0] += h;
  minus.controller.position.k2[0] -= h;
  const Metrics ad = RunDualDerivative(
      c, [](auto*, auto*, ControllerParams<Dual>* p) { p->position_k2[0].v = 1.0; });
  ExpectMatchesCentralDifference(ad, RunDouble(plus), RunDouble(minus), RunDouble(c), h,
                                 "position k2[0]");
  EXPECT_NE(ad.ise, 0.0);
}

TEST(AutoDiff, AttitudeGainAndVehicleMassDerivatives) {
  const Config c = LineRun("cat_trot_instant");
  {
    const double h = 1e-5 * c.controller.attitude.k3[0];
    Config plus = c, minus = c;
    plus.controller.attitude.k3[0] += h;
    minus.controller.attitude.k3[0] -= h;
    const Metrics ad = RunDualDerivative(
        c, [](auto*, auto*, ControllerParams<Dual>* p) { p->attitude_k3[0].v = 1.0; });
    ExpectMatchesCentralDifference(ad, RunDouble(plus), RunDouble(minus), RunDouble(c), h,
                                   "attitude k3[0]");
  }
  {
    const double h = 1e-5 * c.vehicle.mass;
    Config plus = c, minus = c;
    plus.vehicle.mass += h;
    minus.vehicle.mass -= h;
    const Metrics ad =
        RunDualDerivative(c, [](Vehicle<Dual>* v, auto*, auto*) { v->mass.v = 1.0; });
    ExpectMatchesCentralDifference(ad, RunDouble(plus), RunDouble(minus), RunDouble(c), h, "mass");
  }
}

TEST(AutoDiff, GaitAmplitudeDerivative) {
  const Config c = LineRun("cat_trot_continuous");
  const double h = 1e-5 * c.gait.amplitude;
  Config plus = c, minus = c;
  plus.gait.amplitude += h;
  minus.gait.amplitude -= h;
  const Metrics ad =
      RunDualDerivative(c, [](auto*, Gait<Dual>* g, auto*) { g->amplitude.v = 1.0; });
  ExpectMatchesCentralDifference(ad, RunDouble(plus), RunDouble(minus), RunDouble(c), h,
                                 "gait amplitude");
}

// The period of a cat trot also places the breakpoints (every T/2) where steps end: the run
// carries them, and the steps that divide each span, as T, so one dual run sees the grid
// move as the central difference of two double runs does (each span keeps its step count
// for both signs of the perturbation: round(span / step) sits at an integer, far from a
// jump). For the instant switch that is the whole first-order effect of the moving switches;
// for the continuous one, a derivative that ignores it is off by the derivative of the
// discretization error (~1e-3 relative on ise), far beyond the 1e-6 of the comparison.
// T = 1.7 s puts no breakpoint on settle_time (2 s) or the end (10 s); T = 2 s puts one on
// both, where the run merges them (RunClosedLoop): a perturbation of 2e-5 s either way then
// keeps the same grid, and the central difference sees no kink.
TEST(AutoDiff, PeriodDerivativeOfBothCatTrotsSeesTheGridMove) {
  for (const auto& [type, period] :
       {std::pair{"cat_trot_instant", 1.7}, std::pair{"cat_trot_continuous", 1.7},
        std::pair{"cat_trot_instant", 2.0}, std::pair{"cat_trot_continuous", 2.0}}) {
    SCOPED_TRACE(std::string(type) + ", T = " + std::to_string(period));
    Config c = LineRun(type);
    c.gait.period = period;
    const double h = 1e-5 * c.gait.period;
    Config plus = c, minus = c;
    plus.gait.period += h;
    minus.gait.period -= h;
    const Metrics ad = RunDualDerivative(c, [](auto*, Gait<Dual>* g, auto*) { g->period.v = 1.0; });
    ExpectMatchesCentralDifference(ad, RunDouble(plus), RunDouble(minus), RunDouble(c), h, type);
    EXPECT_NE(ad.ise, 0.0) << type;
  }
}

// With dopri5 (the default), the step that ends at a breakpoint k T/2 ends at its T too;
// the other steps keep the sizes the error control chose, so the dual derivative is that of
// the discrete map with those sizes frozen, and finite differences of two adaptive runs
// (whose step sequences differ) are no reference. It is compared with the dual derivative
// of RK4 at h = 1 ms instead (the test above checks RK4's against central differences):
// both approximate the same exact derivative. Measured: 1.5e-6 (instant) and 1.1e-5
// (continuous) relative on ise, less on iae and e_X; 1e-4 relative leaves a factor 9. With
// the breakpoint step's length left a double, the derivatives are off by 80 % and more.
TEST(AutoDiff, PeriodDerivativeWithDopri5MatchesTheFixedStepOne) {
  for (const char* integrator : {"dopri5", "dop853"}) {
    for (const char* type : {"cat_trot_instant", "cat_trot_continuous"}) {
      SCOPED_TRACE(std::string(integrator) + " " + type);
      Config c = LineRun(type);
      c.gait.period = 1.7;
      Config fine = c;
      fine.sim.step = 0.001;
      c.sim.integrator = integrator;
      const auto seed = [](auto*, Gait<Dual>* g, auto*) { g->period.v = 1.0; };
      const Metrics adaptive = RunDualDerivative(c, seed);
      const Metrics reference = RunDualDerivative(fine, seed);
      EXPECT_NEAR(adaptive.ise, reference.ise, 1e-4 * std::abs(reference.ise));
      EXPECT_NEAR(adaptive.iae, reference.iae, 1e-4 * std::abs(reference.iae));
      EXPECT_NEAR(adaptive.e_x, reference.e_x, 1e-4 * std::abs(reference.e_x));
      EXPECT_GT(std::abs(reference.ise), 1e-3) << "a derivative to compare";
    }
  }
}

// The workspace cache of the continuous cat trot's tilt terms (one per t and gait piece)
// changes no result, value or derivative, also across the kinks of (34) where the two pieces
// give the same rho but different derivatives with respect to the period: RK4 steps over
// [0.9, 2.1] s with one shared workspace against a fresh workspace for every evaluation.
TEST(AutoDiff, TiltCacheChangesNeitherValuesNorDerivatives) {
  Config c = LineRun("cat_trot_continuous");
  Gait<Dual> gait = Gait<Dual>::FromConfig(c.gait);
  gait.period.v = 1.0;
  const ClosedLoop<Dual> model(Vehicle<Dual>::FromConfig(c.vehicle), gait,
                               ControllerParams<Dual>::FromConfig(c.controller, c.reference),
                               Reference<Dual>::FromConfig(c.reference), c.sim.settle_time);
  // Evaluates every stage in a fresh workspace.
  struct Uncached {
    const ClosedLoop<Dual>* m;
    void Derivative(double t, double ts, const ClosedLoopState<Dual>& x, ClosedLoopState<Dual>* dx,
                    ClosedLoopWorkspace<Dual>*) const {
      ClosedLoopWorkspace<Dual> fresh;
      m->Derivative(t, ts, x, dx, &fresh);
    }
  } uncached{&model};
  ClosedLoopState<Dual> x = model.InitialState(c.initial), y = x, x_next, y_next;
  ClosedLoopWorkspace<Dual> shared, unused;
  Rk4Stages<ClosedLoopState<Dual>> stages;
  // Steps end at the kinks t = 1 s and 2 s (multiples of T/2); h is exact in binary, so a
  // step's last stage and the next step's first share t bit for bit, as in RunClosedLoop.
  const double h = 1.0 / 32.0;
  for (int i = 29; i < 68; ++i) {
    Rk4Step(model, i * h, h, x, &x_next, &shared, &stages);
    Rk4Step(uncached, i * h, h, y, &y_next, &unused, &stages);
    x = x_next;
    y = y_next;
    for (int k = 0; k < StateIndex::kSize; ++k) {
      ASSERT_EQ(x[k].a, y[k].a) << "state " << k << " after t = " << (i + 1) * h;
      ASSERT_EQ(x[k].v, y[k].v) << "state " << k << " after t = " << (i + 1) * h;
    }
  }
  ASSERT_TRUE(std::isfinite(x[StateIndex::kPosition].a));
  EXPECT_NE(x[StateIndex::kPosition].v, 0.0);  // the period's derivative did flow
}

// The continuous gait's tilt terms depend on t, the gait and the controller's model. A run
// seeded on a gain takes them from the double model (ClosedLoop::GaitTiltTerms): the double
// run's terms bit for bit (Dual arithmetic rounds as double does, so the Dual path would give
// them too: this pins the promotion, each field) with zero derivatives; a run seeded on the
// amplitude computes them in Dual, with d alpha / dA = alpha / A (rho is linear in A, (34)),
// to 1e-15 relative (one rounding of the Dual product). t = 2.3 s: inside a piece, past a kink.
TEST(AutoDiff, TiltTermsOfAPlainGaitAreTheDoubleModelsAndASeededOneCarriesItsDerivative) {
  const Config c = LineRun("cat_trot_continuous");
  const double t = 2.3;
  auto dual_terms = [&](bool seed_amplitude) {
    Gait<Dual> gait = Gait<Dual>::FromConfig(c.gait);
    ControllerParams<Dual> control = ControllerParams<Dual>::FromConfig(c.controller, c.reference);
    (seed_amplitude ? gait.amplitude : control.attitude_k1[0]).v = 1.0;
    const ClosedLoop<Dual> model(Vehicle<Dual>::FromConfig(c.vehicle), gait, control,
                                 Reference<Dual>::FromConfig(c.reference), c.sim.settle_time);
    ClosedLoopState<Dual> dx;
    ClosedLoopWorkspace<Dual> ws;
    model.Derivative(t, t, model.InitialState(c.initial), &dx, &ws);
    return ws.tilt_scratch;
  };
  const ClosedLoop<double> plain = ClosedLoop<double>::FromConfig(c);
  ClosedLoopState<double> dx;
  ClosedLoopWorkspace<double> ws;
  plain.Derivative(t, t, plain.InitialState(c.initial), &dx, &ws);
  const TiltTerms<double>& expected = ws.tilt_scratch;

  const TiltTerms<Dual> gain_seeded = dual_terms(false);
  auto expect_plain = [](const auto& actual, const auto& want, const char* what) {
    for (int k = 0; k < want.size(); ++k) {
      EXPECT_EQ(actual(k).a, want(k)) << what << " entry " << k;
      EXPECT_EQ(actual(k).v, 0.0) << what << " entry " << k;
    }
  };
  expect_plain(gain_seeded.alpha, expected.alpha, "alpha");
  expect_plain(gain_seeded.trig.s, expected.trig.s, "sin alpha");
  expect_plain(gain_seeded.trig.c, expected.trig.c, "cos alpha");
  expect_plain(gain_seeded.thrust, expected.thrust, "F(alpha)");
  expect_plain(gain_seeded.torque_per_inertia, expected.torque_per_inertia, "M");
  expect_plain(gain_seeded.right_inverse, expected.right_inverse, "M^+");
  expect_plain(gain_seeded.last_row_cofactors, expected.last_row_cofactors, "c");
  expect_plain(gain_seeded.hover_lateral_force, expected.hover_lateral_force, "(F_X, F_Y)");

  const TiltTerms<Dual> amplitude_seeded = dual_terms(true);
  for (int i = 0; i < 4; ++i) {
    const double alpha = expected.alpha[i];
    ASSERT_NE(alpha, 0.0);
    EXPECT_NEAR(amplitude_seeded.alpha[i].v, alpha / c.gait.amplitude,
                1e-15 * std::abs(alpha / c.gait.amplitude))
        << "rotor " << i;
  }
}

// Coincident breakpoints (Gait::NextBreakpoint): rotors 1-3 at phase 0, rotor 4 at the
// phase p, the parameter, here at p = 0 where all four tie. For p != 0 rotor 4's breakpoint
// and the others' part, and the grid steps to the midpoint of the two (ClosedLoop::
// NextBreakpoint merges them within its merge distance), so the derivative at the tie is
// the midpoint's slope: computed here from the double gait at p = +-h, where nothing ties
// (closed form -T/2: the three rotors sharing a breakpoint count once, not three times,
// which would give -T/4). h = 1e-6 s: the midpoint is linear in p, so only rounding,
// 1e-16 * 3 s / 1e-6 = 3e-10, which 1e-9 bounds.
double MidpointOfTheNextTwo(double p, double t) {
  GaitConfig c;
  c.type = "periodic";
  c.waveform = "smooth_square";
  c.amplitude = 0.3;
  c.period = 1.2;
  c.phases = Eigen::Vector4d(0.0, 0.0, 0.0, p);
  const Gait<double> g = Gait<double>::FromConfig(c);
  const double first = g.NextBreakpoint(t);
  return 0.5 * (first + g.NextBreakpoint(first));
}

TEST(AutoDiff, CoincidentBreakpointsMoveAsTheMidpointOfTheDistinctOnes) {
  GaitConfig c;
  c.type = "periodic";
  c.waveform = "smooth_square";
  c.amplitude = 0.3;
  c.period = 1.2;
  c.phases = Eigen::Vector4d::Zero();
  Gait<Dual> gait = Gait<Dual>::FromConfig(c);
  gait.phases[3].v = 1.0;
  const double t = 1.0;
  Dual at;
  const double next = gait.NextBreakpoint(t, &at);
  EXPECT_EQ(at.a, next);
  EXPECT_EQ(next, Gait<double>::FromConfig(c).NextBreakpoint(t));
  const double h = 1e-6;
  const double slope = (MidpointOfTheNextTwo(h, t) - MidpointOfTheNextTwo(-h, t)) / (2 * h);
  EXPECT_NEAR(slope, -0.5 * c.period, 1e-9);  // the closed form, checking the check
  EXPECT_NEAR(at.v, slope, 1e-9);
}

// soft_sup_error (simulation.h) against its definition, width ln(sum_k exp(v_k / width)),
// computed here in one pass from the step-end errors the observer sees (t >= settle_time),
// shifted by their maximum: the run's running sum rescales as the maximum grows, so the two
// differ by rounding only (~1e3 terms <= 1: 1e-13 m leaves a factor 100). The bounds are
// the smooth maximum's: above the largest term, by at most width ln(number of terms). The
// window starts at t = 0, where the error is zero and then grows, so the running maximum
// rises many times and the rescaling of the sum is exercised (without it the early terms
// keep weights near 1 instead of exp(-100)).
TEST(SoftSupError, IsTheSmoothMaximumOfTheStepEndErrors) {
  Config c = LineRun("cat_trot_continuous");
  c.sim.soft_sup_width = 1e-3;
  c.sim.settle_time = 0.0;
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
  std::vector<double> planar;
  const RunResult<double> r =
      RunClosedLoop(model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim),
                    [&](double t, const ClosedLoopState<double>& x) {
                      if (t < c.sim.settle_time) return;
                      const Vec3<double> e =
                          model.reference().At(t).position - x.segment<3>(StateIndex::kPosition);
                      planar.push_back(std::hypot(e[0], e[1]));
                    });
  ASSERT_EQ(r.status, RunStatus::kOk) << r.cause;
  ASSERT_EQ(planar.size(), 2001u);  // 10 s / 5 ms + 1 step ends
  double largest = 0.0, sum = 0.0;
  for (double v : planar) largest = std::max(largest, v);
  ASSERT_GT(largest - planar.front(), 100 * c.sim.soft_sup_width);
  for (double v : planar) sum += std::exp((v - largest) / c.sim.soft_sup_width);
  EXPECT_NEAR(r.soft_sup_error, largest + c.sim.soft_sup_width * std::log(sum), 1e-13);
  EXPECT_EQ(r.sup_error, largest);
  EXPECT_GT(r.soft_sup_error, r.sup_error);
  EXPECT_LE(r.soft_sup_error, r.sup_error + c.sim.soft_sup_width * std::log(planar.size()));
}

// The gait of problems/gait_shape.yaml's optimum (periodic smooth_square cat trot, s = 1,
// A = 0.3 rad, T = 1.2 s, modified decoupler, 60 s of the line): over the phase of rotors 3
// and 4, sup_error has a kink near 1e-4 (two instants' errors tie), where Ipopt stalled
// (150 evaluations without converging, README); soft_sup_error is smooth there. Measured:
// sup_error's difference quotients over [0, 1e-4] and [1e-4, 2e-4] are -0.032 and +0.022
// (a jump of 0.054 in slope over 2e-4); soft_sup_error's differ by 1.7e-4. The Dual
// derivative of soft_sup_error against central differences with h = 1e-6: truncation
// ~ f''' h^2 (f''' <= 1e4 at this width: 1e-8) and rounding 1e-16 * 0.06 / 1e-6 = 6e-12;
// measured 2.2e-10, and 1e-8 absolute (of a derivative of 5.2e-4) leaves a factor 40. The
// phase moves rotors 3 and 4's breakpoints and with them the step ends where the error is
// sampled: with the breakpoints as plain doubles (Gait::NextBreakpoint) the Dual derivative
// is 5.198e-4 against 5.234e-4.
Config GaitShapeOptimum(double phase_34) {
  Config c;
  c.gait.type = "periodic";
  c.gait.waveform = "smooth_square";
  c.gait.pattern = "cat_trot";
  c.gait.switch_fraction = 1.0;
  c.gait.amplitude = 0.3;
  c.gait.period = 1.2;
  c.gait.phases = Eigen::Vector4d(0.0, 0.0, phase_34, phase_34);
  c.controller.decoupler = "modified";
  c.reference.type = "line";
  c.sim.duration = 60.0;
  c.sim.settle_time = 20.0;
  c.sim.integrator = "rk4";
  return c;
}

std::pair<double, double> SupAndSoftSup(double phase_34) {
  const Config c = GaitShapeOptimum(phase_34);
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
  const RunResult<double> r =
      RunClosedLoop(model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim),
                    [](double, const auto&) {});
  EXPECT_EQ(r.status, RunStatus::kOk) << r.cause;
  return {r.sup_error, r.soft_sup_error};
}

TEST(SoftSupError, IsSmoothWhereSupErrorHasAKinkAndItsDerivativeMatches) {
  const double phi = 1e-4, d = 1e-4;
  const auto [sup_left, soft_left] = SupAndSoftSup(phi - d);
  const auto [sup_mid, soft_mid] = SupAndSoftSup(phi);
  const auto [sup_right, soft_right] = SupAndSoftSup(phi + d);
  const double sup_slope_jump = (sup_right - sup_mid) / d - (sup_mid - sup_left) / d;
  const double soft_slope_jump = (soft_right - soft_mid) / d - (soft_mid - soft_left) / d;
  EXPECT_GT(sup_slope_jump, 0.03) << "no kink of sup_error to smooth";
  EXPECT_LT(std::abs(soft_slope_jump), 2e-3);

  const Config c = GaitShapeOptimum(phi);
  Gait<Dual> gait = Gait<Dual>::FromConfig(c.gait);
  gait.phases[2].v = gait.phases[3].v = 1.0;
  const ClosedLoop<Dual> model(Vehicle<Dual>::FromConfig(c.vehicle), gait,
                               ControllerParams<Dual>::FromConfig(c.controller, c.reference),
                               Reference<Dual>::FromConfig(c.reference), c.sim.settle_time);
  const RunResult<Dual> r =
      RunClosedLoop(model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim),
                    [](double, const auto&) {});
  ASSERT_EQ(r.status, RunStatus::kOk) << r.cause;
  EXPECT_NEAR(r.soft_sup_error.a, soft_mid, 1e-12);  // the Dual run rounds apart (1e-15)
  const double h = 1e-6;
  const double fd = (SupAndSoftSup(phi + h).second - SupAndSoftSup(phi - h).second) / (2 * h);
  EXPECT_NEAR(r.soft_sup_error.v, fd, 1e-8);
}

}  // namespace
}  // namespace tiltopt
