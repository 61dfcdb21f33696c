// Tilt gaits of section 4: fixed angles (4.1), cat trot with instant switch (33), and with
// continuous switch (34), alpha = (-rho, -rho, rho, rho), eqs. (21)-(24); and the general
// periodic gait alpha_i(t) = bias_i + A amplitudes_i w(t / T + phases_i) with a waveform w of
// waveform.h (docs/gaits.md), of which the two cat trots are special cases.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "tiltopt/core/config.h"
#include "tiltopt/core/types.h"
#include "tiltopt/core/waveform.h"

namespace tiltopt {

enum class GaitType { kFixed, kCatTrotInstant, kCatTrotContinuous, kPeriodic };

GaitType ParseGaitType(const std::string& name);  // throws std::invalid_argument

template <class T>
struct Gait {
  GaitType type = GaitType::kFixed;
  Vec4<T> fixed_angles = Vec4<T>::Zero();  // fixed gait: alpha [rad]
  T amplitude = T(0.65);                   // cat trot: rho's amplitude [rad]
  T period = T(2);                         // cat trot: T [s]
  // The periodic gait (GaitConfig documents each):
  WaveformType waveform = WaveformType::kSquare;
  T switch_fraction = T(0.5);
  Harmonics<T> harmonics = Harmonics<T>::Unit(0);
  Vec4<T> bias = Vec4<T>::Zero();
  Vec4<T> amplitudes = Vec4<T>(T(-1), T(-1), T(1), T(1));
  Vec4<T> phases = Vec4<T>::Zero();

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
    g.waveform = ParseWaveformType(c.waveform);
    g.switch_fraction = T(c.switch_fraction);
    g.harmonics = c.harmonics.cast<T>();
    g.bias = c.bias.cast<T>();
    g.amplitudes = c.ResolvedAmplitudes().cast<T>();
    g.phases = c.ResolvedPhases().cast<T>();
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
    if (type == GaitType::kPeriodic) return PeriodicTilt(t, t_select);
    const T rho = Rho(t, t_select);
    Vec4<T> alpha;
    alpha << -rho, -rho, rho, rho;
    return alpha;
  }
  Vec4<T> Tilt(double t) const { return Tilt(t, t); }

  // True in the first half of a period, [nT, nT + T/2] (closed on both ends, as (33)-(34)
  // write it), where rho starts at +amplitude.
  bool InFirstHalf(double t_select) const {
    const double period_value = Shared(period);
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
    const double n = std::floor(t_select / Shared(period));
    const T phase = T(t) - T(n) * period;
    if (first_half) return amplitude - T(4) * amplitude * phase / period;
    return -amplitude + T(4) * amplitude * (phase - T(0.5) * period) / period;
  }

  // alpha_i = bias_i + A amplitudes_i w(t / T + phases_i), each rotor on its own piece.
  template <class Time>
  Vec4<T> PeriodicTilt(const Time& t, double t_select) const {
    const double period_value = Shared(period);
    Vec4<T> alpha;
    for (int i = 0; i < 4; ++i) {
      const T x = T(t) / period + phases[i];
      const double x_select = t_select / period_value + Shared(phases[i]);
      alpha[i] = bias[i] + amplitude * amplitudes[i] *
                               WaveformValue(waveform, switch_fraction, harmonics, x, x_select);
    }
    return alpha;
  }

  // alpha'(t) of the periodic gait on the pieces of t_select (zero on a square wave's
  // plateaus).
  template <class Time>
  Vec4<T> PeriodicTiltRate(const Time& t, double t_select) const {
    const double period_value = Shared(period);
    Vec4<T> rate;
    for (int i = 0; i < 4; ++i) {
      const T x = T(t) / period + phases[i];
      const double x_select = t_select / period_value + Shared(phases[i]);
      rate[i] = amplitude * amplitudes[i] / period *
                WaveformSlope(waveform, switch_fraction, harmonics, x, x_select);
    }
    return rate;
  }

  // alpha'(t) of the schedule on the pieces of t_select: zero where it is piecewise constant
  // (fixed, instant switch, square wave), (-rho', -rho', rho', rho') with rho' = -/+ 4 A / T
  // for (34).
  template <class Time>
  Vec4<T> TiltRate(const Time& t, double t_select) const {
    if (type == GaitType::kPeriodic) return PeriodicTiltRate(t, t_select);
    if (type != GaitType::kCatTrotContinuous) return Vec4<T>::Zero();
    const T rho_rate = (InFirstHalf(t_select) ? T(-4) : T(4)) * amplitude / period;
    return Vec4<T>(-rho_rate, -rho_rate, rho_rate, rho_rate);
  }

  // sup_t max_i |alpha_i'(t)| of the schedule: 0 (fixed), infinite (an instant switch),
  // 4 A / T of (34), and max_i |A amplitudes_i| sup|w'| / T for the periodic gait.
  T MaxTiltRate() const {
    using std::abs;
    constexpr double kInf = std::numeric_limits<double>::infinity();
    switch (type) {
      case GaitType::kFixed:
        return T(0);
      case GaitType::kCatTrotInstant:
        return T(kInf);
      case GaitType::kCatTrotContinuous:
        return T(4) * abs(amplitude) / period;
      case GaitType::kPeriodic:
        break;
    }
    T largest = T(0);
    for (int i = 0; i < 4; ++i) {
      const T a = abs(amplitude * amplitudes[i]);
      if (Shared(a) > Shared(largest)) largest = a;  // the max keeps its derivative
    }
    if (Shared(largest) == 0.0) return T(0);  // a constant schedule, whatever the waveform
    return largest * WaveformMaxAbsSlope(waveform, switch_fraction, harmonics) / period;
  }

  // The first instant strictly after t where the tilt schedule is not smooth (a switch of
  // (33) or a kink of (34): the multiples of T/2; for the periodic gait every rotor's
  // WaveformBreakpoints). +infinity for the fixed gait and the smooth periodic waveforms.
  double NextBreakpoint(double t) const {
    T unused;
    return NextBreakpoint(t, &unused);
  }
  // The same, with the breakpoint also as a T in *value: k T/2 moves with the period (the
  // grid of a run moves with T), a periodic gait's (k + b - phases_i) T also with the phase
  // and, through b, the switch fraction.
  double NextBreakpoint(double t, T* value) const {
    if (type == GaitType::kFixed) {
      *value = T(std::numeric_limits<double>::infinity());
      return std::numeric_limits<double>::infinity();
    }
    if (type == GaitType::kPeriodic) {
      return NextPeriodicBreakpoint(t, value);
    }
    const double half = 0.5 * Shared(period);
    double k = std::floor(t / half) + 1.0;
    // Guard against t sitting a rounding error below a multiple of T/2.
    if (k * half - t <= 1e-12 * std::max(1.0, std::abs(t))) k += 1.0;
    *value = T(k) * (T(0.5) * period);
    return k * half;
  }

 private:
  // The first breakpoint after t of any moving rotor: rotor i's waveform breakpoint b sits at
  // t = (k + b - phases_i) T. Returned as a double and, in *value, as the T (k + b - phases_i)
  // T (b linear in the switch fraction s: its derivative through s is carried). Where
  // candidates coincide (rotors with the same phase: a pattern's pairs, or all four at
  // phase_34 = 0), *value is the mean of the distinct ones, each counted once however many
  // rotors share it: when the parameters part them by less than a merge distance,
  // ClosedLoop::NextBreakpoint steps to the midpoint of the two, so for two distinct ones the
  // grid moves smoothly through the crossing. The mean's value is the double's bit for bit
  // (the differences are exact zeros).
  double NextPeriodicBreakpoint(double t, T* value) const {
    double b[4], db_ds[4];
    const int nb = WaveformBreakpoints(waveform, Shared(switch_fraction), b, db_ds);
    const double p = Shared(period);
    const double guard = 1e-12 * std::max(1.0, std::abs(t));
    double next = std::numeric_limits<double>::infinity();
    double k_of[4][4];
    for (int i = 0; i < 4; ++i) {
      for (int j = 0; j < nb; ++j) {
        const double phase = Shared(phases[i]);
        k_of[i][j] = std::floor(t / p + phase - b[j]) + 1.0;
        if ((k_of[i][j] + b[j] - phase) * p - t <= guard) k_of[i][j] += 1.0;
        if (Shared(amplitude * amplitudes[i]) == 0.0) continue;
        next = std::min(next, (k_of[i][j] + b[j] - phase) * p);
      }
    }
    *value = T(next);
    T distinct[16];
    int groups = 0;
    for (int i = 0; i < 4; ++i) {
      for (int j = 0; j < nb; ++j) {
        if (Shared(amplitude * amplitudes[i]) == 0.0 ||
            (k_of[i][j] + b[j] - Shared(phases[i])) * p != next) {
          continue;
        }
        const T b_j = T(b[j]) + db_ds[j] * (switch_fraction - T(Shared(switch_fraction)));
        const T at = (T(k_of[i][j]) + b_j - phases[i]) * period;
        bool seen = false;
        for (int g = 0; g < groups; ++g) seen = seen || Identical(distinct[g], at);
        if (!seen) distinct[groups++] = at;
      }
    }
    if (groups == 0) return next;
    T offsets = T(0);
    for (int g = 1; g < groups; ++g) offsets = offsets + (distinct[g] - distinct[0]);
    *value = distinct[0] + offsets / T(groups);
    return next;
  }
};

// f(a.p, b.p) for each numeric parameter p of two gaits (type and waveform are not).
template <class A, class B, class F>
void VisitGaitParameters(A& a, B& b, F&& f) {
  f(a.fixed_angles, b.fixed_angles);
  f(a.amplitude, b.amplitude);
  f(a.period, b.period);
  f(a.switch_fraction, b.switch_fraction);
  f(a.harmonics, b.harmonics);
  f(a.bias, b.bias);
  f(a.amplitudes, b.amplitudes);
  f(a.phases, b.phases);
}

// The gait as doubles (Shared) in *out; true when that is the same gait (every parameter
// IsPlain).
template <class T>
bool PlainGait(const Gait<T>& g, Gait<double>* out) {
  out->type = g.type;
  out->waveform = g.waveform;
  bool plain = true;
  VisitGaitParameters(g, *out,
                      [&](const auto& from, auto& to) { plain = PlainCopy(from, &to) && plain; });
  return plain;
}

}  // namespace tiltopt
