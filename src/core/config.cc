#include "tiltopt/core/config.h"

#include <cmath>
#include <sstream>
#include <string>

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

void RequireTilt(const char* key, double v, std::vector<ConfigIssue>* out) {
  // A tilt of pi/2 puts a thrust in the arm plane: the vehicle cannot hover, and the
  // decoupler (9)-(11) is undefined.
  if (!std::isfinite(v) || std::abs(v) >= kHalfPi) {
    std::ostringstream s;
    s << "must satisfy |value| < pi/2, got " << v;
    out->push_back({key, s.str()});
  }
}

std::string Number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// An archive (protocol in config.h) that records every non-finite number, so that no key,
// present or future, can carry a NaN or an infinity into a run.
class FiniteChecker {
 public:
  explicit FiniteChecker(std::vector<ConfigIssue>* out) : out_(out) {}
  void Visit(const char* name, double* v, const char* /*doc*/) {
    if (!std::isfinite(*v)) Add(name, "must be a finite number, got " + Number(*v));
  }
  void Visit(const char* /*name*/, int* /*v*/, const char* /*doc*/) {}
  void Visit(const char* /*name*/, bool* /*v*/, const char* /*doc*/) {}
  void Visit(const char* /*name*/, std::string* /*v*/, const char* /*doc*/) {}
  template <int N>
  void Visit(const char* name, Eigen::Matrix<double, N, 1>* v, const char* /*doc*/) {
    for (int i = 0; i < v->size(); ++i) {
      if (!std::isfinite((*v)[i])) {
        Add(name,
            "element [" + std::to_string(i) + "] must be a finite number, got " + Number((*v)[i]));
        return;
      }
    }
  }
  template <int N>
  void Visit(const char* name, std::optional<Eigen::Matrix<double, N, 1>>* v, const char* doc) {
    if (v->has_value()) Visit(name, &**v, doc);
  }
  void VisitChoice(const char* /*name*/, std::string* /*v*/,
                   const std::vector<std::string>& /*choices*/, const char* /*doc*/) {}
  template <class S>
  void VisitStruct(const char* name, S* sub) {
    const std::string saved = prefix_;
    prefix_ = prefix_.empty() ? name : prefix_ + "." + name;
    sub->Serialize(this);
    prefix_ = saved;
  }

 private:
  void Add(const char* name, std::string message) {
    out_->push_back({prefix_.empty() ? name : prefix_ + "." + name, std::move(message)});
  }
  std::vector<ConfigIssue>* out_;
  std::string prefix_;
};

// A run must be bounded: every setting that fixes a least number of steps is checked
// against sim.max_steps before it starts. Each step of rk4 is about sim.step long; dopri5
// never steps past sim.max_step; every half period of a cat trot is a breakpoint that ends
// a step; trajectory rows are at most one per step, and one per output.interval.
void RequireBoundedWork(const Config& c, std::vector<ConfigIssue>* out) {
  const SimConfig& sim = c.sim;
  if (sim.max_steps < 1) {
    out->push_back({"sim.max_steps", "must be at least 1, got " + std::to_string(sim.max_steps)});
    return;
  }
  if (!(sim.duration > 0.0) || !std::isfinite(sim.duration)) return;  // reported already
  const double limit = static_cast<double>(sim.max_steps);
  // `count` things of `what` per `length` seconds.
  const auto check = [&](const char* key, double length, const char* what, double count = 1.0) {
    if (!(length > 0.0)) return;  // reported by its own check
    const double needed = count * sim.duration / length;
    if (needed <= limit) return;
    out->push_back({key,
                    std::string(key) + " (" + Number(length) + " s) over sim.duration (" +
                        Number(sim.duration) + " s) needs " + Number(needed) + " " + what +
                        ", more than sim.max_steps (" + std::to_string(sim.max_steps) +
                        "); increase " + key + " or sim.max_steps, or shorten sim.duration",
                    {"sim.duration", "sim.max_steps"}});
  };
  if (sim.integrator == "dopri5") {
    check("sim.max_step", sim.max_step, "steps at least");
  } else {
    check("sim.step", sim.step, "steps");
  }
  if (c.gait.type != "fixed") check("gait.period", c.gait.period, "gait half periods", 2.0);
  if (c.output.trajectory || c.output.plot) {
    check("output.interval", c.output.interval, "trajectory rows");
  }
}

}  // namespace

std::vector<ConfigIssue> Validate(const Config& c) {
  std::vector<ConfigIssue> out;
  Config copy = c;  // Serialize() is shared with the loaders, hence non-const
  FiniteChecker finite(&out);
  copy.Serialize(&finite);
  if (!out.empty()) return out;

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
  if (!(c.sim.max_attitude > 0.0 && c.sim.max_attitude < kHalfPi)) {
    // The run checks |roll| and |pitch| through R's last row, which needs a bound < pi/2
    // (and no vehicle flies level control beyond it).
    out.push_back(
        {"sim.max_attitude", "must satisfy 0 < value < pi/2, got " + Number(c.sim.max_attitude)});
  }
  RequirePositive("sim.max_position_error", c.sim.max_position_error, &out);
  RequireNonNegative("sim.min_decoupling_margin", c.sim.min_decoupling_margin, &out);
  RequireNonNegative("output.interval", c.output.interval, &out);
  RequireBoundedWork(c, &out);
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
