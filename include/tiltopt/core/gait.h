// Tilt gaits of section 4: fixed angles (4.1), cat trot with instant switch (33), and with
// continuous switch (34). alpha = (-rho, -rho, rho, rho), eqs. (21)-(24).
#pragma once

#include <cmath>
#include <limits>
#include <string>

#include "tiltopt/core/config.h"
#include "tiltopt/core/types.h"

namespace tiltopt {

enum class GaitType { kFixed, kCatTrotInstant, kCatTrotContinuous };

GaitType ParseGaitType(const std::string& name);  // throws std::invalid_argument

template <class T>
struct Gait {
  GaitType type = GaitType::kFixed;
  Vec4<T> fixed_angles = Vec4<T>::Zero();  // fixed gait: alpha [rad]
  T amplitude = T(0.65);                   // cat trot: rho's amplitude [rad]
  T period = T(2);                         // cat trot: T [s]

  static Gait FromConfig(const GaitConfig& c) {
    Gait g;
    g.type = ParseGaitType(c.type);
    if (c.angles) {
      g.fixed_angles = c.angles->cast<T>();
    } else {
      g.fixed_angles << T(-c.rho), T(-c.rho), T(c.rho), T(c.rho);
    }
    g.amplitude = T(c.amplitude);
    g.period = T(c.period);
    return g;
  }

  bool TimeVarying() const { return type != GaitType::kFixed; }

  // Tilt angles at time t [s]. `t_select` chooses the piece of the piecewise definition:
  // an integrator step over [t0, t1] passes its midpoint, so that every stage of a step
  // uses the same smooth piece, even the stage at a switch instant (which (33) assigns to
  // the left piece). Callers that just sample pass t_select = t. The time may be a T: a run
  // whose steps end at breakpoints that move with the period carries its times as T.
  template <class Time>
  Vec4<T> Tilt(const Time& t, double t_select) const {
    if (type == GaitType::kFixed) return fixed_angles;
    const T rho = Rho(t, t_select);
    Vec4<T> alpha;
    alpha << -rho, -rho, rho, rho;
    return alpha;
  }
  Vec4<T> Tilt(double t) const { return Tilt(t, t); }

  // True in the first half of a period, [nT, nT + T/2] (closed on both ends, as (33)-(34)
  // write it), where rho starts at +amplitude.
  bool InFirstHalf(double t_select) const {
    const double period_value = Value(period);
    const double n = std::floor(t_select / period_value);
    return t_select - n * period_value <= 0.5 * period_value;
  }

  // rho(t) of (33) or (34), with `amplitude` for the paper's 0.65.
  template <class Time>
  T Rho(const Time& t, double t_select) const {
    const bool first_half = InFirstHalf(t_select);
    if (type == GaitType::kCatTrotInstant) return first_half ? amplitude : T(-amplitude);
    // Continuous: a triangle wave, +A at nT, -A at nT + T/2. `phase` is computed in T so
    // that the derivative with respect to the period flows through it.
    const double n = std::floor(t_select / Value(period));
    const T phase = T(t) - T(n) * period;
    if (first_half) return amplitude - T(4) * amplitude * phase / period;
    return -amplitude + T(4) * amplitude * (phase - T(0.5) * period) / period;
  }

  // The first instant strictly after t where the tilt schedule is not smooth (a switch of
  // (33) or a kink of (34)): the multiples of T/2. +infinity for the fixed gait.
  double NextBreakpoint(double t) const {
    T unused;
    return NextBreakpoint(t, &unused);
  }
  // The same, with the breakpoint k T/2 also as a T in *value: its derivative with respect
  // to the period is k/2 (the grid of a run moves with T).
  double NextBreakpoint(double t, T* value) const {
    if (type == GaitType::kFixed) {
      *value = T(std::numeric_limits<double>::infinity());
      return std::numeric_limits<double>::infinity();
    }
    const double half = 0.5 * Value(period);
    double k = std::floor(t / half) + 1.0;
    // Guard against t sitting a rounding error below a multiple of T/2.
    if (k * half - t <= 1e-12 * std::max(1.0, std::abs(t))) k += 1.0;
    *value = T(k) * (T(0.5) * period);
    return k * half;
  }
};

}  // namespace tiltopt
