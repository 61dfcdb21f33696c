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
  for (const char* type : {"cat_trot_instant", "cat_trot_continuous"}) {
    SCOPED_TRACE(type);
    Config c = LineRun(type);
    c.gait.period = 1.7;
    Config fine = c;
    fine.sim.step = 0.001;
    c.sim.integrator = "dopri5";
    const auto seed = [](auto*, Gait<Dual>* g, auto*) { g->period.v = 1.0; };
    const Metrics adaptive = RunDualDerivative(c, seed);
    const Metrics reference = RunDualDerivative(fine, seed);
    EXPECT_NEAR(adaptive.ise, reference.ise, 1e-4 * std::abs(reference.ise));
    EXPECT_NEAR(adaptive.iae, reference.iae, 1e-4 * std::abs(reference.iae));
    EXPECT_NEAR(adaptive.e_x, reference.e_x, 1e-4 * std::abs(reference.e_x));
    EXPECT_GT(std::abs(reference.ise), 1e-3) << "a derivative to compare";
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
  // Steps end at the kinks t = 1 s and 2 s (multiples of T/2); h is exact in binary, so a
  // step's last stage and the next step's first share t bit for bit, as in RunClosedLoop.
  const double h = 1.0 / 32.0;
  for (int i = 29; i < 68; ++i) {
    Rk4Step(model, i * h, h, x, &x_next, &shared);
    Rk4Step(uncached, i * h, h, y, &y_next, &unused);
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

}  // namespace
}  // namespace tiltopt
