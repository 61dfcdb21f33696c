#include "tiltopt/core/conditions.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>

#include "tiltopt/core/gait.h"
#include "tiltopt/core/vehicle.h"

namespace tiltopt {
namespace {

// det [I_B^-1 tau(alpha); [0 0 1] F(alpha) / m], by Eigen's own 4x4 determinant (not the
// cofactor shortcut the controller uses, so that `check` and the controller stay independent).
double RawHoverDeterminant(const Vehicle<double>& v, const Eigen::Vector4d& alpha) {
  const TiltTrig<double> trig = TiltTrig<double>::Of(alpha);
  return HoverDecouplingMatrix(v, ThrustMatrix(v, trig), TorqueMatrix(v, trig)).determinant();
}

// Roots of a monic polynomial (highest power first) as eigenvalues of its companion matrix.
std::vector<std::complex<double>> MonicRoots(const Eigen::VectorXd& c) {
  const int n = static_cast<int>(c.size()) - 1;
  Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(n, n);
  for (int j = 0; j < n; ++j) companion(0, j) = -c[j + 1] / c[0];
  for (int i = 1; i < n; ++i) companion(i, i - 1) = 1.0;
  Eigen::EigenSolver<Eigen::MatrixXd> es(companion, /*computeEigenvectors=*/false);
  std::vector<std::complex<double>> roots;
  for (int i = 0; i < n; ++i) roots.push_back(es.eigenvalues()[i]);
  std::sort(roots.begin(), roots.end(), [](const auto& a, const auto& b) {
    return a.real() != b.real() ? a.real() > b.real() : a.imag() > b.imag();
  });
  return roots;
}

void Finish(AxisStability* a) {
  a->poles = MonicRoots(a->coefficients);
  a->holds = std::all_of(a->inequalities.begin(), a->inequalities.end(),
                         [](const RouthInequality& i) { return i.holds; });
}

RouthInequality Inequality(const std::string& name, double value) {
  return RouthInequality{name, value, value > 0.0};
}

// The tilt vectors a periodic gait visits: its schedule at `samples` instants over one
// period and at every breakpoint, and at each jump the straight segment between its two sides
// (a real servo sweeps it, as it sweeps rho in [-A, A] in the cat trot's "instant" switch).
std::vector<Eigen::Vector4d> PeriodicVisitedTilts(const Gait<double>& g, int samples) {
  const double p = g.period;
  const int n = std::max(2, samples);
  std::vector<Eigen::Vector4d> out;
  for (int i = 0; i < n; ++i) out.push_back(g.Tilt(p * i / (n - 1)));
  const double side = 1e-9 * p;
  for (double t = g.NextBreakpoint(-side); t < p - side; t = g.NextBreakpoint(t)) {
    const Eigen::Vector4d left = g.Tilt(t, t - side), right = g.Tilt(t, t + side);
    out.push_back(g.Tilt(t));
    if (left == right) continue;
    const int m = std::max(2, n / 8);
    for (int k = 0; k <= m; ++k) out.push_back(left + (right - left) * (double(k) / m));
  }
  return out;
}

}  // namespace

double GaitMaxTiltRate(const GaitConfig& gait) {
  return Gait<double>::FromConfig(gait).MaxTiltRate();
}

double InvertibilityValue(const VehicleConfig& vehicle, const Eigen::Vector4d& alpha) {
  const Vehicle<double> v = Vehicle<double>::FromConfig(vehicle);
  // Scaled so that alpha = 0 gives the leading coefficient 4.000 of (20).
  return 4.0 * RawHoverDeterminant(v, alpha) / RawHoverDeterminant(v, Eigen::Vector4d::Zero());
}

AxisStability ThirdOrderStability(const std::string& axis, double k1, double k2, double k3) {
  // (26)/(27) with reference derivatives zero: e''' + k1 e'' + k2 e' + k3 e = 0. Routh's
  // array of s^3 + k1 s^2 + k2 s + k3 has first column 1, k1, (k1 k2 - k3)/k1, k3.
  AxisStability a;
  a.axis = axis;
  a.coefficients.resize(4);
  a.coefficients << 1.0, k1, k2, k3;
  a.inequalities = {Inequality("(35) k1 > 0", k1), Inequality("(36) k2 > 0", k2),
                    Inequality("(37) k3 > 0", k3), Inequality("(38) k1*k2 - k3 > 0", k1 * k2 - k3)};
  Finish(&a);
  return a;
}

AxisStability SecondOrderStability(const std::string& axis, double k1, double k2) {
  // (28) with perfect attitude tracking: e'' + k1 e' + k2 e = 0.
  AxisStability a;
  a.axis = axis;
  // Filled in place: GCC 12 with AVX warned (-Warray-bounds, a false positive) on the copy
  // of a Vector3d temporary into the dynamic vector.
  a.coefficients.resize(3);
  a.coefficients << 1.0, k1, k2;
  a.inequalities = {Inequality("(39) k1 > 0", k1), Inequality("(40) k2 > 0", k2)};
  Finish(&a);
  return a;
}

CheckReport CheckConditions(const Config& config, int samples) {
  CheckReport report;
  InvertibilityReport& inv = report.invertibility;
  inv.margin = config.sim.min_decoupling_margin;

  const Gait<double> gait = Gait<double>::FromConfig(config.gait);
  // The tilt vectors the gait visits. For both cat trots this is the whole interval
  // rho in [-A, A]: the continuous gait sweeps it, and a real servo sweeps it during an
  // "instant" switch too; likewise for the periodic gait (PeriodicVisitedTilts).
  std::vector<std::pair<double, Eigen::Vector4d>> visited;
  if (gait.type == GaitType::kFixed) {
    visited.emplace_back(
        config.gait.angles ? std::numeric_limits<double>::quiet_NaN() : config.gait.rho,
        gait.fixed_angles);
  } else if (gait.type == GaitType::kPeriodic) {
    for (const Eigen::Vector4d& alpha : PeriodicVisitedTilts(gait, samples)) {
      visited.emplace_back(std::numeric_limits<double>::quiet_NaN(), alpha);
    }
  } else {
    const int n = std::max(2, samples);
    const double a = config.gait.amplitude;
    for (int i = 0; i < n; ++i) {
      const double rho = -a + 2.0 * a * static_cast<double>(i) / static_cast<double>(n - 1);
      visited.emplace_back(rho, Eigen::Vector4d(-rho, -rho, rho, rho));
    }
  }
  inv.samples = static_cast<int>(visited.size());
  inv.min_abs_value = std::numeric_limits<double>::infinity();
  double first_sign = 0.0;
  for (const auto& [rho, alpha] : visited) {
    const double value = InvertibilityValue(config.vehicle, alpha);
    if (first_sign == 0.0 && value != 0.0) first_sign = value > 0 ? 1.0 : -1.0;
    if (value * first_sign < 0.0 || value == 0.0) inv.sign_change = true;
    if (std::abs(value) < inv.min_abs_value) {
      inv.min_abs_value = std::abs(value);
      inv.value_at_min = value;
      inv.alpha_at_min = alpha;
      inv.rho_at_min = rho;
    }
  }
  // InvertibilityValue is 4 at alpha = 0; the run normalizes by the untilted hover (1 there).
  inv.min_normalized = inv.min_abs_value / 4.0;
  inv.holds = !inv.sign_change && inv.min_normalized > inv.margin;
  report.max_tilt_rate = gait.MaxTiltRate();

  const ControllerConfig& k = config.controller;
  const char* names[3] = {"roll", "pitch", "yaw"};
  for (int i = 0; i < 3; ++i) {
    report.axes.push_back(
        ThirdOrderStability(names[i], k.attitude.k1[i], k.attitude.k2[i], k.attitude.k3[i]));
  }
  report.axes.push_back(
      ThirdOrderStability("altitude", k.altitude.k1, k.altitude.k2, k.altitude.k3));
  report.axes.push_back(SecondOrderStability("x", k.position.k1[0], k.position.k2[0]));
  report.axes.push_back(SecondOrderStability("y", k.position.k1[1], k.position.k2[1]));

  report.all_hold = inv.holds && std::all_of(report.axes.begin(), report.axes.end(),
                                             [](const AxisStability& a) { return a.holds; });
  return report;
}

}  // namespace tiltopt
