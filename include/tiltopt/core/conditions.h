// The paper's invertibility condition (20) and Routh-Hurwitz conditions (35)-(40), computed
// from the model's own matrices and the configured gains.
#pragma once

#include <Eigen/Core>
#include <complex>
#include <string>
#include <vector>

#include "tiltopt/core/config.h"

namespace tiltopt {

// Condition (20) evaluated over the tilt angles a gait visits.
struct InvertibilityReport {
  // Normalized determinant of the near-hover decoupling matrix
  // D(alpha) = [I_B^-1 tau(alpha); [0 0 1] F(alpha) / m], scaled so that alpha = 0 gives 4
  // (the leading coefficient of (20)); the cat-trot gives 4 cos^2(rho).
  double min_abs_value = 0.0;    // smallest |value| over the visited range
  double value_at_min = 0.0;     // signed value there
  Eigen::Vector4d alpha_at_min;  // tilt angles where it occurs [rad]
  double rho_at_min = 0.0;       // rho there (cat trots; NaN for explicit angles and periodic)
  bool sign_change = false;      // the value changed sign over the range (crosses zero)
  int samples = 0;
  // min_abs_value / 4 = |det D(alpha)| / |det D(0)|: the run's normalized decoupling margin
  // (sim.min_decoupling_margin) of a level vehicle with equal rotor speeds, where a run
  // starts and hovers, so that `check` and `simulate` judge (20) by the same number.
  double min_normalized = 0.0;
  double margin = 0.0;  // required: min_normalized > margin (sim.min_decoupling_margin)
  bool holds = false;
};

// One Routh-Hurwitz inequality: value > 0 must hold.
struct RouthInequality {
  std::string name;    // e.g. "(38) k1*k2 - k3 > 0"
  double value = 0.0;  // left side minus right side; the margin of the inequality
  bool holds = false;
};

// Closed-loop characteristic polynomial of one axis and its Routh-Hurwitz verdict.
struct AxisStability {
  std::string axis;              // roll, pitch, yaw, altitude, x, y
  Eigen::VectorXd coefficients;  // monic, highest power first: s^n + c1 s^(n-1) + ...
  std::vector<std::complex<double>> poles;
  std::vector<RouthInequality> inequalities;
  bool holds = false;
};

struct CheckReport {
  InvertibilityReport invertibility;
  double max_tilt_rate = 0.0;       // rad/s, sup |alpha_i'| of the gait (infinite: a jump)
  std::vector<AxisStability> axes;  // roll, pitch, yaw, altitude (35)-(38); x, y (39)-(40)
  bool all_hold = false;
};

// sup_t max_i |alpha_i'(t)| of the gait's own schedule [rad/s]: 0 for a fixed gait, 4 A / T
// for (34), infinite where it jumps, any waveform of the periodic gait (Gait::MaxTiltRate).
double GaitMaxTiltRate(const GaitConfig& gait);

// Normalized determinant behind (20) for four tilt angles (see InvertibilityReport).
double InvertibilityValue(const VehicleConfig& vehicle, const Eigen::Vector4d& alpha);

// Routh-Hurwitz for s^3 + k1 s^2 + k2 s + k3 (conditions (35)-(38) per axis).
AxisStability ThirdOrderStability(const std::string& axis, double k1, double k2, double k3);
// Routh-Hurwitz for s^2 + k1 s + k2 (conditions (39)-(40) per axis).
AxisStability SecondOrderStability(const std::string& axis, double k1, double k2);

// Everything `tiltopt check` reports. `samples` tilt values are taken over the gait's range;
// (20) holds when the value keeps its sign and min_normalized > sim.min_decoupling_margin.
CheckReport CheckConditions(const Config& config, int samples = 2001);

}  // namespace tiltopt
