#include "tiltopt/core/config.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "tiltopt/core/gait.h"
#include "tiltopt/core/waveform.h"

namespace tiltopt {
namespace {

constexpr double kHalfPi = 1.5707963267948966;
constexpr double kInfinity = std::numeric_limits<double>::infinity();

void RequirePositive(const std::string& key, double v, std::vector<ConfigIssue>* out) {
  if (!(v > 0.0) || !std::isfinite(v)) {
    std::ostringstream s;
    s << "must be a positive finite number, got " << v;
    out->push_back({key, s.str()});
  }
}

void RequireNonNegative(const std::string& key, double v, std::vector<ConfigIssue>* out) {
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

// An archive (protocol in config.h) that calls check(key, element, value) on every number
// it is walked over (element: the vector index, -1 for a scalar; unset optionals skipped),
// so that a rule on numbers covers every key, present or future, that Serialize() lists.
template <class Check>
class NumberVisitor {
 public:
  NumberVisitor(std::string prefix, Check check) : prefix_(std::move(prefix)), check_(check) {}
  void Visit(const char* name, double* v, const char* /*doc*/) { check_(Key(name), -1, *v); }
  void Visit(const char* name, std::optional<double>* v, const char* doc) {
    if (v->has_value()) Visit(name, &**v, doc);
  }
  void Visit(const char* /*name*/, int* /*v*/, const char* /*doc*/) {}
  void Visit(const char* /*name*/, bool* /*v*/, const char* /*doc*/) {}
  void Visit(const char* /*name*/, std::string* /*v*/, const char* /*doc*/) {}
  template <int N>
  void Visit(const char* name, Eigen::Matrix<double, N, 1>* v, const char* /*doc*/) {
    for (int i = 0; i < v->size(); ++i) {
      if (!check_(Key(name), i, (*v)[i])) return;  // one issue per key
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
    prefix_ = Key(name);
    sub->Serialize(this);
    prefix_ = saved;
  }

 private:
  std::string Key(const char* name) const { return prefix_.empty() ? name : prefix_ + "." + name; }
  std::string prefix_;
  Check check_;
};

template <class S, class Check>
void VisitNumbers(const std::string& prefix, S s, Check check) {  // a copy: Serialize is non-const
  NumberVisitor<Check> visitor(prefix, check);
  s.Serialize(&visitor);
}

// The plant's limits whose default, +infinity, means "no limit" (.inf in YAML).
bool MayBeUnlimited(const std::string& key) {
  return key == "plant.servo.rate_limit" || key == "plant.rotor.max_speed" ||
         key == "plant.rotor.max_acceleration";
}

// Every number finite, so that no key can carry a NaN or an infinity into a run.
void ValidateFinite(const Config& c, std::vector<ConfigIssue>* out) {
  VisitNumbers("", c, [out](const std::string& key, int element, double v) {
    if (std::isfinite(v) || (v == kInfinity && MayBeUnlimited(key))) return true;
    out->push_back({key, (element < 0 ? "" : "element [" + std::to_string(element) + "] ") +
                             "must be a finite number, got " + Number(v)});
    return false;
  });
}

// How many breakpoints (Gait::NextBreakpoint: every rotor's jumps, kinks and ramp ends) a
// periodic gait has per period, counted by walking one period of its schedule (at most 4
// rotors x 4, so the walk stops there even where rounding of a huge phase stalls it); 0 for
// a smooth waveform, and for keys reported elsewhere (an unknown name, a bad period).
int PeriodicBreakpointsPerPeriod(const GaitConfig& g) {
  constexpr int kMost = 16;
  if (!(g.period > 0.0) || !std::isfinite(g.period)) return 0;
  if (!g.ResolvedAmplitudes().allFinite() || !g.ResolvedPhases().allFinite()) return 0;
  Gait<double> gait;
  try {
    gait = Gait<double>::FromConfig(g);
  } catch (const std::invalid_argument&) {
    return 0;
  }
  const double side = 1e-9 * g.period;
  int count = 0;
  for (double t = gait.NextBreakpoint(-side); t < g.period - side && count < kMost;
       t = gait.NextBreakpoint(t)) {
    ++count;
  }
  return count;
}

// A run must be bounded: every setting that fixes a least number of steps is checked
// against sim.max_steps before it starts. Each step of rk4 is about sim.step long; dopri5
// never steps past sim.max_step; every half period of a cat trot is a breakpoint that ends
// a step; trajectory rows are at most one per step, and one per output.interval (and
// Simulate() stops them at output.max_rows).
void RequireBoundedWork(const Config& c, std::vector<ConfigIssue>* out) {
  const SimConfig& sim = c.sim;
  const auto at_least = [out](const char* key, int value, int least) {
    if (value >= least) return true;
    out->push_back(
        {key, "must be at least " + std::to_string(least) + ", got " + std::to_string(value)});
    return false;
  };
  if (!at_least("sim.max_steps", sim.max_steps, 1)) return;
  // Two rows at least: t = 0 and the end.
  if (!at_least("output.max_rows", c.output.max_rows, 2)) return;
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
  if (sim.integrator != "rk4") {
    check("sim.max_step", sim.max_step, "steps at least");
  } else {
    check("sim.step", sim.step, "steps");
  }
  if (c.gait.type == "periodic") {
    // Every breakpoint ends a step.
    const int per_period = PeriodicBreakpointsPerPeriod(c.gait);
    if (per_period > 0) check("gait.period", c.gait.period, "gait breakpoints", per_period);
  } else if (c.gait.type != "fixed") {
    check("gait.period", c.gait.period, "gait half periods", 2.0);
  }
  if (c.output.trajectory || c.output.plot) {
    check("output.interval", c.output.interval, "trajectory rows");
  }
}

// Every controller gain (every number of the gain structs) at most kMaxGainMagnitude in
// magnitude.
void ValidateGainMagnitudes(const ControllerConfig& k, std::vector<ConfigIssue>* out) {
  const auto check = [out](const std::string& key, int /*element*/, double v) {
    if (std::abs(v) <= kMaxGainMagnitude) return true;
    out->push_back({key, "must be at most " + Number(kMaxGainMagnitude) +
                             " in magnitude (larger gains overflow the Routh-Hurwitz and pole "
                             "computations), got " +
                             Number(v)});
    return false;
  };
  VisitNumbers("controller.attitude", k.attitude, check);
  VisitNumbers("controller.altitude", k.altitude, check);
  VisitNumbers("controller.position", k.position, check);
}

// The rule of one vehicle parameter (vehicle.*, and plant.* where set): K_m may be zero,
// everything else must be positive.
void RequireVehicleValue(const std::string& prefix, const char* name, double v,
                         std::vector<ConfigIssue>* out) {
  if (std::strcmp(name, "drag_coefficient") == 0) {
    RequireNonNegative(prefix + name, v, out);
  } else {
    RequirePositive(prefix + name, v, out);
  }
}
void RequireVehicleValue(const std::string& prefix, const char* name,
                         const Eigen::Vector3d& inertia, std::vector<ConfigIssue>* out) {
  const std::string key = prefix + name;
  if (!inertia.allFinite() || !(inertia.array() > 0.0).all()) {
    out->push_back({key, "all three entries must be positive"});
  }
}

void ValidatePlant(const Config& c, std::vector<ConfigIssue>* out) {
  PlantConfig plant = c.plant;  // VisitVehicleFields takes a non-const struct
  VisitVehicleFields(&plant, [&](const char* name, auto* field, const char*) {
    if (field->has_value()) RequireVehicleValue("plant.", name, **field, out);
  });
  const ServoConfig& servo = c.plant.servo;
  RequireNonNegative("plant.servo.time_constant", servo.time_constant, out);
  if (!(servo.rate_limit > 0.0)) {
    out->push_back({"plant.servo.rate_limit", "must be positive (.inf for no limit)"});
  } else if (std::isfinite(servo.rate_limit) && servo.time_constant == 0.0) {
    out->push_back({"plant.servo.rate_limit",
                    "a finite rate limit needs plant.servo.time_constant > 0 (the servo "
                    "angle is then a state; a pure rate limit would chatter)"});
  }
  // RK4's stability interval on the negative real axis is |h lambda| < 2.78; the servo lag
  // has lambda = -1 / time_constant.
  if (servo.time_constant > 0.0 && c.sim.integrator == "rk4" &&
      c.sim.step > 2.5 * servo.time_constant) {
    std::ostringstream s;
    s << "(" << servo.time_constant << " s) is too short for sim.step " << c.sim.step
      << " s with rk4 (the step must stay below 2.5 time constants); use a smaller "
         "sim.step or sim.integrator dopri5";
    out->push_back({"plant.servo.time_constant", s.str()});
  }
  const RotorLimitsConfig& rotor = c.plant.rotor;
  RequireNonNegative("plant.rotor.min_speed", rotor.min_speed, out);
  if (!(rotor.max_speed > rotor.min_speed)) {
    std::ostringstream s;
    s << "(" << rotor.max_speed << " rad/s) must exceed plant.rotor.min_speed (" << rotor.min_speed
      << " rad/s)";
    out->push_back({"plant.rotor.max_speed", s.str()});
  }
  if (!(rotor.max_acceleration > 0.0)) {
    out->push_back({"plant.rotor.max_acceleration", "must be positive (.inf for no limit)"});
  }
  // The run would stop, or be clipped, at once.
  const Eigen::Vector4d speed = c.initial.rotor_speed.cwiseAbs();
  if (!(speed.minCoeff() > rotor.min_speed)) {
    out->push_back({"plant.rotor.min_speed", "must be below every |initial.rotor_speed|"});
  }
  if (speed.maxCoeff() > rotor.max_speed) {
    out->push_back({"plant.rotor.max_speed", "must not be below any |initial.rotor_speed|"});
  }
}

// f(&plant_field, &vehicle_field) for each pair of fields of the same name (only `name`'s
// unless empty).
template <class F>
void ForEachPlantVehiclePair(PlantConfig* p, VehicleConfig* v, const std::string& name, F&& f) {
  VisitVehicleFields(p, [&](const char* field_name, auto* plant, const char*) {
    if (!name.empty() && name != field_name) return;
    WithVehicleField(v, field_name, [&](auto* vehicle) {
      using Plain = std::decay_t<decltype(*vehicle)>;
      using Optional = typename std::decay_t<decltype(*plant)>::value_type;
      if constexpr (std::is_same_v<Plain, Optional>) f(plant, vehicle);
    });
  });
}

// The periodic gait: shape keys in range, and |alpha_i| < pi/2 over the whole waveform.
void ValidatePeriodicGait(const GaitConfig& g, std::vector<ConfigIssue>* out) {
  if (!(g.switch_fraction > 0.0 && g.switch_fraction <= 1.0)) {
    std::ostringstream s;
    s << "must be in (0, 1], got " << g.switch_fraction;
    out->push_back({"gait.switch_fraction", s.str()});
  }
  WaveformType waveform;
  try {
    waveform = ParseWaveformType(g.waveform);
  } catch (const std::invalid_argument& e) {
    out->push_back({"gait.waveform", e.what()});
    return;
  }
  Eigen::Vector4d signs, pattern_phases;
  if (!GaitConfig::Pattern(g.pattern, &signs, &pattern_phases) && !(g.amplitudes && g.phases)) {
    out->push_back({"gait.pattern", "unknown pattern '" + g.pattern + "'"});
    return;
  }
  const Eigen::Vector4d amplitudes = g.ResolvedAmplitudes();
  if (!g.harmonics.allFinite() || !g.bias.allFinite() || !amplitudes.allFinite() ||
      !std::isfinite(g.amplitude)) {
    return;
  }
  const double w_max = WaveformMaxAbs(waveform, g.harmonics);
  for (int i = 0; i < 4; ++i) {
    const double reach = std::abs(g.bias[i]) + std::abs(g.amplitude * amplitudes[i]) * w_max;
    if (reach >= kHalfPi) {
      std::ostringstream s;
      s << "rotor " << i + 1 << " reaches |alpha| = |bias| + |amplitude * amplitudes[" << i
        << "]| * max|w| = " << reach << " >= pi/2 over the waveform";
      out->push_back({std::abs(g.bias[i]) >= kHalfPi ? "gait.bias" : "gait.amplitude", s.str()});
    }
  }
}

struct GaitPattern {
  const char* name;
  double signs[4];
  double phases[4];
};

// Presets of gait.pattern (docs/gaits.md): signs of amplitudes_i and phases_i [periods].
// Arms 1 and 3 lie on the body x axis, 2 and 4 on the y axis ((3), (5)).
constexpr GaitPattern kGaitPatterns[] = {
    {"cat_trot", {-1, -1, 1, 1}, {0, 0, 0, 0}},    // the paper's (21)-(24): 1,2 vs 3,4
    {"pair_14_23", {-1, 1, 1, -1}, {0, 0, 0, 0}},  // adjacent arms 1,4 vs 2,3
    {"pair_13_24", {-1, 1, -1, 1}, {0, 0, 0, 0}},  // opposite arms 1,3 vs 2,4
    {"in_phase", {1, 1, 1, 1}, {0, 0, 0, 0}},      // all four together
    {"wave", {1, 1, 1, 1}, {0, 0.25, 0.5, 0.75}},  // a quarter period from arm to arm
};

}  // namespace

std::vector<std::string> GaitConfig::PatternNames() {
  std::vector<std::string> names;
  for (const GaitPattern& p : kGaitPatterns) names.emplace_back(p.name);
  return names;
}

bool GaitConfig::Pattern(const std::string& name, Eigen::Vector4d* signs, Eigen::Vector4d* phases) {
  for (const GaitPattern& p : kGaitPatterns) {
    if (name != p.name) continue;
    *signs = Eigen::Vector4d(p.signs[0], p.signs[1], p.signs[2], p.signs[3]);
    *phases = Eigen::Vector4d(p.phases[0], p.phases[1], p.phases[2], p.phases[3]);
    return true;
  }
  return false;
}

Eigen::Vector4d GaitConfig::ResolvedAmplitudes() const {
  Eigen::Vector4d signs, pattern_phases;
  if (!Pattern(pattern, &signs, &pattern_phases)) signs.setConstant(NAN);
  return amplitudes ? *amplitudes : signs;
}

Eigen::Vector4d GaitConfig::ResolvedPhases() const {
  Eigen::Vector4d signs, pattern_phases;
  if (!Pattern(pattern, &signs, &pattern_phases)) pattern_phases.setConstant(NAN);
  return phases ? *phases : pattern_phases;
}

void GaitConfig::FillUnset(const std::string& name) {
  if (!amplitudes && (name.empty() || name == "amplitudes")) amplitudes = ResolvedAmplitudes();
  if (!phases && (name.empty() || name == "phases")) phases = ResolvedPhases();
}

bool PlantConfig::OverridesVehicle() const {
  bool any = !center_of_mass.isZero(0.0);
  PlantConfig copy = *this;
  VisitVehicleFields(
      &copy, [&](const char*, auto* field, const char*) { any = any || field->has_value(); });
  return any;
}

bool PlantConfig::IsIdeal() const {
  const PlantConfig ideal;
  return !OverridesVehicle() && servo.time_constant == ideal.servo.time_constant &&
         servo.rate_limit == ideal.servo.rate_limit && rotor.min_speed == ideal.rotor.min_speed &&
         rotor.max_speed == ideal.rotor.max_speed &&
         rotor.max_acceleration == ideal.rotor.max_acceleration;
}

VehicleConfig PlantConfig::Resolve(const VehicleConfig& nominal) const {
  VehicleConfig out = nominal;
  PlantConfig copy = *this;
  ForEachPlantVehiclePair(&copy, &out, "", [](auto* plant, auto* vehicle) {
    if (plant->has_value()) *vehicle = **plant;
  });
  return out;
}

void PlantConfig::FillUnset(const VehicleConfig& nominal, const std::string& name) {
  VehicleConfig copy = nominal;
  ForEachPlantVehiclePair(this, &copy, name, [](auto* plant, auto* vehicle) {
    if (!plant->has_value()) *plant = *vehicle;
  });
}

std::vector<ConfigIssue> Validate(const Config& c) {
  std::vector<ConfigIssue> out;
  ValidateFinite(c, &out);
  if (!out.empty()) return out;

  VehicleConfig vehicle = c.vehicle;
  VisitVehicleFields(&vehicle, [&](const char* name, auto* field, const char*) {
    RequireVehicleValue("vehicle.", name, *field, &out);
  });
  ValidatePlant(c, &out);

  RequireTilt("gait.rho", c.gait.rho, &out);
  if (c.gait.angles) {
    for (int i = 0; i < 4; ++i) RequireTilt("gait.angles", (*c.gait.angles)[i], &out);
  }
  RequireTilt("gait.amplitude", c.gait.amplitude, &out);
  RequirePositive("gait.period", c.gait.period, &out);
  if (c.gait.type == "periodic") ValidatePeriodicGait(c.gait, &out);

  // Gains that violate Routh-Hurwitz are not rejected here: they are simulable (and the
  // paper prints such gains); `tiltopt check` reports them. A gain past kMaxGainMagnitude is
  // not a design but a typo, and the products in (35)-(40) and in the closed-loop
  // polynomials' roots overflow near 1e154 (1e308 gave poles 0, 0, -1e308 and (38) "PASS").
  ValidateGainMagnitudes(c.controller, &out);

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
  RequirePositive("sim.soft_sup_width", c.sim.soft_sup_width, &out);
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
