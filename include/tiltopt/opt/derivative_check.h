// How an AD derivative is compared with a central difference of the same simulation: the
// one rule of `tiltopt gradient-check` and of the sensitivity report's local table.
#pragma once

#include <algorithm>
#include <cmath>

#include "tiltopt/opt/problem.h"

namespace tiltopt::opt {

// The relative rounding noise of a value computed by one simulation, ~100 ulps (seen: the
// decoupling rows of the setpoint and circle flights, whose derivatives with respect to the
// position gains are ~1e-9, differ from their central differences by ~1 ulp of the value
// over h): a central difference over 2h cannot resolve derivatives closer than
// kValueNoise |value| / h.
inline constexpr double kValueNoise = 1e-14;

// The part of |ad - fd| beyond `resolution` (what the central difference resolves), over
// max(|fd|, 1e-8 * scale), scale the largest derivative magnitude of the row: relative where
// the derivative is sizeable, and a derivative that is zero up to rounding (next to others
// 1e8 times larger, or below the differences' resolution) is not blown up into a huge
// relative error. Non-finite inputs give infinity (a failed run is a failed check).
inline double RelativeError(double ad, double fd, double scale, double resolution) {
  if (!std::isfinite(ad) || !std::isfinite(fd) || !std::isfinite(resolution)) return kInfinity;
  const double excess = std::max(0.0, std::abs(ad - fd) - resolution);
  const double denominator = std::max(std::abs(fd), 1e-8 * scale);
  if (denominator == 0.0) return excess == 0.0 ? 0.0 : kInfinity;
  return excess / denominator;
}

}  // namespace tiltopt::opt
