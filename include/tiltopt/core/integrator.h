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

#include "tiltopt/core/types.h"

namespace tiltopt {

// Classical fourth-order Runge-Kutta, one step of size h from (t, x).
template <class System, class State, class Workspace, class Time>
void Rk4Step(const System& sys, const Time& t, const Time& h, const State& x, State* x_next,
             Workspace* ws) {
  using Scalar = typename State::Scalar;
  const double t_select = Value(t) + 0.5 * Value(h);
  const Scalar half_h(0.5 * h), full_h(h), sixth_h(WithValue(Scalar(h / 6.0), Value(h) / 6.0));
  State k1, k2, k3, k4;
  sys.Derivative(t, t_select, x, &k1, ws);
  sys.Derivative(t + 0.5 * h, t_select, x + half_h * k1, &k2, ws);
  sys.Derivative(t + 0.5 * h, t_select, x + half_h * k2, &k3, ws);
  sys.Derivative(t + h, t_select, x + full_h * k3, &k4, ws);
  *x_next = x + sixth_h * (k1 + Scalar(2) * (k2 + k3) + k4);
}

// Dormand-Prince 5(4): one trial step of size h from (t, x). Writes the fifth-order
// solution to *x_next and returns the scaled RMS norm of the embedded error estimate
// (accept when <= 1), computed on the double values of the state.
template <class System, class State, class Workspace, class Time>
double Dopri5Step(const System& sys, const Time& t, const Time& h, const State& x, State* x_next,
                  Workspace* ws, double rtol, double atol) {
  using S = typename State::Scalar;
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
  State k1, k2, k3, k4, k5, k6, k7;
  const S hh(h);
  sys.Derivative(t, ts, x, &k1, ws);
  sys.Derivative(WithValue(t + h / 5.0, Value(t) + Value(h) / 5.0), ts, x + hh * (S(a21) * k1), &k2,
                 ws);
  sys.Derivative(t + 0.3 * h, ts, x + hh * (S(a31) * k1 + S(a32) * k2), &k3, ws);
  sys.Derivative(t + 0.8 * h, ts, x + hh * (S(a41) * k1 + S(a42) * k2 + S(a43) * k3), &k4, ws);
  sys.Derivative(t + 8.0 / 9.0 * h, ts,
                 x + hh * (S(a51) * k1 + S(a52) * k2 + S(a53) * k3 + S(a54) * k4), &k5, ws);
  sys.Derivative(t + h, ts,
                 x + hh * (S(a61) * k1 + S(a62) * k2 + S(a63) * k3 + S(a64) * k4 + S(a65) * k5),
                 &k6, ws);
  *x_next = x + hh * (S(b1) * k1 + S(b3) * k3 + S(b4) * k4 + S(b5) * k5 + S(b6) * k6);
  sys.Derivative(t + h, ts, *x_next, &k7, ws);
  const State err =
      hh * (S(e1) * k1 + S(e3) * k3 + S(e4) * k4 + S(e5) * k5 + S(e6) * k6 + S(e7) * k7);
  double sum = 0.0;
  const int n = sys.ErrorNormSize();
  for (int i = 0; i < n; ++i) {
    const double scale =
        atol + rtol * std::max(std::abs(Value(x[i])), std::abs(Value((*x_next)[i])));
    const double r = Value(err[i]) / scale;
    sum += r * r;
  }
  const double norm = std::sqrt(sum / static_cast<double>(n));
  return std::isfinite(norm) ? norm : std::numeric_limits<double>::infinity();
}

// Step-size update of an order-5 embedded pair (standard I controller with safety factor).
inline double NextDopri5Step(double h, double error_norm, bool accepted) {
  const double fac = error_norm > 0.0 ? 0.9 * std::pow(error_norm, -0.2) : 5.0;
  return h * std::clamp(fac, 0.2, accepted ? 5.0 : 1.0);
}

}  // namespace tiltopt
