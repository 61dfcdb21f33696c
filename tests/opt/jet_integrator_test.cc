// The Dormand-Prince step on ceres::Jet states, as the optimizer's gradient runs take it: its
// values are the double step's bit for bit, its derivatives those of the step's own
// linearization, and its error norm (taken on the double values only) the embedded
// estimate computed independently from the fourth-order weights.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "tiltopt/core/integrator.h"

namespace tiltopt {
namespace {

using Jet = ceres::Jet<double, 4>;  // directions 0-2: the initial state; 3: the step size

// x' = A(t) x, linear in x, with a time-varying entry so that t (and through it h) matters.
template <class S>
struct LinearOde {
  using State = Eigen::Matrix<S, 3, 1>;
  template <class Time>
  void Derivative(const Time& t, double, const State& x, State* xdot, int* evaluations) const {
    using std::cos;
    const S c = cos(S(t));
    (*xdot)[0] = x[1];
    (*xdot)[1] = S(-4.0) * x[0] - S(0.3) * x[1] + c * x[2];
    (*xdot)[2] = x[2] * S(-0.5);
    ++*evaluations;
  }
  int MovingStates() const { return 3; }
};

constexpr double kRtol = 1e-6, kAtol = 1e-6;

// One double step of size h from (0.3, x); returns the error norm.
double DoubleStep(double h, const Eigen::Vector3d& x, Dopri5Stages<Eigen::Vector3d>* k,
                  Eigen::Vector3d* x_next) {
  const LinearOde<double> ode;
  int n = 0;
  ode.Derivative(0.3, 0.3 + 0.5 * h, x, &k->k1, &n);
  return Dopri5Step(ode, 0.3, h, x, k, x_next, &n, kRtol, kAtol);
}

TEST(JetIntegrator, Dopri5StepOnJetsMatchesTheDoubleStepAndItsLinearization) {
  const double h = 0.15;  // an error norm of 0.6 at rtol = atol = 1e-6
  const Eigen::Vector3d x0(1.0, -0.5, 2.0);
  using JetState = Eigen::Matrix<Jet, 3, 1>;
  JetState x;
  for (int i = 0; i < 3; ++i) x[i] = Jet(x0[i], i);
  const Jet t(0.3), h_jet(h, 3);
  const LinearOde<Jet> ode;
  int n = 0;
  Dopri5Stages<JetState> k;
  JetState x_next;
  ode.Derivative(t, 0.3 + 0.5 * h, x, &k.k1, &n);
  const double norm = Dopri5Step(ode, t, h_jet, x, &k, &x_next, &n, kRtol, kAtol);

  Dopri5Stages<Eigen::Vector3d> kd;
  Eigen::Vector3d xd_next;
  const double norm_d = DoubleStep(h, x0, &kd, &xd_next);
  // Values: the double step's, bit for bit (a Jet's value part is the same arithmetic).
  EXPECT_EQ(norm, norm_d);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(x_next[i].a, xd_next[i]) << i;

  // The error norm against the embedded estimate x5 - x4 with the fourth-order weights b*
  // of Dormand & Prince (1980), written here independently of the code's b - b*: equal up
  // to the cancellation in x5 - x4 (1e-16 of |x| against an error of 1e-6: 1e-8 relative).
  constexpr double s1 = 5179.0 / 57600.0, s3 = 7571.0 / 16695.0, s4 = 393.0 / 640.0,
                   s5 = -92097.0 / 339200.0, s6 = 187.0 / 2100.0, s7 = 1.0 / 40.0;
  const Eigen::Vector3d x4 =
      x0 + h * (s1 * kd.k1 + s3 * kd.k3 + s4 * kd.k4 + s5 * kd.k5 + s6 * kd.k6 + s7 * kd.k7);
  double sum = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double scale = kAtol + kRtol * std::max(std::abs(x0[i]), std::abs(xd_next[i]));
    sum += std::pow((xd_next[i] - x4[i]) / scale, 2);
  }
  const double norm_independent = std::sqrt(sum / 3.0);
  ASSERT_GT(norm_independent, 0.1);  // an estimate well above roundoff
  EXPECT_NEAR(norm, norm_independent, 1e-7 * norm_independent);

  // Derivatives with respect to x0: the step is linear in x, so column j is the double step
  // of the unit vector e_j (the same operations; 1e-14 allows rounding only).
  for (int j = 0; j < 3; ++j) {
    Dopri5Stages<Eigen::Vector3d> kj;
    Eigen::Vector3d column;
    DoubleStep(h, Eigen::Vector3d::Unit(j), &kj, &column);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(x_next[i].v[j], column[i], 1e-14) << i << " " << j;
  }
  // With respect to h: central differences of the double step (truncation 1e-12 at
  // delta = 1e-6, roundoff 1e-10), 1e-8.
  const double delta = 1e-6;
  Eigen::Vector3d ahead, behind;
  DoubleStep(h + delta, x0, &kd, &ahead);
  DoubleStep(h - delta, x0, &kd, &behind);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(x_next[i].v[3], (ahead[i] - behind[i]) / (2.0 * delta), 1e-8) << i;
  }
}

// x0' = x1, x1' = -x0 cos t on Jets, and a third state that never moves (as an ideal
// plant's servo angles): with MovingStates() = 2 the Dormand-Prince steps copy it.
struct JetOdeWithAConstant {
  using State = Eigen::Matrix<Jet, 3, 1>;
  int moving = 3;
  void Derivative(double t, double, const State& x, State* xdot, int*) const {
    (*xdot)[0] = x[1];
    (*xdot)[1] = -x[0] * std::cos(t);
    (*xdot)[2] = Jet(0.0);
  }
  int MovingStates() const { return moving; }
};

// A Jet step that sums the moving states only (integrator.h's Advance) is the whole step:
// the same values and derivatives in every state, the constant one copied even into state
// vectors that held NaNs (the stages and the result of a previous step are reused storage).
TEST(JetIntegrator, AJetStepCopiesTheStatesThatDoNotMove) {
  const double t = 0.3, h = 0.25, nan = std::numeric_limits<double>::quiet_NaN();
  JetOdeWithAConstant::State x;
  for (int i = 0; i < 3; ++i) x[i] = Jet(1.0 - 0.3 * i, i);  // 1, 0.7, 0.4: own directions
  Jet garbage(nan);
  garbage.v.setConstant(nan);
  int unused = 0;
  const auto step = [&](int moving) {
    JetOdeWithAConstant ode;
    ode.moving = moving;
    Eigen::Matrix<Jet, 3, 2> out;
    JetOdeWithAConstant::State next = JetOdeWithAConstant::State::Constant(garbage);
    Dopri5Stages<JetOdeWithAConstant::State> dopri5;
    dopri5.x_stage.setConstant(garbage);
    ode.Derivative(t, t, x, &dopri5.k1, &unused);
    Dopri5Step(ode, t, h, x, &dopri5, &next, &unused, kRtol, kAtol);
    out.col(0) = next;
    Dop853Stages<JetOdeWithAConstant::State> dop853;
    dop853.x_stage.setConstant(garbage);
    ode.Derivative(t, t, x, &dop853.k1, &unused);
    next.setConstant(garbage);
    Dop853Step(ode, t, h, x, &dop853, &next, &unused, kRtol, kAtol);
    out.col(1) = next;
    return out;
  };
  const Eigen::Matrix<Jet, 3, 2> all = step(3), moving = step(2);
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(moving(2, c).a, x[2].a) << "integrator " << c;
    EXPECT_EQ(moving(2, c).v, x[2].v) << "integrator " << c;
    for (int r = 0; r < 3; ++r) {
      EXPECT_EQ(moving(r, c).a, all(r, c).a) << r << ", " << c;
      EXPECT_EQ(moving(r, c).v, all(r, c).v) << r << ", " << c;
    }
  }
  EXPECT_NE(all(0, 0).a, x[0].a);  // the moving states did move
}

}  // namespace
}  // namespace tiltopt
