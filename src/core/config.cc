#include "tiltopt/core/config.h"

#include <cmath>
#include <sstream>

namespace tiltopt {
namespace {

constexpr double kHalfPi = 1.5707963267948966;

void RequirePositive(const char* key, double v, std::vector<ConfigIssue>* out) {
  if (!(v > 0.0) || !std::isfinite(v)) {
    std::ostringstream s;
    s << "must be a positive finite number, got " << v;
    out->push_back({key, s.str()});
  }
}

void RequireNonNegative(const char* key, double v, std::vector<ConfigIssue>* out) {
  if (!(v >= 0.0) || !std::isfinite(v)) {
    std::ostringstream s;
    s << "must be a non-negative finite number, got " << v;
    out->push_back({key, s.str()});
  }
}

template <int N>
void RequireFinite(const char* key, const Eigen::Matrix<double, N, 1>& v,
                   std::vector<ConfigIssue>* out) {
  if (!v.allFinite()) out->push_back({key, "must contain finite numbers only"});
}

void RequireTilt(const char* key, double v, std::vector<ConfigIssue>* out) {
  // A tilt of pi/2 puts a thrust in the arm plane: the vehicle cannot hover, and the
  // decoupler (9)-(11) is undefined.
  if (!std::isfinite(v) || std::abs(v) >= kHalfPi) {
    std::ostringstream s;
    s << "must satisfy |value| < pi/2, got " << v;
    out->push_back({key, s.str()});
  }
}

}  // namespace

std::vector<ConfigIssue> Validate(const Config& c) {
  std::vector<ConfigIssue> out;
  RequirePositive("vehicle.mass", c.vehicle.mass, &out);
  RequirePositive("vehicle.arm_length", c.vehicle.arm_length, &out);
  RequirePositive("vehicle.gravity", c.vehicle.gravity, &out);
  RequirePositive("vehicle.thrust_coefficient", c.vehicle.thrust_coefficient, &out);
  RequireNonNegative("vehicle.drag_coefficient", c.vehicle.drag_coefficient, &out);
  if (!c.vehicle.inertia.allFinite() || !(c.vehicle.inertia.array() > 0.0).all()) {
    out.push_back({"vehicle.inertia", "all three entries must be positive"});
  }

  RequireTilt("gait.rho", c.gait.rho, &out);
  if (c.gait.angles) {
    for (int i = 0; i < 4; ++i) RequireTilt("gait.angles", (*c.gait.angles)[i], &out);
  }
  RequireTilt("gait.amplitude", c.gait.amplitude, &out);
  RequirePositive("gait.period", c.gait.period, &out);

  RequireFinite("controller.attitude.k1", c.controller.attitude.k1, &out);
  RequireFinite("controller.attitude.k2", c.controller.attitude.k2, &out);
  RequireFinite("controller.attitude.k3", c.controller.attitude.k3, &out);
  RequireFinite("controller.position.k1", c.controller.position.k1, &out);
  RequireFinite("controller.position.k2", c.controller.position.k2, &out);
  if (!std::isfinite(c.controller.altitude.k1) || !std::isfinite(c.controller.altitude.k2) ||
      !std::isfinite(c.controller.altitude.k3)) {
    out.push_back({"controller.altitude", "gains must be finite"});
  }
  // Gains that violate Routh-Hurwitz are not rejected here: they are simulable (and the
  // paper prints such gains); `tiltopt check` reports them.

  RequirePositive("reference.circle.radius", c.reference.circle.radius, &out);

  const Eigen::Vector4d& w = c.initial.rotor_speed;
  if (!(w[0] < 0.0 && w[1] > 0.0 && w[2] < 0.0 && w[3] > 0.0)) {
    out.push_back({"initial.rotor_speed",
                   "must have rotors 1 and 3 negative and rotors 2 and 4 positive (eq. (16))"});
  }
  if (std::abs(c.initial.attitude[0]) >= kHalfPi || std::abs(c.initial.attitude[1]) >= kHalfPi) {
    out.push_back({"initial.attitude", "|roll| and |pitch| must be below pi/2"});
  }

  RequirePositive("sim.duration", c.sim.duration, &out);
  RequireNonNegative("sim.settle_time", c.sim.settle_time, &out);
  if (c.sim.settle_time > c.sim.duration) {
    std::ostringstream s;
    s << "(" << c.sim.settle_time << " s) must not exceed sim.duration (" << c.sim.duration
      << " s): the metrics window would be empty; set sim.settle_time as well";
    out.push_back({"sim.settle_time", s.str()});
  }
  RequirePositive("sim.step", c.sim.step, &out);
  RequirePositive("sim.rtol", c.sim.rtol, &out);
  RequirePositive("sim.atol", c.sim.atol, &out);
  RequirePositive("sim.max_step", c.sim.max_step, &out);
  RequirePositive("sim.max_attitude", c.sim.max_attitude, &out);
  RequirePositive("sim.max_position_error", c.sim.max_position_error, &out);
  RequireNonNegative("sim.min_decoupling_margin", c.sim.min_decoupling_margin, &out);
  RequireNonNegative("output.interval", c.output.interval, &out);
  return out;
}

bool IsValid(const Config& config, std::string* why) {
  const std::vector<ConfigIssue> issues = Validate(config);
  if (why) {
    why->clear();
    for (const ConfigIssue& i : issues) *why += i.key + ": " + i.message + "\n";
  }
  return issues.empty();
}

}  // namespace tiltopt
