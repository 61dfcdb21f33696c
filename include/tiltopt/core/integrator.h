// Explicit Runge-Kutta steps over any system with
//   void Derivative(double t, double t_select, const State& x, State* xdot, Workspace* ws) const
// and, for the embedded error estimate, int ErrorNormSize() const (the leading states whose
// error counts; trailing states that never move stay out of the norm).
// `t_select` is the step's midpoint: piecewise-smooth right-hand sides (the instant-switch
// gait) use it to evaluate every stage of a step on the same piece. Callers end steps at the
// system's breakpoints, so each step integrates a smooth function and keeps full order.
// t and h are doubles, or the state's scalar where the breakpoints move with a parameter
// (the gait period): then the derivative of the step with respect to it flows through h.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "tiltopt/core/types.h"

namespace tiltopt {

// What Rk4Step calls after its first stage when given nothing.
struct NoStageHook {
  template <class Workspace>
  void operator()(const Workspace&) const {}
};

// Classical fourth-order Runge-Kutta, one step of size h from (t, x). after_first_stage(*ws)
// sees the workspace of f(t, x), the system at the step's start, with no evaluation of its
// own (the run-health rows read the decoupling margin there).
template <class System, class State, class Workspace, class Time, class Hook = NoStageHook>
void Rk4Step(const System& sys, const Time& t, const Time& h, const State& x, State* x_next,
             Workspace* ws, Hook&& after_first_stage = {}) {
  using Scalar = typename State::Scalar;
  const double t_select = Value(t) + 0.5 * Value(h);
  const Scalar half_h(0.5 * h), full_h(h), sixth_h(WithValue(Scalar(h / 6.0), Value(h) / 6.0));
  State k1, k2, k3, k4;
  sys.Derivative(t, t_select, x, &k1, ws);
  after_first_stage(*ws);
  sys.Derivative(t + 0.5 * h, t_select, x + half_h * k1, &k2, ws);
  sys.Derivative(t + 0.5 * h, t_select, x + half_h * k2, &k3, ws);
  sys.Derivative(t + h, t_select, x + full_h * k3, &k4, ws);
  *x_next = x + sixth_h * (k1 + Scalar(2) * (k2 + k3) + k4);
}

// The seven stages of one Dormand-Prince step. k1 = f(t, x) is an input (first same as
// last: the previous accepted step's k7 when it ends on the same smooth piece), k7 =
// f(t + h, x_next) an output; all seven give the step's dense output.
template <class State>
struct Dopri5Stages {
  State k1, k2, k3, k4, k5, k6, k7;
};

// Dormand-Prince 5(4): one trial step of size h from (t, x), with stages->k1 = f(t, x) given
// (evaluated with this step's t_select). Writes the fifth-order solution to *x_next, fills
// stages k2..k7, and returns the scaled RMS norm of the embedded error estimate (accept when
// <= 1), computed on the double values of the state. Six evaluations per step.
template <class System, class State, class Workspace, class Time>
double Dopri5Step(const System& sys, const Time& t, const Time& h, const State& x,
                  Dopri5Stages<State>* stages, State* x_next, Workspace* ws, double rtol,
                  double atol) {
  const double ts = Value(t) + 0.5 * Value(h);
  // Butcher tableau of Dormand & Prince (1980).
  constexpr double a21 = 1.0 / 5.0;
  constexpr double a31 = 3.0 / 40.0, a32 = 9.0 / 40.0;
  constexpr double a41 = 44.0 / 45.0, a42 = -56.0 / 15.0, a43 = 32.0 / 9.0;
  constexpr double a51 = 19372.0 / 6561.0, a52 = -25360.0 / 2187.0, a53 = 64448.0 / 6561.0,
                   a54 = -212.0 / 729.0;
  constexpr double a61 = 9017.0 / 3168.0, a62 = -355.0 / 33.0, a63 = 46732.0 / 5247.0,
                   a64 = 49.0 / 176.0, a65 = -5103.0 / 18656.0;
  constexpr double b1 = 35.0 / 384.0, b3 = 500.0 / 1113.0, b4 = 125.0 / 192.0,
                   b5 = -2187.0 / 6784.0, b6 = 11.0 / 84.0;
  // b - b*, the difference of the fifth- and fourth-order weights.
  constexpr double e1 = 71.0 / 57600.0, e3 = -71.0 / 16695.0, e4 = 71.0 / 1920.0,
                   e5 = -17253.0 / 339200.0, e6 = 22.0 / 525.0, e7 = -1.0 / 40.0;
  const State& k1 = stages->k1;
  State &k2 = stages->k2, &k3 = stages->k3, &k4 = stages->k4, &k5 = stages->k5, &k6 = stages->k6,
        &k7 = stages->k7;
  // The tableau's coefficients stay doubles: a ceres::Jet times a double costs one
  // multiplication per direction, a Jet times a Jet(double) three, for the same values.
  sys.Derivative(WithValue(t + h / 5.0, Value(t) + Value(h) / 5.0), ts, x + h * (a21 * k1), &k2,
                 ws);
  sys.Derivative(t + 0.3 * h, ts, x + h * (a31 * k1 + a32 * k2), &k3, ws);
  sys.Derivative(t + 0.8 * h, ts, x + h * (a41 * k1 + a42 * k2 + a43 * k3), &k4, ws);
  sys.Derivative(t + 8.0 / 9.0 * h, ts, x + h * (a51 * k1 + a52 * k2 + a53 * k3 + a54 * k4), &k5,
                 ws);
  sys.Derivative(t + h, ts, x + h * (a61 * k1 + a62 * k2 + a63 * k3 + a64 * k4 + a65 * k5), &k6,
                 ws);
  *x_next = x + h * (b1 * k1 + b3 * k3 + b4 * k4 + b5 * k5 + b6 * k6);
  sys.Derivative(t + h, ts, *x_next, &k7, ws);
  // The error estimate only decides acceptance and the next step: on the double values (the
  // same arithmetic as a Jet's value part, so the same bits), no derivative work.
  const double hv = Value(h);
  double sum = 0.0;
  const int n = sys.ErrorNormSize();
  for (int i = 0; i < n; ++i) {
    const double err = hv * (e1 * Value(k1[i]) + e3 * Value(k3[i]) + e4 * Value(k4[i]) +
                             e5 * Value(k5[i]) + e6 * Value(k6[i]) + e7 * Value(k7[i]));
    const double scale =
        atol + rtol * std::max(std::abs(Value(x[i])), std::abs(Value((*x_next)[i])));
    const double r = err / scale;
    sum += r * r;
  }
  const double norm = std::sqrt(sum / static_cast<double>(n));
  return std::isfinite(norm) ? norm : std::numeric_limits<double>::infinity();
}

// Dense output of an accepted Dormand-Prince step from (t, x) to (t + h, x_next): the
// continuous extension of order 4 of Hairer, Norsett & Wanner, Solving Ordinary Differential
// Equations I, sec. II.6 (as in their DOPRI5 code), for the N components starting at `first`
// (N = 3 at kPosition: the position only). It matches x and x_next, and f at both ends. h is
// a double, or a T where the step's length moves with a parameter (as in Dopri5Step). Its
// coefficients are computed once, so that each instant costs a few flops per component.
template <class S, int N>
class Dopri5Interpolant {
 public:
  using Vector = Eigen::Matrix<S, N, 1>;

  // The continuous extension of the step from x to x_next of size h with stages k, on the N
  // components from `first`.
  template <class State, class Time>
  Dopri5Interpolant(const State& x, const State& x_next, const Dopri5Stages<State>& k,
                    const Time& h, int first = 0) {
    constexpr double d1 = -12715105075.0 / 11282082432.0, d3 = 87487479700.0 / 32700410799.0,
                     d4 = -10690763975.0 / 1880347072.0, d5 = 701980252875.0 / 199316789632.0,
                     d6 = -1453857185.0 / 822651844.0, d7 = 69997945.0 / 29380423.0;
    const auto seg = [first](const State& v) { return v.template segment<N>(first); };
    const S hh(h);
    x_ = seg(x);
    diff_ = seg(x_next) - x_;
    bspl_ = hh * seg(k.k1) - diff_;
    r4_ = diff_ - hh * seg(k.k7) - bspl_;
    r5_ = hh * (S(d1) * seg(k.k1) + S(d3) * seg(k.k3) + S(d4) * seg(k.k4) + S(d5) * seg(k.k5) +
                S(d6) * seg(k.k6) + S(d7) * seg(k.k7));
  }

  // The state at t + theta h, theta in [0, 1].
  Vector At(double theta) const {
    const S th(theta), th1(1.0 - theta);
    return x_ + th * (diff_ + th1 * (bspl_ + th * (r4_ + th1 * r5_)));
  }

 private:
  Vector x_, diff_, bspl_, r4_, r5_;
};

// One instant of the continuous extension (see Dopri5Interpolant).
template <int N, class State, class Time>
Eigen::Matrix<typename State::Scalar, N, 1> Dopri5DenseOutput(const State& x, const State& x_next,
                                                              const Dopri5Stages<State>& k,
                                                              const Time& h, double theta,
                                                              int first = 0) {
  return Dopri5Interpolant<typename State::Scalar, N>(x, x_next, k, h, first).At(theta);
}

// Step-size control of an order-5 embedded pair: the PI controller of Hairer & Wanner's
// DOPRI5 (Solving ODEs I, sec. II.4, and IV.2 for the stabilization), h_new = h * 0.9 *
// err^-(0.2 - 0.75 beta) * err_previous^beta with beta = 0.04, clamped to [0.2, 10] x h, and
// no growth right after a rejection. The I controller (beta = 0) rejects every other step
// where stability rather than accuracy limits the step (a stiff closed-loop pole); the
// proportional part damps that oscillation.
class Dopri5StepControl {
 public:
  // The step an accepted trial of size h with error norm err asks for on its own, without
  // the controller's memory: h * 0.9 * err^(-1/5), clamped to [0.2, 10] x h (the elementary
  // controller of sec. II.4). Its fixed point is err = 0.9^5 = 0.59: a size that a trial
  // repeated on the same solution accepts with margin, and that grows back after a small err.
  static double Elementary(double h, double err) {
    return h * std::clamp(kSafety * std::pow(std::max(err, kMinErr), -0.2), kMinFactor, kMaxFactor);
  }

  explicit Dopri5StepControl(double beta = 0.04) : beta_(beta) {}

  // The next step after a trial of size h with error norm err (accepted when err <= 1).
  double Next(double h, double err, bool accepted) {
    const double fac = std::pow(std::max(err, kMinErr), -(0.2 - 0.75 * beta_));
    if (!accepted) {
      last_rejected_ = true;
      return h * std::max(kMinFactor, kSafety * fac);
    }
    double grow =
        std::clamp(kSafety * fac * std::pow(err_previous_, beta_), kMinFactor, kMaxFactor);
    if (last_rejected_) grow = std::min(grow, 1.0);
    err_previous_ = std::max(err, 1e-4);
    last_rejected_ = false;
    return h * grow;
  }

 private:
  // Hairer & Wanner's safety factor and bounds on h_new / h, shared by both controllers; an
  // error norm below kMinErr counts as kMinErr (no division by zero after an exact step).
  static constexpr double kSafety = 0.9, kMinFactor = 0.2, kMaxFactor = 10.0, kMinErr = 1e-10;
  double beta_;
  double err_previous_ = 1e-4;
  bool last_rejected_ = false;
};

}  // namespace tiltopt
