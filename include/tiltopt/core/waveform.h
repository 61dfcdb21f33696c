// Waveforms w(x) of the periodic gait (gait.type: periodic, docs/gaits.md), x the phase in
// periods. Every waveform starts a period at its top, w(0) = 1 (fourier: whatever its
// coefficients give), so that the paper's gaits are special cases:
//   square         w = +1 on [0, 1/2], -1 on (1/2, 1)                     (33)
//   triangle       w = 1 - 4x on [0, 1/2], -3 + 4x on [1/2, 1]            (34)
//   sine           w = cos(2 pi x)
//   smooth_square  plateaus +1 and -1 joined by C^1 ramps 1 -/+ 2 S(u), S(u) = 3u^2 - 2u^3,
//                  each taking a fraction s of its half period and ending at the square
//                  wave's switch instants 1/2 and 1: s -> 0 is the square wave, s = 1 has
//                  the triangle's extremes and zero crossings (a C^1 triangle)
//   fourier        w = sum_k a_k cos(2 pi k x) + b_k sin(2 pi k x), k = 1..4
// A piecewise waveform picks its piece from a double x_select (an integrator step passes
// its midpoint, see Gait::Tilt) and evaluates that piece at x, a T, so that derivatives
// with respect to the period, phases and switch fraction flow through it.
#pragma once

#include <cmath>
#include <limits>
#include <string>

#include "tiltopt/core/config.h"
#include "tiltopt/core/types.h"

namespace tiltopt {

enum class WaveformType { kSquare, kTriangle, kSine, kSmoothSquare, kFourier };

WaveformType ParseWaveformType(const std::string& name);  // throws std::invalid_argument

template <class T>
using Harmonics = Eigen::Matrix<T, 2 * GaitConfig::kHarmonics, 1>;

namespace waveform_detail {

constexpr double kTwoPi = 6.283185307179586;

// The smoothstep S(u) = 3u^2 - 2u^3 and its slope 6u(1 - u).
template <class T>
T Smoothstep(const T& u) {
  return u * u * (T(3) - T(2) * u);
}
template <class T>
T SmoothstepSlope(const T& u) {
  return T(6) * u * (T(1) - u);
}

// d-th derivative of the fourier series at x (double; d = 0..3), for locating its extrema.
inline double FourierDerivative(const Harmonics<double>& h, double x, int d) {
  double sum = 0.0;
  for (int k = 1; k <= GaitConfig::kHarmonics; ++k) {
    const double omega = kTwoPi * k;
    const double angle = omega * x + 0.25 * kTwoPi * d;  // cos^(d)(y) = cos(y + d pi/2)
    sum += std::pow(omega, d) * (h[2 * k - 2] * std::cos(angle) + h[2 * k - 1] * std::sin(angle));
  }
  return sum;
}

// The x in [0, 1) where |d-th derivative| is largest: the best of 512 samples (spacing far
// below the period 1/4 of the highest harmonic), polished by Newton on the next derivative.
inline double FourierArgMaxAbs(const Harmonics<double>& h, int d) {
  constexpr int kSamples = 512;
  double best_x = 0.0, best = -1.0;
  for (int i = 0; i < kSamples; ++i) {
    const double x = static_cast<double>(i) / kSamples;
    const double v = std::abs(FourierDerivative(h, x, d));
    if (v > best) best = v, best_x = x;
  }
  double x = best_x;
  for (int it = 0; it < 6; ++it) {
    const double curvature = FourierDerivative(h, x, d + 2);
    if (curvature == 0.0) break;
    const double next = x - FourierDerivative(h, x, d + 1) / curvature;
    if (!(std::abs(next - best_x) < 1.0 / kSamples)) break;  // stay in the sampled bracket
    x = next;
  }
  return std::abs(FourierDerivative(h, x, d)) >= best ? x : best_x;
}

}  // namespace waveform_detail

// w(x) on the piece of x_select.
template <class T>
T WaveformValue(WaveformType type, const T& switch_fraction, const Harmonics<T>& harmonics,
                const T& x, double x_select) {
  using std::cos;
  using std::sin;
  using waveform_detail::Smoothstep;
  const double n = std::floor(x_select);
  const double f = x_select - n;  // where in the period, [0, 1)
  const T u = x - T(n);           // the same, as a T
  switch (type) {
    case WaveformType::kSquare:
      return T(f <= 0.5 ? 1.0 : -1.0);
    case WaveformType::kTriangle:
      return f <= 0.5 ? T(1) - T(4) * u : T(-3) + T(4) * u;
    case WaveformType::kSine:
      return cos(T(waveform_detail::kTwoPi) * x);
    case WaveformType::kSmoothSquare: {
      const T h = switch_fraction * T(0.5);  // ramp length [periods]
      const double h_value = Value(h);
      if (f < 0.5 - h_value) return T(1);
      if (f <= 0.5) return T(1) - T(2) * Smoothstep((u - (T(0.5) - h)) / h);
      if (f < 1.0 - h_value) return T(-1);
      return T(-1) + T(2) * Smoothstep((u - (T(1) - h)) / h);
    }
    case WaveformType::kFourier: {
      T sum = T(0);
      for (int k = 1; k <= GaitConfig::kHarmonics; ++k) {
        const T angle = T(waveform_detail::kTwoPi * k) * x;
        sum += harmonics[2 * k - 2] * cos(angle) + harmonics[2 * k - 1] * sin(angle);
      }
      return sum;
    }
  }
  return T(0);
}

// dw/dx on the piece of x_select (zero on the square wave's plateaus; its jumps are not
// slopes: see WaveformMaxAbsSlope).
template <class T>
T WaveformSlope(WaveformType type, const T& switch_fraction, const Harmonics<T>& harmonics,
                const T& x, double x_select) {
  using std::cos;
  using std::sin;
  const double f = x_select - std::floor(x_select);
  const T u = x - T(std::floor(x_select));
  switch (type) {
    case WaveformType::kSquare:
      return T(0);
    case WaveformType::kTriangle:
      return T(f <= 0.5 ? -4.0 : 4.0);
    case WaveformType::kSine:
      return -T(waveform_detail::kTwoPi) * sin(T(waveform_detail::kTwoPi) * x);
    case WaveformType::kSmoothSquare: {
      const T h = switch_fraction * T(0.5);
      const double h_value = Value(h);
      if (f < 0.5 - h_value || (f > 0.5 && f < 1.0 - h_value)) return T(0);
      const T start = f <= 0.5 ? T(0.5) - h : T(1) - h;
      const T slope = T(2) * waveform_detail::SmoothstepSlope((u - start) / h) / h;
      return f <= 0.5 ? -slope : slope;
    }
    case WaveformType::kFourier: {
      T sum = T(0);
      for (int k = 1; k <= GaitConfig::kHarmonics; ++k) {
        const double omega = waveform_detail::kTwoPi * k;
        const T angle = T(omega) * x;
        sum += T(omega) * (harmonics[2 * k - 1] * cos(angle) - harmonics[2 * k - 2] * sin(angle));
      }
      return sum;
    }
  }
  return T(0);
}

// The phases in [0, 1) where w is not infinitely smooth, into out[0..3]; returns how many:
// the square wave's jumps and the triangle's kinks at 0 and 1/2, smooth_square's ramp ends
// (where its curvature jumps) at 1/2 - s/2, 1/2, 1 - s/2 and 0; none for sine and fourier.
// d_ds[j] is d out[j] / d switch_fraction.
inline int WaveformBreakpoints(WaveformType type, double switch_fraction, double out[4],
                               double d_ds[4]) {
  d_ds[0] = d_ds[1] = d_ds[2] = d_ds[3] = 0.0;
  switch (type) {
    case WaveformType::kSquare:
    case WaveformType::kTriangle:
      out[0] = 0.0;
      out[1] = 0.5;
      return 2;
    case WaveformType::kSmoothSquare: {
      out[0] = 0.0;
      out[1] = 0.5;
      // At s = 1 (no plateaus) the ramp ends coincide with 0 and 1/2: listed all the same,
      // so that the coincident breakpoints' mean T (Gait::NextBreakpoint) moves with s as
      // the merged pair does below s = 1.
      out[2] = 0.5 - 0.5 * switch_fraction;
      out[3] = 1.0 - 0.5 * switch_fraction;
      d_ds[2] = d_ds[3] = -0.5;
      return 4;
    }
    case WaveformType::kSine:
    case WaveformType::kFourier:
      return 0;
  }
  return 0;
}

// sup |w'| over a period: infinite for the square wave, 4 (triangle), 2 pi (sine),
// 6 / s (smooth_square: the smoothstep's slope 3/2 at mid-ramp, times 2 / (s/2)); for
// fourier the slope at its located maximum (a T: the derivative of a maximum is the partial
// derivative at the maximizer).
template <class T>
T WaveformMaxAbsSlope(WaveformType type, const T& switch_fraction, const Harmonics<T>& harmonics) {
  using std::abs;
  switch (type) {
    case WaveformType::kSquare:
      return T(std::numeric_limits<double>::infinity());
    case WaveformType::kTriangle:
      return T(4);
    case WaveformType::kSine:
      return T(waveform_detail::kTwoPi);
    case WaveformType::kSmoothSquare:
      return T(6) / switch_fraction;
    case WaveformType::kFourier: {
      const double x = waveform_detail::FourierArgMaxAbs(Values(harmonics), 1);
      return abs(WaveformSlope(type, switch_fraction, harmonics, T(x), x));
    }
  }
  return T(0);
}

// sup |w| over a period: 1 except for fourier.
inline double WaveformMaxAbs(WaveformType type, const Harmonics<double>& harmonics) {
  if (type != WaveformType::kFourier) return 1.0;
  const double x = waveform_detail::FourierArgMaxAbs(harmonics, 0);
  return std::abs(waveform_detail::FourierDerivative(harmonics, x, 0));
}

}  // namespace tiltopt
