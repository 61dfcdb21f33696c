#include "tiltopt/opt/tiltrotor_problem.h"

#include <ceres/jet.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <type_traits>

#include "tiltopt/core/batch.h"
#include "tiltopt/core/conditions.h"
#include "tiltopt/core/plant_batch.h"
#include "tiltopt/core/simulation.h"

namespace tiltopt::opt {
namespace {

// ---- Parameter paths --------------------------------------------------------------------

struct ParsedPath {
  std::string base;  // without the index
  int index = -1;    // -1: the whole field (all entries of a vector)
};

bool ParsePath(const std::string& path, ParsedPath* out) {
  const size_t bracket = path.find('[');
  out->base = path.substr(0, bracket);
  out->index = -1;
  if (bracket == std::string::npos) return true;
  if (path.back() != ']' || path.size() < bracket + 3) return false;
  const std::string digits = path.substr(bracket + 1, path.size() - bracket - 2);
  // No vector has more than 9 entries; longer digit strings would overflow std::stoi.
  if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) {
    return false;
  }
  out->index = std::stoi(digits);
  return true;
}

template <class V>
struct IsOptional : std::false_type {};
template <class V>
struct IsOptional<std::optional<V>> : std::true_type {};

// The double fields of a Config a parameter path names: pointers to each entry it sets.
// "gait.rho" sets the rho of the fixed gait; "gait.angles" needs explicit angles.
std::vector<double*> ConfigFields(Config* c, const ParsedPath& p) {
  auto scalar = [&](double* v) -> std::vector<double*> {
    if (p.index >= 0) return {};  // a scalar takes no index
    return {v};
  };
  auto vec = [&](auto& v) -> std::vector<double*> {
    std::vector<double*> out;
    if (p.index >= static_cast<int>(v.size())) return out;
    for (int i = 0; i < v.size(); ++i) {
      if (p.index < 0 || p.index == i) out.push_back(&v[i]);
    }
    return out;
  };
  auto field = [&](auto* f) -> std::vector<double*> {
    if constexpr (std::is_same_v<std::decay_t<decltype(*f)>, double>) {
      return scalar(f);
    } else {
      return vec(*f);
    }
  };
  ControllerConfig& k = c->controller;
  const std::string& b = p.base;
  std::vector<double*> out;
  bool found = false;
  if (b.rfind("vehicle.", 0) == 0) {
    WithVehicleField(&c->vehicle, b.substr(8), [&](auto* f) {
      found = true;
      out = field(f);
    });
  }
  if (b.rfind("plant.", 0) == 0) {
    // An unset plant key starts from the vehicle's value.
    c->plant.FillUnset(c->vehicle, b.substr(6));
    WithVehicleField(&c->plant, b.substr(6), [&](auto* f) {
      found = true;
      out = field(&**f);
    });
  }
  if (b.rfind("gait.", 0) == 0) {
    // An unset gait.amplitudes or gait.phases starts from the pattern's.
    c->gait.FillUnset(b.substr(5));
    WithGaitField(&c->gait, b.substr(5), [&](auto* f) {
      found = true;
      if constexpr (IsOptional<std::decay_t<decltype(*f)>>::value) {
        out = field(&**f);
      } else {
        out = field(f);
      }
    });
  }
  if (found) return out;
  PlantConfig& plant = c->plant;
  if (b == "plant.center_of_mass") return vec(plant.center_of_mass);
  if (b == "plant.servo.time_constant") return scalar(&plant.servo.time_constant);
  if (b == "plant.servo.rate_limit") return scalar(&plant.servo.rate_limit);
  if (b == "plant.rotor.min_speed") return scalar(&plant.rotor.min_speed);
  if (b == "plant.rotor.max_speed") return scalar(&plant.rotor.max_speed);
  if (b == "plant.rotor.max_acceleration") return scalar(&plant.rotor.max_acceleration);
  if (b == "gait.rho") return scalar(&c->gait.rho);
  if (b == "gait.angles") {
    if (!c->gait.angles) {
      const double r = c->gait.rho;
      c->gait.angles = Eigen::Vector4d(-r, -r, r, r);
    }
    return vec(*c->gait.angles);
  }
  if (b == "controller.yaw_reference") return scalar(&k.yaw_reference);
  if (b == "controller.attitude.k1") return vec(k.attitude.k1);
  if (b == "controller.attitude.k2") return vec(k.attitude.k2);
  if (b == "controller.attitude.k3") return vec(k.attitude.k3);
  if (b == "controller.altitude.k1") return scalar(&k.altitude.k1);
  if (b == "controller.altitude.k2") return scalar(&k.altitude.k2);
  if (b == "controller.altitude.k3") return scalar(&k.altitude.k3);
  if (b == "controller.position.k1") return vec(k.position.k1);
  if (b == "controller.position.k2") return vec(k.position.k2);
  return {};
}

// The same fields in the templated model, with the factor by which each depends on the
// parameter (the fixed gait's alpha = (-rho, -rho, rho, rho) carries signs). A vehicle key
// also reaches the plant's field where the config leaves that plant key unset (the plant
// then has the vehicle's value, and must follow it).
template <class T>
std::vector<std::pair<T*, double>> ModelFields(Vehicle<T>* v, Plant<T>* plant, Gait<T>* g,
                                               ControllerParams<T>* k, const ParsedPath& p,
                                               const Config& c) {
  using Out = std::vector<std::pair<T*, double>>;
  auto scalar = [&](T* f) -> Out { return {{f, 1.0}}; };
  auto vec = [&](auto& f) -> Out {
    Out out;
    for (int i = 0; i < f.size(); ++i) {
      if (p.index < 0 || p.index == i) out.push_back({&f[i], 1.0});
    }
    return out;
  };
  auto field = [&](auto* f) -> Out {
    if constexpr (std::is_same_v<std::decay_t<decltype(*f)>, T>) {
      return scalar(f);
    } else {
      return vec(*f);
    }
  };
  const bool explicit_angles = c.gait.angles.has_value();
  const std::string& b = p.base;
  Out out;
  if (b.rfind("vehicle.", 0) == 0) {
    const std::string name = b.substr(8);
    WithVehicleField(v, name, [&](auto* f) { out = field(f); });
    bool plant_set = false;
    PlantConfig plant_config = c.plant;
    WithVehicleField(&plant_config, name, [&](auto* f) { plant_set = f->has_value(); });
    if (plant->separate_body && !plant_set) {
      WithVehicleField(&plant->body, name, [&](auto* f) {
        const Out more = field(f);
        out.insert(out.end(), more.begin(), more.end());
      });
    }
    return out;
  }
  if (b.rfind("plant.", 0) == 0) {
    WithVehicleField(&plant->body, b.substr(6), [&](auto* f) { out = field(f); });
    if (!out.empty()) return out;
  }
  if (b.rfind("gait.", 0) == 0) {
    WithGaitField(g, b.substr(5), [&](auto* f) { out = field(f); });
    if (!out.empty()) return out;
  }
  if (b == "plant.center_of_mass") return vec(plant->center_of_mass);
  if (b == "plant.servo.time_constant") return scalar(&plant->servo_time_constant);
  if (b == "plant.servo.rate_limit") return scalar(&plant->servo_rate_limit);
  if (b == "plant.rotor.max_speed") return scalar(&plant->rotor_max_speed);
  if (b == "plant.rotor.max_acceleration") return scalar(&plant->rotor_max_acceleration);
  if (b == "plant.rotor.min_speed") return {};  // a fault threshold: by differences
  if (b == "gait.rho") {
    if (explicit_angles) return {};  // explicit angles override rho
    return {{&g->fixed_angles[0], -1.0},
            {&g->fixed_angles[1], -1.0},
            {&g->fixed_angles[2], 1.0},
            {&g->fixed_angles[3], 1.0}};
  }
  if (b == "gait.angles") return vec(g->fixed_angles);
  if (b == "controller.yaw_reference") return {};  // enters through sin/cos: by differences
  if (b == "controller.attitude.k1") return vec(k->attitude_k1);
  if (b == "controller.attitude.k2") return vec(k->attitude_k2);
  if (b == "controller.attitude.k3") return vec(k->attitude_k3);
  if (b == "controller.altitude.k1") return scalar(&k->altitude_k1);
  if (b == "controller.altitude.k2") return scalar(&k->altitude_k2);
  if (b == "controller.altitude.k3") return scalar(&k->altitude_k3);
  if (b == "controller.position.k1") return vec(k->position_k1);
  if (b == "controller.position.k2") return vec(k->position_k2);
  return {};
}

// ---- Metrics ----------------------------------------------------------------------------

const char* const kMetrics[] = {"sup_error",
                                "soft_sup_error",
                                "ise",
                                "iae",
                                "effort",
                                "final_error",
                                "max_rotor_speed",
                                "max_attitude",
                                "max_tilt_rate",
                                "max_rotor_acceleration",
                                "rotor_saturation_time"};

// A metric of a run, as T where the run loop keeps it as T.
template <class T>
T MetricOf(const RunResult<T>& r, const std::string& m) {
  using std::sqrt;
  if (m == "sup_error") return r.sup_error;
  if (m == "soft_sup_error") return r.soft_sup_error;
  if (m == "ise") return r.ise;
  if (m == "iae") return r.iae;
  if (m == "effort") return r.effort;
  if (m == "final_error") return sqrt(r.final_error.squaredNorm() + T(1e-300));
  if (m == "max_rotor_speed") return r.max_rotor_speed_value;
  if (m == "max_tilt_rate") return r.max_tilt_rate_value;
  if (m == "max_rotor_acceleration") return r.max_rotor_acceleration_value;
  // The time an indicator is on: AD sees no dependence (the switching instants move).
  if (m == "rotor_saturation_time") return T(Value(r.rotor_saturation_time));
  return T(r.max_attitude);  // max_attitude: value only
}

// How the smooth run-health rows of one scenario are formed (see ConstraintSpec::run_ok).
struct HealthSettings {
  bool enabled = false;
  double min_decoupling_margin = 0.05;
  double rotor_speed_floor = 0.0;  // |varpi| at which the run fails [rad/s]
  double rotor_speed_margin = 30.0;
  double rotor_speed_scale = 1.0;      // normalization [rad/s]: the nominal hover speed
  std::optional<double> max_attitude;  // bound on |roll|, |pitch| [rad]: the swing row
  double smoothing = 2e-3;
};

// Everything Evaluate() needs from the simulation of one scenario on one plant, as T.
template <class T>
struct ScenarioOutcome {
  bool ok = false;
  double t_end = 0.0, duration = 1.0;
  std::map<std::string, T> metrics;
  T min_margin = T(0);
  T max_rotor_speed = T(0);
  T decoupling_health = T(0), rotor_health = T(0);  // the smooth rows (>= 0: healthy)
  T attitude_health = T(0);                         // with HealthSettings::max_attitude
  std::string status;
};

// The smooth run-health rows: a soft minimum over the step ends of the decoupling margin
// and of each rotor's speed above the floor, normalized; a failed run adds its last state
// (the rotor through the floor) and its smallest margin (a singular matrix) to the soft
// minimum, and an offset 1 + (1 - t_end / duration) that grows with how early it failed.
// With a max_attitude bound, a third row: the soft minimum of max_attitude - |roll| and
// max_attitude - |pitch| over the step ends (both signs of each angle enter, so no |.| kink),
// in radians, the failed run's last attitude included. The tracker is the run's observer.
template <class T>
class HealthTracker {
 public:
  HealthTracker(const ClosedLoop<T>& model, const HealthSettings& h)
      : model_(model),
        h_(h),
        decoupling_(1.0 / h.smoothing),
        rotor_(1.0 / (h.smoothing * h.rotor_speed_scale)),
        attitude_(1.0 / h.smoothing) {}

  // t as a T: the step end moves with the gait period, and the margin with it. The margin
  // at (t, x) is a by-product of the right-hand side there: an rk4 step from x hands its
  // first stage's margin to StepStart; a point no step starts from (adaptive, the last)
  // gets an evaluation of its own when the next point comes or the run ends, so the soft
  // minimum sees the same margins in the same order either way.
  void operator()(const T& t, const ClosedLoopState<T>& x) {
    AddPendingMargin();
    pending_ = true;
    last_t_ = t;
    last_x_ = x;
    AddRotors(x);
    AddAttitude(x);
  }
  void StepStart(const T& decoupling_margin) {
    if (!pending_) return;  // (a step from a state already counted: none today)
    decoupling_.Add(decoupling_margin);
    pending_ = false;
  }

  void Finish(const RunResult<T>& r, double duration, ScenarioOutcome<T>* out) {
    AddPendingMargin();
    const bool ok = r.status == RunStatus::kOk;
    if (!ok) {
      AddRotors(r.final_state);
      AddAttitude(r.final_state);
      if (std::isfinite(Value(r.min_decoupling_margin_value))) {
        decoupling_.Add(r.min_decoupling_margin_value);
      }
    }
    const double offset = ok ? 0.0 : 1.0 + (1.0 - r.t_end / duration);
    out->decoupling_health = decoupling_.Result() - T(h_.min_decoupling_margin + offset);
    out->rotor_health =
        (rotor_.Result() - T(h_.rotor_speed_floor + h_.rotor_speed_margin)) / h_.rotor_speed_scale -
        T(offset);
    if (h_.max_attitude) out->attitude_health = attitude_.Result() - T(offset);
  }

 private:
  void AddPendingMargin() {
    if (!pending_) return;
    model_.Derivative(last_t_, Value(last_t_), last_x_, &xdot_, &ws_);
    decoupling_.Add(ws_.decoupling_margin);
    pending_ = false;
  }

  void AddRotors(const ClosedLoopState<T>& x) {
    // Eq. (16) needs varpi_1,3 < 0 and varpi_2,4 > 0: the signed speed is the distance
    // from zero in the rotor's own direction.
    for (int i = 0; i < 4; ++i) {
      rotor_.Add((i % 2 == 0 ? -1.0 : 1.0) * x[StateIndex::kRotorSpeed + i]);
    }
  }

  // Roll and pitch by EulerFromRotation's atan2 forms, not the hot path's
  // RollPitchFromRotation: a failed run's last state may lie past sim.max_attitude, even
  // past pi/2, where that function's atan and asin forms no longer equal them.
  void AddAttitude(const ClosedLoopState<T>& x) {
    if (!h_.max_attitude) return;
    const Vec4<T> q = x.template segment<4>(StateIndex::kQuaternion);
    const Vec3<T> rpy = EulerFromRotation(RotationFromQuaternion<T>(q));
    for (int k = 0; k < 2; ++k) {
      attitude_.Add(T(*h_.max_attitude) - rpy[k]);
      attitude_.Add(T(*h_.max_attitude) + rpy[k]);
    }
  }

  const ClosedLoop<T>& model_;
  HealthSettings h_;
  SoftMin<T> decoupling_, rotor_, attitude_;
  bool pending_ = false;  // (last_t_, last_x_) observed, its margin not yet added
  T last_t_ = T(0);
  ClosedLoopState<T> last_x_;
  ClosedLoopWorkspace<T> ws_;
  ClosedLoopState<T> xdot_;
};

// The outcome of a scenario's run r, but the health rows (HealthTracker::Finish).
template <class T>
ScenarioOutcome<T> OutcomeOf(const RunResult<T>& r, const Config& c,
                             const std::vector<std::string>& metric_names) {
  ScenarioOutcome<T> out;
  out.ok = r.status == RunStatus::kOk;
  out.status = RunStatusName(r.status);
  out.t_end = r.t_end;
  out.duration = c.sim.duration;
  for (const std::string& m : metric_names) out.metrics[m] = MetricOf(r, m);
  out.min_margin = r.min_decoupling_margin_value;
  out.max_rotor_speed = r.max_rotor_speed_value;
  return out;
}

template <class T>
ScenarioOutcome<T> RunScenario(const ClosedLoop<T>& model, const Config& c,
                               const std::vector<std::string>& metric_names,
                               const HealthSettings& health, const std::atomic<bool>* stop) {
  RunOptions options = RunOptions::FromConfig(c.sim);
  options.stop = stop;
  const ClosedLoopState<T> x0 = model.InitialState(c.initial);
  if (!health.enabled) {
    return OutcomeOf(RunClosedLoop(model, x0, options, [](const T&, const ClosedLoopState<T>&) {}),
                     c, metric_names);
  }
  HealthTracker<T> tracker(model, health);
  const RunResult<T> r = RunClosedLoop(model, x0, options, tracker);
  ScenarioOutcome<T> out = OutcomeOf(r, c, metric_names);
  tracker.Finish(r, c.sim.duration, &out);
  return out;
}

}  // namespace

std::vector<std::string> ProblemMetricNames() {
  return std::vector<std::string>(std::begin(kMetrics), std::end(kMetrics));
}

bool SetConfigParameter(Config* config, const std::string& path, double value) {
  ParsedPath p;
  if (!ParsePath(path, &p)) return false;
  const std::vector<double*> fields = ConfigFields(config, p);
  for (double* f : fields) *f = value;
  return !fields.empty();
}

bool ConfigParameter(const Config& config, const std::string& path, double* value) {
  ParsedPath p;
  if (!ParsePath(path, &p)) return false;
  Config copy = config;
  const std::vector<double*> fields = ConfigFields(&copy, p);
  if (fields.empty()) return false;
  *value = *fields.front();
  return true;
}

namespace {

// The base path of a parameter or distribution key ("vehicle.inertia" of
// "vehicle.inertia[1]").
std::string BasePath(const std::string& path) { return path.substr(0, path.find('[')); }

// Two paths that may write the same config value.
bool PathsOverlap(const std::string& a, const std::string& b) {
  if (a == b) return true;
  return BasePath(a) == BasePath(b) &&
         (a.find('[') == std::string::npos || b.find('[') == std::string::npos);
}

// The nominal values of the distributions' keys in a scenario config.
std::vector<double> NominalValues(const UncertaintySpec& u, const Config& c) {
  std::vector<double> nominal;
  for (const Distribution& d : u.distributions) {
    double v = 0.0;
    ConfigParameter(c, d.key, &v);
    nominal.push_back(v);
  }
  return nominal;
}

void ValidateUncertainty(const ProblemSpec& spec, std::vector<std::string>* out) {
  const UncertaintySpec& u = spec.uncertainty;
  if (u.samples < 0) out->push_back("uncertainty.samples: must not be negative");
  for (size_t k = 0; k < u.distributions.size(); ++k) {
    const Distribution& d = u.distributions[k];
    Config probe = spec.scenarios.empty() ? Config{} : spec.scenarios[0].config;
    double v = 0.0;
    ParsedPath parsed;
    if (!ConfigParameter(probe, d.key, &v) || !ParsePath(d.key, &parsed)) {
      out->push_back("uncertainty.distributions: '" + d.key + "' is not a numeric config key");
    } else if (ConfigFields(&probe, parsed).size() != 1) {
      // One draw for a whole vector would give every entry the first entry's value.
      out->push_back("uncertainty.distributions: '" + d.key +
                     "' names a vector; give one entry per distribution, e.g. '" + d.key + "[0]'");
    }
    for (size_t j = 0; j < k; ++j) {
      if (PathsOverlap(u.distributions[j].key, d.key)) {
        out->push_back("uncertainty.distributions: '" + d.key + "' is given twice");
      }
    }
    for (const ParameterSpec& p : spec.parameters) {
      for (const std::string& path : p.paths) {
        if (PathsOverlap(path, d.key)) {
          out->push_back("uncertainty.distributions: '" + d.key + "' is also the free parameter '" +
                         path + "'");
        }
      }
    }
  }
  if (!out->empty()) return;
  for (const ScenarioSpec& s : spec.scenarios) {
    const std::vector<double> nominal = NominalValues(u, s.config);
    for (int i = 1; i <= u.samples; ++i) {
      const std::vector<double> v = DrawSample(u.distributions, nominal, u.seed, i);
      for (size_t k = 0; k < v.size(); ++k) {
        if (std::isnan(v[k])) {
          out->push_back("uncertainty.distributions: '" + u.distributions[k].key + "=" +
                         u.distributions[k].spec +
                         "' draws no positive value in 1000 tries (sample " + std::to_string(i) +
                         ")");
          return;
        }
      }
    }
  }
}

// soft_sup_error is a smooth function of the parameters on rk4's fixed grid only: adaptive
// step ends move with the parameters in jumps (its error control's choices).
void ValidateSoftSup(const ProblemSpec& spec, std::vector<std::string>* out) {
  const bool in_objective =
      std::any_of(spec.objective.begin(), spec.objective.end(),
                  [](const ObjectiveTerm& t) { return t.metric == "soft_sup_error"; });
  const bool in_bounds =
      std::any_of(spec.constraints.metric_bounds.begin(), spec.constraints.metric_bounds.end(),
                  [](const MetricBound& b) { return b.metric == "soft_sup_error"; });
  if (!in_objective && !in_bounds) return;
  for (const ScenarioSpec& s : spec.scenarios) {
    if (s.config.sim.integrator != "rk4") {
      out->push_back(std::string(in_objective ? "objective" : "constraints.metric_bounds") +
                     ": soft_sup_error needs sim.integrator: rk4, scenario '" + s.name + "' has " +
                     s.config.sim.integrator +
                     " (a smooth maximum over a fixed grid of step ends; adaptive ones move with "
                     "the parameters)");
    }
  }
}

}  // namespace

std::vector<std::string> ValidateProblemSpec(const ProblemSpec& spec) {
  std::vector<std::string> out;
  if (spec.scenarios.empty()) out.push_back("scenarios: at least one scenario is needed");
  if (spec.parameters.empty()) out.push_back("parameters: at least one parameter is needed");
  if (spec.objective.empty()) out.push_back("objective: at least one term is needed");
  const std::vector<std::string> metrics = ProblemMetricNames();
  auto known_metric = [&](const std::string& m) {
    return std::find(metrics.begin(), metrics.end(), m) != metrics.end();
  };
  for (const ParameterSpec& p : spec.parameters) {
    const std::string name = p.name.empty() && !p.paths.empty() ? p.paths[0] : p.name;
    if (p.paths.empty()) out.push_back("parameter '" + name + "': no path");
    for (const std::string& path : p.paths) {
      Config probe = spec.scenarios.empty() ? Config{} : spec.scenarios[0].config;
      if (!SetConfigParameter(&probe, path, p.initial)) {
        out.push_back("parameter '" + name + "': '" + path +
                      "' is not a numeric vehicle, plant, gait or controller key");
      }
    }
    if (!(p.lower < p.upper)) {
      out.push_back("parameter '" + name + "': empty bounds (lower must be below upper)");
    } else if (!(p.initial >= p.lower && p.initial <= p.upper)) {
      std::ostringstream s;
      s << "parameter '" << name << "': initial value " << p.initial << " outside [" << p.lower
        << ", " << p.upper << "]";
      out.push_back(s.str());
    }
    if (p.log_scale && !(p.lower > 0.0)) {
      out.push_back("parameter '" + name + "': log scaling needs a positive lower bound");
    }
  }
  for (const ObjectiveTerm& t : spec.objective) {
    if (!known_metric(t.metric)) out.push_back("objective: unknown metric '" + t.metric + "'");
  }
  for (const MetricBound& b : spec.constraints.metric_bounds) {
    if (!known_metric(b.metric)) out.push_back("metric_bounds: unknown metric '" + b.metric + "'");
    if (!b.scenario.empty() &&
        std::none_of(spec.scenarios.begin(), spec.scenarios.end(),
                     [&](const ScenarioSpec& s) { return s.name == b.scenario; })) {
      out.push_back("metric_bounds: unknown scenario '" + b.scenario + "'");
    }
  }
  if (spec.gradient != "ad" && spec.gradient != "finite_difference") {
    out.push_back("gradient: '" + spec.gradient + "' is not ad or finite_difference");
  }
  for (const ScenarioSpec& s : spec.scenarios) {
    std::string why;
    if (!IsValid(s.config, &why)) out.push_back("scenario '" + s.name + "': " + why);
  }
  ValidateSoftSup(spec, &out);
  const ConstraintSpec& c = spec.constraints;
  if (!(c.smoothing > 0.0)) out.push_back("constraints.run_ok.smoothing: must be positive");
  if (c.max_attitude &&
      !(*c.max_attitude > 0.0 && *c.max_attitude < ConstraintSpec::kMaxAttitudeLimit)) {
    out.push_back("constraints.run_ok.max_attitude: must satisfy 0 < value < pi/2");
  }
  if (c.min_damping && !(*c.min_damping >= 0.0 && *c.min_damping <= 1.0)) {
    out.push_back("constraints.poles.min_damping: must lie in [0, 1]");
  }
  for (size_t i = 0; i < c.pole_axes.size(); ++i) {
    const std::string& axis = c.pole_axes[i];
    if (std::find(std::begin(kStabilityAxes), std::end(kStabilityAxes), axis) ==
        std::end(kStabilityAxes)) {
      out.push_back("constraints.poles.axes: unknown axis '" + axis +
                    "' (roll, pitch, yaw, altitude, x, y)");
    } else if (std::find(c.pole_axes.begin(), c.pole_axes.begin() + i, axis) !=
               c.pole_axes.begin() + i) {
      out.push_back("constraints.poles.axes: '" + axis + "' twice");
    }
  }
  if (out.empty()) ValidateUncertainty(spec, &out);
  return out;
}

// ---- TiltrotorProblem -------------------------------------------------------------------

namespace {

// Whether the pole rows cover axis a (index into kStabilityAxes).
bool CoversPoleAxis(const ConstraintSpec& c, int a) {
  return c.pole_axes.empty() ||
         std::find(c.pole_axes.begin(), c.pole_axes.end(), kStabilityAxes[a]) != c.pole_axes.end();
}

}  // namespace

TiltrotorProblem::TiltrotorProblem(ProblemSpec spec) : spec_(std::move(spec)) {
  for (ParameterSpec& p : spec_.parameters) {
    if (p.name.empty() && !p.paths.empty()) p.name = p.paths[0];
  }
  // Order: per scenario run health, rotor speed, tilt rate, metric bounds; then (20) per
  // scenario; then Routh on the first scenario's gains.
  const ConstraintSpec& c = spec_.constraints;
  for (const ScenarioSpec& s : spec_.scenarios) {
    if (c.run_ok) {
      constraint_names_.push_back("decoupling_margin[" + s.name + "]");
      constraint_names_.push_back("rotor_speed_margin[" + s.name + "]");
      if (c.max_attitude) constraint_names_.push_back("attitude_margin[" + s.name + "]");
    }
    if (c.max_rotor_speed) constraint_names_.push_back("max_rotor_speed[" + s.name + "]");
    for (const MetricBound& b : c.metric_bounds) {
      if (b.scenario.empty() || b.scenario == s.name) {
        constraint_names_.push_back(b.metric + "_bound[" + s.name + "]");
      }
    }
  }
  for (const ScenarioSpec& s : spec_.scenarios) {
    if (c.max_tilt_rate) constraint_names_.push_back("max_tilt_rate[" + s.name + "]");
    if (c.invertibility) constraint_names_.push_back("invertibility(20)[" + s.name + "]");
  }
  if (c.routh) {
    for (int a = 0; a < 6; ++a) {
      const int n = a < 4 ? 4 : 2;
      const char* names3[4] = {"(35)", "(36)", "(37)", "(38)"};
      const char* names2[2] = {"(39)", "(40)"};
      for (int i = 0; i < n; ++i) {
        constraint_names_.push_back(std::string("routh") + (a < 4 ? names3[i] : names2[i]) + "[" +
                                    kStabilityAxes[a] + "]");
      }
    }
  }
  for (int a = 0; a < 6; ++a) {
    if (!CoversPoleAxis(c, a)) continue;
    if (c.max_real_part)
      constraint_names_.push_back(std::string("pole_real[") + kStabilityAxes[a] + "]");
    if (c.min_damping)
      constraint_names_.push_back(std::string("pole_damping[") + kStabilityAxes[a] + "]");
  }
  // Common random numbers: the sampled plants are drawn once, here, and every evaluation
  // simulates the same ones.
  const UncertaintySpec& u = spec_.uncertainty;
  for (const ScenarioSpec& s : spec_.scenarios) {
    const std::vector<double> nominal = NominalValues(u, s.config);
    std::vector<std::vector<double>> draws;
    for (int i = 1; i <= u.samples; ++i)
      draws.push_back(DrawSample(u.distributions, nominal, u.seed, i));
    sample_values_.push_back(std::move(draws));
  }
}

int TiltrotorProblem::num_variables() const { return static_cast<int>(spec_.parameters.size()); }
int TiltrotorProblem::num_constraints() const { return static_cast<int>(constraint_names_.size()); }
std::vector<std::string> TiltrotorProblem::variable_names() const {
  std::vector<std::string> out;
  for (const ParameterSpec& p : spec_.parameters) out.push_back(p.name);
  return out;
}
std::vector<std::string> TiltrotorProblem::constraint_names() const { return constraint_names_; }

Eigen::VectorXd TiltrotorProblem::lower_bounds() const {
  Eigen::VectorXd v(num_variables());
  for (int i = 0; i < num_variables(); ++i) v[i] = spec_.parameters[i].lower;
  return SolverPoint(v);
}
Eigen::VectorXd TiltrotorProblem::upper_bounds() const {
  Eigen::VectorXd v(num_variables());
  for (int i = 0; i < num_variables(); ++i) v[i] = spec_.parameters[i].upper;
  return SolverPoint(v);
}
Eigen::VectorXd TiltrotorProblem::constraint_lower_bounds() const {
  return Eigen::VectorXd::Zero(num_constraints());  // every constraint reads g >= 0
}
Eigen::VectorXd TiltrotorProblem::constraint_upper_bounds() const {
  return Eigen::VectorXd::Constant(num_constraints(), kInfinity);
}
Eigen::VectorXd TiltrotorProblem::initial_point() const {
  Eigen::VectorXd v(num_variables());
  for (int i = 0; i < num_variables(); ++i) v[i] = spec_.parameters[i].initial;
  return SolverPoint(v);
}

Eigen::VectorXd TiltrotorProblem::ParameterValues(const Eigen::VectorXd& x) const {
  Eigen::VectorXd v = x;
  for (int i = 0; i < num_variables(); ++i) {
    if (spec_.parameters[i].log_scale) v[i] = std::exp(x[i]);
  }
  return v;
}

Eigen::VectorXd TiltrotorProblem::SolverPoint(const Eigen::VectorXd& values) const {
  Eigen::VectorXd x = values;
  for (int i = 0; i < num_variables(); ++i) {
    if (spec_.parameters[i].log_scale) x[i] = std::log(values[i]);
  }
  return x;
}

std::vector<Config> TiltrotorProblem::ConfigsAt(const Eigen::VectorXd& x) const {
  const Eigen::VectorXd v = ParameterValues(x);
  std::vector<Config> out;
  for (const ScenarioSpec& s : spec_.scenarios) {
    Config c = s.config;
    for (int i = 0; i < num_variables(); ++i) {
      for (const std::string& path : spec_.parameters[i].paths) SetConfigParameter(&c, path, v[i]);
    }
    out.push_back(c);
  }
  return out;
}

std::vector<RunSummary> TiltrotorProblem::SimulateAt(const Eigen::VectorXd& x) const {
  std::vector<RunSummary> out;
  for (const Config& c : ConfigsAt(x)) out.push_back(Simulate(c, nullptr, stop_));
  return out;
}

namespace {

// The metrics any objective term or bound needs.
std::vector<std::string> NeededMetrics(const ProblemSpec& spec) {
  std::vector<std::string> m;
  for (const ObjectiveTerm& t : spec.objective) m.push_back(t.metric);
  for (const MetricBound& b : spec.constraints.metric_bounds) m.push_back(b.metric);
  std::sort(m.begin(), m.end());
  m.erase(std::unique(m.begin(), m.end()), m.end());
  return m;
}

// The one place where the runs of an evaluation fan out: body(k) for k in [0, n) on `jobs`
// threads of the batch engine, each writing its own slot, so the outcome does not depend on
// `jobs`. Threads only: the outcomes hold Jets, and an evaluation is one job of a solve,
// which is never split across processes (inside a multi-start run it gets one thread).
void ForEachRun(int n, int jobs, const std::function<void(int)>& body) {
  internal::RunOnThreads(n, jobs, body, nullptr);
}

// The smallest of values, as T (the selected one keeps its derivative).
template <class T>
T Worst(const std::vector<T>& v) {
  return *std::min_element(v.begin(), v.end(),
                           [](const T& a, const T& b) { return Value(a) < Value(b); });
}

// The soft minimum of values (the rows of one constraint over the sampled plants).
template <class T>
T SoftWorst(const std::vector<T>& v, double smoothing) {
  SoftMin<T> s(1.0 / smoothing);
  for (const T& x : v) s.Add(x);
  return s.Result();
}

// What a bound row (max_rotor_speed, metric_bounds) reads for a failed run: -(2 - t_end /
// duration), a constant, or the weakest of its health rows where that lies lower (untracked
// rows stay 0, above it). The common failures (a rotor through its floor, a singular
// matrix) put their health row there, so the bound row gets its derivative: a direction
// back to runs that fly instead of a flat penalty that stops a gradient solver at once.
template <class T>
T FailedBoundRow(const ScenarioOutcome<T>& o, double early) {
  T row = T(-early);
  for (const T* h : {&o.decoupling_health, &o.rotor_health, &o.attitude_health}) {
    if (Value(*h) < Value(row)) row = *h;
  }
  return row;
}

// Objective and simulation-based constraints from the outcomes [scenario][sample] (sample 0
// the nominal plant), as T, in the order of constraint_names_ (the simulation-based part).
template <class T>
void Assemble(const ProblemSpec& spec, const std::vector<std::vector<ScenarioOutcome<T>>>& outcomes,
              T* objective, std::vector<T>* g) {
  const ConstraintSpec& c = spec.constraints;
  *objective = T(0);
  for (size_t s = 0; s < outcomes.size(); ++s) {
    const std::vector<ScenarioOutcome<T>>& runs = outcomes[s];
    // Per sample, what a row or term reads; a failed run reads -(2 - t_end / duration).
    auto per_sample = [&](const auto& f) {
      std::vector<T> v;
      for (const ScenarioOutcome<T>& o : runs) v.push_back(f(o, 2.0 - o.t_end / o.duration));
      return v;
    };
    for (const ObjectiveTerm& t : spec.objective) {
      // A failed run: a finite penalty growing the earlier it stopped (documented in the
      // header), with zero derivative.
      const std::vector<T> terms = per_sample([&](const ScenarioOutcome<T>& o, double early) {
        return o.ok ? o.metrics.at(t.metric) : T(spec.failure_penalty * early);
      });
      *objective += T(spec.scenarios[s].weight * t.weight) *
                    AggregateValues(terms, spec.uncertainty.aggregate);
    }
    if (c.run_ok) {
      g->push_back(SoftWorst(
          per_sample([](const ScenarioOutcome<T>& o, double) { return o.decoupling_health; }),
          c.smoothing));
      g->push_back(
          SoftWorst(per_sample([](const ScenarioOutcome<T>& o, double) { return o.rotor_health; }),
                    c.smoothing));
      if (c.max_attitude) {
        g->push_back(SoftWorst(
            per_sample([](const ScenarioOutcome<T>& o, double) { return o.attitude_health; }),
            c.smoothing));
      }
    }
    if (c.max_rotor_speed) {
      g->push_back(Worst(per_sample([&](const ScenarioOutcome<T>& o, double early) {
        return o.ok ? T(*c.max_rotor_speed) - o.max_rotor_speed : FailedBoundRow(o, early);
      })));
    }
    for (const MetricBound& b : c.metric_bounds) {
      if (!b.scenario.empty() && b.scenario != spec.scenarios[s].name) continue;
      g->push_back(Worst(per_sample([&](const ScenarioOutcome<T>& o, double early) {
        return o.ok ? T(b.upper) - o.metrics.at(b.metric) : FailedBoundRow(o, early);
      })));
    }
  }
}

// Per axis: the largest real part of the closed-loop poles and the smallest damping ratio
// -Re p / |p| (1 for a negative real pole).
void PoleValues(const ConstraintSpec& c, const Config& config, std::vector<double>* g) {
  const std::vector<AxisStability> axes = CheckConditions(config, 2).axes;
  for (size_t a = 0; a < axes.size(); ++a) {
    if (!CoversPoleAxis(c, static_cast<int>(a))) continue;
    double max_real = -kInfinity, min_damping = kInfinity;
    for (const std::complex<double>& p : axes[a].poles) {
      max_real = std::max(max_real, p.real());
      min_damping = std::min(min_damping, std::abs(p) > 0 ? -p.real() / std::abs(p) : 0.0);
    }
    if (c.max_real_part) g->push_back(*c.max_real_part - max_real);
    if (c.min_damping) g->push_back(min_damping - *c.min_damping);
  }
}

// The constraints that need no simulation (closed forms of the config): tilt rate and (20)
// per scenario, Routh on the first. Their derivatives come from central differences, which
// are cheap here.
std::vector<double> CheapValues(const ProblemSpec& spec, const std::vector<Config>& configs) {
  std::vector<double> g;
  const ConstraintSpec& c = spec.constraints;
  for (const Config& config : configs) {
    if (c.max_tilt_rate) {
      const double rate = GaitMaxTiltRate(config.gait);
      // An instant switch has an unbounded tilt rate: a finite, clearly violated value.
      g.push_back(std::isfinite(rate) ? *c.max_tilt_rate - rate : -1e3);
    }
    if (c.invertibility) {
      const InvertibilityReport inv = CheckConditions(config, 201).invertibility;
      g.push_back((inv.sign_change ? -inv.min_abs_value : inv.min_abs_value) -
                  c.invertibility_margin);
    }
  }
  if (c.routh) {
    for (const AxisStability& a : CheckConditions(configs[0], 2).axes) {
      for (const RouthInequality& i : a.inequalities) g.push_back(i.value - c.routh_margin);
    }
  }
  if (c.max_real_part || c.min_damping) PoleValues(c, configs[0], &g);
  return g;
}

template <int N>
using JetN = ceres::Jet<double, N>;

// Problems with more parameters than a Jet has derivative slots are differentiated in
// chunks: one run per block of kJetChunk parameters (forward mode costs the same per
// direction either way).
constexpr int kJetChunk = 16;

// The parameters one Jet run differentiates: [first, first + count), count <= N.
struct JetBlock {
  int first = 0, count = 0;
};

// The closed loop of one scenario config with the Jet derivative component j - first of
// every parameter j of the block seeded in every model field it sets: d field / d x_j =
// factor * (1, or the value under log scaling). Parameters outside the block are constants.
template <class J>
ClosedLoop<J> SeededModel(const ProblemSpec& spec, const Eigen::VectorXd& values, const Config& c,
                          JetBlock block) {
  Vehicle<J> vehicle = Vehicle<J>::FromConfig(c.vehicle);
  Gait<J> gait = Gait<J>::FromConfig(c.gait);
  ControllerParams<J> control = ControllerParams<J>::FromConfig(c.controller, c.reference);
  Plant<J> plant = Plant<J>::FromConfig(c.plant, c.vehicle);
  for (int j = block.first; j < block.first + block.count; ++j) {
    const ParameterSpec& p = spec.parameters[static_cast<size_t>(j)];
    const double dv = p.log_scale ? values[j] : 1.0;
    for (const std::string& path : p.paths) {
      ParsedPath pp;
      ParsePath(path, &pp);
      for (auto& [field, factor] : ModelFields<J>(&vehicle, &plant, &gait, &control, pp, c)) {
        field->v[j - block.first] += factor * dv;
      }
    }
  }
  if (!plant.separate_body) plant.body = vehicle;  // the model's own Jets, seeded above
  return ClosedLoop<J>(vehicle, gait, control, Reference<J>::FromConfig(c.reference),
                       c.sim.settle_time, plant);
}

// The model of one run: double, or Jets seeded by the parameters.
template <class T>
ClosedLoop<T> ModelOf(const ProblemSpec& spec, const Eigen::VectorXd& values, const Config& c,
                      JetBlock block) {
  if constexpr (std::is_same_v<T, double>) {
    return ClosedLoop<double>::FromConfig(c);
  } else {
    return SeededModel<T>(spec, values, c, block);
  }
}

// A scenario config with sample k's values written in (k = 0: the nominal plant).
Config SampleConfig(const ProblemSpec& spec, const Config& scenario,
                    const std::vector<std::vector<double>>& draws, int k) {
  if (k == 0) return scenario;
  Config c = scenario;
  const std::vector<Distribution>& d = spec.uncertainty.distributions;
  for (size_t i = 0; i < d.size(); ++i) SetConfigParameter(&c, d[i].key, draws[k - 1][i]);
  return c;
}

// The speed |varpi| at which a run fails: plant.rotor.min_speed (zero by default, where
// eq. (16) loses a rotor's sign), the threshold RunClosedLoop stops the run at.
double RotorSpeedFloor(const Config& c) { return c.plant.rotor.min_speed; }

HealthSettings HealthOf(const ProblemSpec& spec, int scenario, const Config& c) {
  HealthSettings h;
  const ConstraintSpec& k = spec.constraints;
  h.enabled = k.run_ok;
  h.min_decoupling_margin = k.min_decoupling_margin;
  h.rotor_speed_floor = RotorSpeedFloor(c);
  h.rotor_speed_margin = k.rotor_speed_margin;
  h.max_attitude = k.max_attitude;
  // The nominal scenario's hover speed, the same for every sample (a fixed normalization).
  h.rotor_speed_scale =
      Vehicle<double>::FromConfig(spec.scenarios[scenario].config.vehicle).HoverRotorSpeed();
  h.smoothing = k.smoothing;
  return h;
}

// Whether the double runs of an evaluation may go in lockstep batches of sampled plants:
// the samples differ in plant.* keys alone, rk4 in every scenario, and every draw has a
// value (a NaN plant value is no plant a batch was tested on: then all run sample by sample,
// as before).
bool BatchesPlants(const TiltrotorProblem& problem, const std::vector<Config>& configs) {
  const ProblemSpec& spec = problem.spec();
  if (!problem.batch_plants() || spec.uncertainty.samples == 0) return false;
  std::vector<std::string> keys;
  for (const Distribution& d : spec.uncertainty.distributions) keys.push_back(d.key);
  for (size_t s = 0; s < configs.size(); ++s) {
    if (!CanBatchPlants(configs[s], keys)) return false;
    for (const std::vector<double>& draw : problem.sample_values()[s]) {
      for (double v : draw) {
        if (std::isnan(v)) return false;
      }
    }
  }
  return true;
}

// The outcomes of one scenario's samples [first, last) run in lockstep (RunSampledPlants),
// each with its health rows when the problem has them (a tracker per sample, on a model of
// its own built as the batch builds its lane's).
std::vector<ScenarioOutcome<double>> RunPlantGroup(const TiltrotorProblem& problem,
                                                   const Config& scenario, int s, int first,
                                                   int last,
                                                   const std::vector<std::string>& metrics) {
  const ProblemSpec& spec = problem.spec();
  std::vector<Config> samples;
  std::vector<PlantConfig> plants;
  for (int i = first; i < last; ++i) {
    samples.push_back(SampleConfig(spec, scenario, problem.sample_values()[s], i));
    plants.push_back(samples.back().plant);
  }
  std::vector<ScenarioOutcome<double>> out;
  if (!spec.constraints.run_ok) {
    for (const RunResult<double>& r : RunSampledPlants(scenario, plants, problem.stop())) {
      out.push_back(OutcomeOf(r, scenario, metrics));
    }
    return out;
  }
  std::vector<std::unique_ptr<ClosedLoop<double>>> models;
  std::vector<HealthTracker<double>> trackers;
  trackers.reserve(samples.size());
  for (const Config& c : samples) {
    models.push_back(std::make_unique<ClosedLoop<double>>(ClosedLoop<double>::FromConfig(c)));
    trackers.emplace_back(*models.back(), HealthOf(spec, s, c));
  }
  const std::vector<RunResult<double>> runs =
      RunSampledPlants(scenario, plants, &trackers, problem.stop());
  for (size_t i = 0; i < runs.size(); ++i) {
    out.push_back(OutcomeOf(runs[i], samples[i], metrics));
    trackers[i].Finish(runs[i], samples[i].sim.duration, &out.back());
  }
  return out;
}

// RunAllSamples' double runs in lockstep (BatchesPlants): the nominal and sampled plants of
// each scenario in groups of kPlantLanes, a group one job of the threads.
std::vector<std::vector<ScenarioOutcome<double>>> RunPlantGroups(
    const TiltrotorProblem& problem, const std::vector<Config>& configs,
    const std::vector<std::string>& metrics) {
  const int per_scenario = problem.spec().uncertainty.samples + 1;
  const int groups = (per_scenario + kPlantLanes - 1) / kPlantLanes;
  std::vector<std::vector<ScenarioOutcome<double>>> out(
      configs.size(), std::vector<ScenarioOutcome<double>>(per_scenario));
  ForEachRun(static_cast<int>(configs.size()) * groups, problem.jobs(), [&](int k) {
    const int s = k / groups, first = k % groups * kPlantLanes;
    const int last = std::min(per_scenario, first + kPlantLanes);
    std::vector<ScenarioOutcome<double>> group =
        RunPlantGroup(problem, configs[s], s, first, last, metrics);
    for (int i = first; i < last; ++i) out[s][i] = std::move(group[i - first]);
  });
  return out;
}

// Runs every scenario on the nominal and the sampled plants, in parallel: [scenario][sample].
template <class T>
std::vector<std::vector<ScenarioOutcome<T>>> RunAllSamples(const TiltrotorProblem& problem,
                                                           const Eigen::VectorXd& x,
                                                           const std::vector<Config>& configs,
                                                           const std::vector<std::string>& metrics,
                                                           JetBlock block = {}) {
  if constexpr (std::is_same_v<T, double>) {
    if (BatchesPlants(problem, configs)) return RunPlantGroups(problem, configs, metrics);
  }
  const ProblemSpec& spec = problem.spec();
  const Eigen::VectorXd values = problem.ParameterValues(x);
  const int per_scenario = spec.uncertainty.samples + 1;
  const int scenarios = static_cast<int>(configs.size());
  std::vector<std::vector<ScenarioOutcome<T>>> out(scenarios,
                                                   std::vector<ScenarioOutcome<T>>(per_scenario));
  ForEachRun(scenarios * per_scenario, problem.jobs(), [&](int k) {
    const int s = k / per_scenario, i = k % per_scenario;
    const Config c = SampleConfig(spec, configs[s], problem.sample_values()[s], i);
    out[s][i] = RunScenario(ModelOf<T>(spec, values, c, block), c, metrics, HealthOf(spec, s, c),
                            problem.stop());
  });
  return out;
}

}  // namespace

std::vector<std::vector<TiltrotorProblem::SampleRun>> TiltrotorProblem::SampleRunsAt(
    const Eigen::VectorXd& x) const {
  const std::vector<std::string> metrics = ProblemMetricNames();
  const std::vector<std::vector<ScenarioOutcome<double>>> outcomes =
      RunAllSamples<double>(*this, x, ConfigsAt(x), metrics);
  std::vector<std::vector<SampleRun>> out;
  for (const auto& runs : outcomes) {
    std::vector<SampleRun> row;
    for (const ScenarioOutcome<double>& o : runs) {
      SampleRun r;
      r.status = o.status;
      for (const std::string& m : metrics) {
        r.metric_values.push_back(o.ok ? o.metrics.at(m)
                                       : std::numeric_limits<double>::quiet_NaN());
      }
      row.push_back(std::move(r));
    }
    out.push_back(std::move(row));
  }
  return out;
}

namespace {

// The outcome of the runs of one evaluation as T: objective, simulation-based rows, status.
template <class T>
void EvaluateRuns(const TiltrotorProblem& problem, const Eigen::VectorXd& x,
                  const std::vector<Config>& configs, T* objective, std::vector<T>* g, bool* ok,
                  std::string* status, JetBlock block = {}) {
  const std::vector<std::vector<ScenarioOutcome<T>>> outcomes =
      RunAllSamples<T>(problem, x, configs, NeededMetrics(problem.spec()), block);
  *ok = true;
  *status = "ok";
  for (const auto& runs : outcomes) {
    for (const ScenarioOutcome<T>& o : runs) {
      if (!o.ok && *ok) {
        *ok = false;
        *status = o.status;
      }
    }
  }
  Assemble(problem.spec(), outcomes, objective, g);
}

// Calls run(std::integral_constant<int, N>, block) for blocks covering the n parameters,
// with N >= block.count: one Jet run of the smallest size for small problems, runs of
// kJetChunk slots otherwise. A Jet never holds more directions than it has slots.
template <class Run>
void ForEachJetBlock(int n, Run run) {
  if (n <= 4) return run(std::integral_constant<int, 4>{}, JetBlock{0, n});
  if (n <= 8) return run(std::integral_constant<int, 8>{}, JetBlock{0, n});
  for (int first = 0; first < n; first += kJetChunk) {
    run(std::integral_constant<int, kJetChunk>{}, JetBlock{first, std::min(kJetChunk, n - first)});
  }
}

// Runs every scenario with Jets seeded by the block's parameters; writes the objective and
// constraint values, and the block's gradient entries and Jacobian columns (gradient and
// jacobian sized for all parameters by the block at first = 0).
template <int N>
void EvaluateWithJets(const TiltrotorProblem& problem, const Eigen::VectorXd& x,
                      const std::vector<Config>& configs, JetBlock block, double* objective,
                      Eigen::VectorXd* gradient, std::vector<double>* g, Eigen::MatrixXd* jacobian,
                      bool* ok, std::string* status) {
  static_assert(N <= kJetChunk, "a block never exceeds the chunk size");
  using J = JetN<N>;
  J f;
  std::vector<J> gj;
  EvaluateRuns(problem, x, configs, &f, &gj, ok, status, block);
  *objective = f.a;
  const int n = problem.num_variables();
  if (block.first == 0) {
    gradient->setZero(n);
    jacobian->setZero(static_cast<Eigen::Index>(gj.size()), n);
  }
  gradient->segment(block.first, block.count) = f.v.head(block.count);
  g->clear();
  for (size_t i = 0; i < gj.size(); ++i) {
    g->push_back(gj[i].a);
    jacobian->row(static_cast<Eigen::Index>(i)).segment(block.first, block.count) =
        gj[i].v.head(block.count).transpose();
  }
}

// Parameter j's dependences a Jet run cannot see: the yaw reference enters through sin/cos
// outside the seeded fields. That column comes from central differences of the simulations.
// (The gaits' breakpoints, which the period, phases and switch fraction move, are carried
// as T: Gait::NextBreakpoint, RunClosedLoop.)
bool BlindToJets(const ProblemSpec& spec, int j) {
  const std::vector<std::string>& paths = spec.parameters[static_cast<size_t>(j)].paths;
  return std::find(paths.begin(), paths.end(), "controller.yaw_reference") != paths.end();
}

}  // namespace

Evaluation TiltrotorProblem::Evaluate(const Eigen::VectorXd& x, bool gradients) const {
  Evaluation e;
  const int n = num_variables();
  if (!x.allFinite()) {
    e.ok = false;
    e.status = "non-finite point";
    e.objective = spec_.failure_penalty * 2.0 * static_cast<double>(spec_.scenarios.size());
    e.constraints = Eigen::VectorXd::Constant(num_constraints(), -2.0);
    if (gradients) {
      e.objective_gradient = Eigen::VectorXd::Zero(n);
      e.constraint_jacobian = Eigen::MatrixXd::Zero(num_constraints(), n);
    }
    return e;
  }
  const std::vector<Config> configs = ConfigsAt(x);

  // Simulation-based part.
  double objective = 0.0;
  std::vector<double> g_sim;
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(n);
  Eigen::MatrixXd jac_sim;
  const bool use_ad = gradients && spec_.gradient == "ad";
  if (use_ad) {
    ForEachJetBlock(n, [&](auto slots, JetBlock block) {
      EvaluateWithJets<decltype(slots)::value>(*this, x, configs, block, &objective, &grad, &g_sim,
                                               &jac_sim, &e.ok, &e.status);
    });
  } else {
    EvaluateRuns(*this, x, configs, &objective, &g_sim, &e.ok, &e.status);
  }
  const std::vector<double> g_cheap = CheapValues(spec_, configs);

  e.objective = objective;
  e.constraints.resize(num_constraints());
  int row = 0;
  for (double v : g_sim) e.constraints[row++] = v;
  for (double v : g_cheap) e.constraints[row++] = v;

  if (!gradients) return e;
  if (!use_ad) return EvaluateFiniteDifference(x);

  e.objective_gradient = grad;
  e.constraint_jacobian = Eigen::MatrixXd::Zero(num_constraints(), n);
  e.constraint_jacobian.topRows(jac_sim.rows()) = jac_sim;
  // Closed-form constraints and the columns AD cannot see, by central differences.
  const double rel = spec_.finite_difference_step;
  for (int j = 0; j < n; ++j) {
    const double h = rel * std::max(1.0, std::abs(x[j]));
    Eigen::VectorXd xp = x, xm = x;
    xp[j] += h;
    xm[j] -= h;
    const std::vector<double> gp = CheapValues(spec_, ConfigsAt(xp));
    const std::vector<double> gm = CheapValues(spec_, ConfigsAt(xm));
    for (size_t i = 0; i < g_cheap.size(); ++i) {
      e.constraint_jacobian(static_cast<Eigen::Index>(g_sim.size() + i), j) =
          (gp[i] - gm[i]) / (2 * h);
    }
    if (BlindToJets(spec_, j)) {
      const Evaluation ep = Evaluate(xp, false), em = Evaluate(xm, false);
      e.objective_gradient[j] = (ep.objective - em.objective) / (2 * h);
      for (size_t i = 0; i < g_sim.size(); ++i) {
        const Eigen::Index r = static_cast<Eigen::Index>(i);
        e.constraint_jacobian(r, j) = (ep.constraints[r] - em.constraints[r]) / (2 * h);
      }
    }
  }
  return e;
}

Evaluation TiltrotorProblem::EvaluateFiniteDifference(const Eigen::VectorXd& x) const {
  Evaluation e = Evaluate(x, false);
  const int n = num_variables();
  e.objective_gradient = Eigen::VectorXd::Zero(n);
  e.constraint_jacobian = Eigen::MatrixXd::Zero(num_constraints(), n);
  for (int j = 0; j < n; ++j) {
    const double h = spec_.finite_difference_step * std::max(1.0, std::abs(x[j]));
    Eigen::VectorXd xp = x, xm = x;
    xp[j] += h;
    xm[j] -= h;
    const Evaluation ep = Evaluate(xp, false), em = Evaluate(xm, false);
    e.objective_gradient[j] = (ep.objective - em.objective) / (2 * h);
    e.constraint_jacobian.col(j) = (ep.constraints - em.constraints) / (2 * h);
  }
  return e;
}

// ---- Least-squares form ------------------------------------------------------------------

namespace {

int SamplesOf(const Config& c, double interval) {
  const double window = c.sim.duration - c.sim.settle_time;
  return window < 0 ? 0 : static_cast<int>(std::floor(window / interval + 1e-9)) + 1;
}

// Planar errors at settle_time + k * interval, scaled, into r[offset ...]; the run's failure
// fills the rest with a penalty of the last error's size times 10.
template <class T>
void SampleResiduals(const ClosedLoop<T>& model, const Config& c, double interval, double scale,
                     std::vector<T>* r) {
  const int n = SamplesOf(c, interval);
  const size_t start = r->size();
  double next = c.sim.settle_time;
  int taken = 0;
  auto observer = [&](const T& t, const ClosedLoopState<T>& x) {
    // The first step end at or after each sample time (RK4 steps are 5 ms by default).
    while (taken < n && Value(t) >= next - 1e-9) {
      const ReferencePoint<T> ref = model.reference().At(t);
      r->push_back(T(scale) * (ref.position[0] - x[StateIndex::kPosition + 0]));
      r->push_back(T(scale) * (ref.position[1] - x[StateIndex::kPosition + 1]));
      ++taken;
      next = c.sim.settle_time + taken * interval;
    }
  };
  RunClosedLoop(model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim), observer);
  while (static_cast<int>(r->size() - start) < 2 * n) r->push_back(T(scale * 1e2));
}

// The residuals and the block's Jacobian columns (jacobian sized for all parameters by the
// block at first = 0).
template <int N>
void ResidualsWithJets(const TiltrotorProblem& problem, const Eigen::VectorXd& x, JetBlock block,
                       Eigen::VectorXd* r, Eigen::MatrixXd* jacobian) {
  static_assert(N <= kJetChunk, "a block never exceeds the chunk size");
  using J = JetN<N>;
  const ProblemSpec& spec = problem.spec();
  const Eigen::VectorXd values = problem.ParameterValues(x);
  const std::vector<Config> configs = problem.ConfigsAt(x);
  std::vector<J> res;
  for (size_t s = 0; s < configs.size(); ++s) {
    const Config& c = configs[s];
    const ClosedLoop<J> model = SeededModel<J>(spec, values, c, block);
    const double scale = std::sqrt(spec.scenarios[s].weight * problem.residual_interval());
    SampleResiduals(model, c, problem.residual_interval(), scale, &res);
  }
  const Eigen::Index rows = static_cast<Eigen::Index>(res.size());
  r->resize(rows);
  if (block.first == 0) jacobian->setZero(rows, problem.num_variables());
  for (Eigen::Index i = 0; i < rows; ++i) {
    (*r)[i] = res[static_cast<size_t>(i)].a;
    jacobian->row(i).segment(block.first, block.count) =
        res[static_cast<size_t>(i)].v.head(block.count).transpose();
  }
}

}  // namespace

int TiltrotorProblem::num_residuals() const {
  int n = 0;
  for (const ScenarioSpec& s : spec_.scenarios) n += 2 * SamplesOf(s.config, residual_interval());
  return n;
}

bool TiltrotorProblem::EvaluateResiduals(const Eigen::VectorXd& x, Eigen::VectorXd* r,
                                         Eigen::MatrixXd* jacobian) const {
  if (!x.allFinite()) return false;
  const int n = num_variables();
  if (jacobian == nullptr) {
    std::vector<double> res;
    const std::vector<Config> configs = ConfigsAt(x);
    for (size_t s = 0; s < configs.size(); ++s) {
      const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(configs[s]);
      SampleResiduals(model, configs[s], residual_interval(),
                      std::sqrt(spec_.scenarios[s].weight * residual_interval()), &res);
    }
    *r = Eigen::Map<const Eigen::VectorXd>(res.data(), static_cast<Eigen::Index>(res.size()));
    return r->allFinite();
  }
  ForEachJetBlock(n, [&](auto slots, JetBlock block) {
    ResidualsWithJets<decltype(slots)::value>(*this, x, block, r, jacobian);
  });
  // The columns no Jet run sees, by central differences of the residuals.
  for (int j = 0; j < n; ++j) {
    if (!BlindToJets(spec_, j)) continue;
    const double h = spec_.finite_difference_step * std::max(1.0, std::abs(x[j]));
    Eigen::VectorXd xp = x, xm = x, rp, rm;
    xp[j] += h;
    xm[j] -= h;
    if (!EvaluateResiduals(xp, &rp, nullptr) || !EvaluateResiduals(xm, &rm, nullptr)) return false;
    jacobian->col(j) = (rp - rm) / (2 * h);
  }
  return r->allFinite() && jacobian->allFinite();
}

}  // namespace tiltopt::opt
