// Plain configuration structs of a simulation, with the paper's values as defaults.
//
// Each struct lists its keys once, in Serialize(), in the style of Drake's name-value
// archives: the io layer's strict YAML loader, the YAML writer and the key list used for
// "did you mean" suggestions all walk these same Serialize() methods, so a key added here
// is loadable, saved with every result and documented at once. Core knows nothing of YAML.
//
// Archive protocol (what an archive passed to Serialize() must provide):
//   a->Visit(name, &double | &int | &bool | &std::string | &Eigen::Matrix<double, N, 1>,
//            doc)
//   a->Visit(name, &std::optional<double> | &std::optional<Eigen::Matrix<double, N, 1>>,
//            doc)                                          // null when unset
//   a->VisitChoice(name, &std::string, choices, doc)       // one word from `choices`
//   a->VisitStruct(name, &sub_struct)                      // recurses into sub.Serialize(a)
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace tiltopt {

// The vehicle parameters of eqs. (1)-(5), listed once for every struct that has them under
// these names: VehicleConfig (double), PlantConfig (std::optional<double>: unset = the
// vehicle's) and Vehicle<T> (the templated model). `f(name, &field, doc)` per field.
template <class V, class F>
void VisitVehicleFields(V* v, F&& f) {
  f("mass", &v->mass, "total mass m [kg]");
  f("arm_length", &v->arm_length, "arm length L [m]");
  f("gravity", &v->gravity, "gravitational acceleration g [m/s^2]");
  f("thrust_coefficient", &v->thrust_coefficient, "K_f [N s^2/rad^2]");
  f("drag_coefficient", &v->drag_coefficient, "K_m [N m s^2/rad^2]");
  f("inertia", &v->inertia, "diagonal of I_B [kg m^2]");
}

// Calls g(&field) on the field of `v` called `name` (nothing for an unknown name); g must
// accept every field type (use if constexpr on it).
template <class V, class G>
void WithVehicleField(V* v, const std::string& name, G&& g) {
  VisitVehicleFields(v, [&](const char* n, auto* field, const char*) {
    if (name == n) g(field);
  });
}

// Vehicle parameters of eqs. (1)-(5); defaults are the paper's (section 2). With no `plant:`
// block they describe both the simulated vehicle and the controller's model of it; with
// one, the controller's model only.
struct VehicleConfig {
  double mass = 0.429;                                 // kg
  double arm_length = 0.1785;                          // m
  double gravity = 9.8;                                // m/s^2 (the paper's 9.8 N/kg)
  double thrust_coefficient = 8.048e-6;                // K_f, N s^2 / rad^2
  double drag_coefficient = 2.423e-7;                  // K_m, N m s^2 / rad^2
  Eigen::Vector3d inertia{2.24e-3, 2.99e-3, 4.80e-3};  // diag(I_B), kg m^2

  template <class Archive>
  void Serialize(Archive* a) {
    VisitVehicleFields(
        this, [a](const char* name, auto* field, const char* doc) { a->Visit(name, field, doc); });
  }
};

// The tilt servos of the plant: a first-order lag toward the gait's commanded angle with a
// rate limit, alpha_i' = clamp((alpha_cmd_i - alpha_i) / time_constant, -rate_limit,
// rate_limit). time_constant 0 (with rate_limit infinite) is the paper's ideal servo,
// alpha = alpha_cmd.
struct ServoConfig {
  double time_constant = 0.0;                                   // s
  double rate_limit = std::numeric_limits<double>::infinity();  // rad/s

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("time_constant", &time_constant, "servo lag time constant [s]; 0 = ideal servo");
    a->Visit("rate_limit", &rate_limit, "servo rate limit [rad/s]; .inf = none");
  }
};

// Rotor (ESC) limits of the plant on the speed magnitude |varpi_i| and on |U_i| = |varpi_i'|.
// A command beyond max_speed or max_acceleration is clipped (the run goes on); a speed
// magnitude at or below min_speed ends the run `diverged` (the spin direction is fixed).
struct RotorLimitsConfig {
  double min_speed = 0.0;                                             // rad/s
  double max_speed = std::numeric_limits<double>::infinity();         // rad/s
  double max_acceleration = std::numeric_limits<double>::infinity();  // rad/s^2

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("min_speed", &min_speed, "|varpi_i| at or below this: diverged [rad/s]");
    a->Visit("max_speed", &max_speed, "|varpi_i| clipped at this [rad/s]; .inf = none");
    a->Visit("max_acceleration", &max_acceleration,
             "|d varpi_i/dt| clipped at this [rad/s^2]; .inf = none");
  }
};

// The simulated (true) vehicle where it differs from the controller's model `vehicle`.
// Each vehicle key given here overrides vehicle.* in the dynamics (1)-(6) only; an unset
// key is the vehicle's value. center_of_mass offsets the center of mass from the arms'
// center (the point the arm vectors of (5) start from) in the body frame.
struct PlantConfig {
  std::optional<double> mass, arm_length, gravity, thrust_coefficient, drag_coefficient;
  std::optional<Eigen::Vector3d> inertia;
  Eigen::Vector3d center_of_mass{0.0, 0.0, 0.0};  // m, body frame
  ServoConfig servo;
  RotorLimitsConfig rotor;

  template <class Archive>
  void Serialize(Archive* a) {
    VisitVehicleFields(
        this, [a](const char* name, auto* field, const char* doc) { a->Visit(name, field, doc); });
    a->Visit("center_of_mass", &center_of_mass, "center-of-mass offset, body frame [m]");
    a->VisitStruct("servo", &servo);
    a->VisitStruct("rotor", &rotor);
  }

  // True when any vehicle key is set or the center of mass is offset: the dynamics then
  // use their own parameters (even when equal to the vehicle's, so that their derivatives
  // stay separate). False: the dynamics are the controller's model, today's arithmetic.
  bool OverridesVehicle() const;
  // True when every key is at its default: the plant is the controller's model, ideal.
  bool IsIdeal() const;
  // The plant's vehicle parameters: each set key, else `nominal`'s.
  VehicleConfig Resolve(const VehicleConfig& nominal) const;
  // Sets each unset vehicle key (only the one called `name` unless empty) to `nominal`'s.
  void FillUnset(const VehicleConfig& nominal, const std::string& name = "");
};

// The numeric keys of the general periodic gait (gait.type: periodic, docs/gaits.md),
// listed once for GaitConfig (amplitudes and phases std::optional: unset = the pattern's)
// and Gait<T> (the templated schedule): `f(name, &field, doc)` per field. The problem's
// parameter setter walks the same list.
template <class G, class F>
void VisitGaitFields(G* g, F&& f) {
  f("amplitude", &g->amplitude, "amplitude A of the cat trots and of periodic [rad]");
  f("period", &g->period, "period T of the cat trots and of periodic [s]");
  f("switch_fraction", &g->switch_fraction,
    "periodic smooth_square: fraction s in (0, 1] of each half period spent switching");
  f("harmonics", &g->harmonics,
    "periodic fourier: (a1, b1, ..., a4, b4), w(x) = sum a_k cos(2 pi k x) + b_k sin(2 pi k x)");
  f("bias", &g->bias, "periodic: bias_i of each rotor [rad]");
  f("amplitudes", &g->amplitudes,
    "periodic: amplitude_i / A of each rotor (signs and scales); null = gait.pattern's");
  f("phases", &g->phases, "periodic: phase_i of each rotor [periods]; null = gait.pattern's");
}

// Calls g(&field) on the gait field called `name` (nothing for an unknown name).
template <class G, class H>
void WithGaitField(G* gait, const std::string& name, H&& h) {
  VisitGaitFields(gait, [&](const char* n, auto* field, const char*) {
    if (name == n) h(field);
  });
}

// Tilt gait, section 4. The cat trots are alpha = (-rho, -rho, rho, rho) (eqs. (21)-(24),
// docs/conventions.md erratum of (31)-(32)); `periodic` is alpha_i(t) = bias_i + A amplitudes_i
// w(t / T + phases_i) with one of five waveforms w (include/tiltopt/core/waveform.h).
struct GaitConfig {
  static constexpr int kHarmonics = 4;  // harmonics of the fourier waveform
  // fixed | cat_trot_instant | cat_trot_continuous | periodic
  std::string type = "fixed";
  double rho = 0.65;                      // rad, fixed gait (section 4.1)
  std::optional<Eigen::Vector4d> angles;  // rad, fixed gait with four explicit angles
  double amplitude = 0.65;                // rad, cat-trot amplitude (0.65 in (33)-(34))
  double period = 2.0;                    // s, cat-trot period T
  std::string waveform = "square";        // periodic: square | triangle | sine | ...
  std::string pattern = "cat_trot";       // periodic: preset of amplitudes and phases
  double switch_fraction = 0.5;           // periodic smooth_square: s in (0, 1]
  Eigen::Matrix<double, 2 * kHarmonics, 1> harmonics =
      Eigen::Matrix<double, 2 * kHarmonics, 1>::Unit(0);  // periodic fourier: cos(2 pi x)
  Eigen::Vector4d bias{0.0, 0.0, 0.0, 0.0};               // rad
  std::optional<Eigen::Vector4d> amplitudes, phases;      // unset: the pattern's

  template <class Archive>
  void Serialize(Archive* a) {
    a->VisitChoice("type", &type, {"fixed", "cat_trot_instant", "cat_trot_continuous", "periodic"},
                   "gait: fixed (4.1), cat_trot_instant (33), cat_trot_continuous (34), "
                   "periodic (any waveform, pattern, phases; docs/gaits.md)");
    a->Visit("rho", &rho, "fixed gait tilt rho [rad]");
    a->Visit("angles", &angles, "fixed gait: four explicit tilt angles [rad], overrides rho");
    a->VisitChoice("waveform", &waveform,
                   {"square", "triangle", "sine", "smooth_square", "fourier"},
                   "periodic: square (33), triangle (34), sine, smooth_square, fourier");
    a->VisitChoice("pattern", &pattern, PatternNames(),
                   "periodic: preset of amplitudes and phases (docs/gaits.md); cat_trot is the "
                   "paper's (-, -, +, +)");
    VisitGaitFields(
        this, [a](const char* name, auto* field, const char* doc) { a->Visit(name, field, doc); });
  }

  // The names gait.pattern accepts, and a pattern's amplitudes_i (signs) and phases_i.
  static std::vector<std::string> PatternNames();
  static bool Pattern(const std::string& name, Eigen::Vector4d* signs, Eigen::Vector4d* phases);
  // gait.amplitudes / gait.phases where set, else the pattern's.
  Eigen::Vector4d ResolvedAmplitudes() const;
  Eigen::Vector4d ResolvedPhases() const;
  // Sets unset amplitudes and phases (only the one called `name` unless empty) to the
  // pattern's, so that a parameter path can set one entry.
  void FillUnset(const std::string& name = "");
};

// Third-order PD on (phi, theta, psi), eq. (26): k1, k2, k3 are the diagonals of
// K_P1, K_P2, K_P3 (gains on the second-derivative, first-derivative and angle errors).
// Default: a triple closed-loop pole at -20 per axis, (s + 20)^3 = s^3 + 60 s^2 + 1200 s
// + 8000; the paper's printed gains violate its own condition (38) (see README).
struct AttitudeGains {
  Eigen::Vector3d k1{60.0, 60.0, 60.0};
  Eigen::Vector3d k2{1200.0, 1200.0, 1200.0};
  Eigen::Vector3d k3{8000.0, 8000.0, 8000.0};

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("k1", &k1, "K_P1 diagonal (roll, pitch, yaw), second-derivative error [1/s]");
    a->Visit("k2", &k2, "K_P2 diagonal, first-derivative error [1/s^2]");
    a->Visit("k3", &k3, "K_P3 diagonal, angle error [1/s^3]");
  }
};

// Third-order PD on Z, eq. (27): the paper's K_PZ1, K_PZ2, K_PZ3.
struct AltitudeGains {
  double k1 = 10.0;
  double k2 = 5.0;
  double k3 = 10.0;

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("k1", &k1, "K_PZ1, second-derivative error [1/s]");
    a->Visit("k2", &k2, "K_PZ2, first-derivative error [1/s^2]");
    a->Visit("k3", &k3, "K_PZ3, position error [1/s^3]");
  }
};

// Position PD, eq. (28): k1 = (K_X1, K_Y1) on the velocity error, k2 = (K_X2, K_Y2) on
// the position error.
struct PositionGains {
  Eigen::Vector2d k1{1.0, 1.0};
  Eigen::Vector2d k2{1.0, 1.0};

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("k1", &k1, "(K_X1, K_Y1), velocity error [1/s]");
    a->Visit("k2", &k2, "(K_X2, K_Y2), position error [1/s^2]");
  }
};

// The largest |gain| a config may hold (Validate()): far above any flyable design (the
// shipped problems search up to 2e5), far below the products' overflow.
inline constexpr double kMaxGainMagnitude = 1e12;

struct ControllerConfig {
  std::string decoupler = "modified";  // conventional (7)-(8) | modified (9)-(11) | exact
  double yaw_reference = 0.0;          // psi_r [rad]; the paper keeps it at zero
  AttitudeGains attitude;
  AltitudeGains altitude;
  PositionGains position;

  template <class Archive>
  void Serialize(Archive* a) {
    a->VisitChoice("decoupler", &decoupler, {"conventional", "modified", "exact"},
                   "attitude-position decoupler: conventional (7)-(8), modified (9)-(11), exact "
                   "(the nonlinear trim (9)-(11) linearize; docs/exact_decoupler.md)");
    a->Visit("yaw_reference", &yaw_reference, "yaw reference psi_r [rad]");
    a->VisitStruct("attitude", &attitude);
    a->VisitStruct("altitude", &altitude);
    a->VisitStruct("position", &position);
  }
};

struct SetpointReference {
  Eigen::Vector3d position{0.0, 0.0, 0.0};  // m, eq. (41)
  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("position", &position, "setpoint (X, Y, Z) [m], eq. (41)");
  }
};

struct LineReference {
  Eigen::Vector3d start{0.0, 0.0, 0.0};     // m, position at t = 0
  Eigen::Vector3d velocity{1.5, 1.5, 0.0};  // m/s, eq. (42)
  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("start", &start, "position at t = 0 [m]");
    a->Visit("velocity", &velocity, "constant velocity [m/s], eq. (42)");
  }
};

struct CircleReference {
  Eigen::Vector3d center{0.0, 0.0, 0.0};  // m
  double radius = 5.0;                    // m, eq. (43)
  double angular_rate = 0.1;              // rad/s, eq. (43)
  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("center", &center, "circle center [m]");
    a->Visit("radius", &radius, "radius [m], eq. (43)");
    a->Visit("angular_rate", &angular_rate, "angular rate [rad/s], eq. (43)");
  }
};

struct ReferenceConfig {
  std::string type = "setpoint";  // setpoint (41) | line (42) | circle (43)-(44)
  // Section 6.3: the circle's acceleration is not fed forward; true adds X_r'', Y_r'' in (28).
  bool acceleration_feedforward = false;
  SetpointReference setpoint;
  LineReference line;
  CircleReference circle;

  template <class Archive>
  void Serialize(Archive* a) {
    a->VisitChoice("type", &type, {"setpoint", "line", "circle"},
                   "reference: setpoint (41), line (42), circle (43)-(44)");
    a->Visit("acceleration_feedforward", &acceleration_feedforward,
             "feed the reference acceleration forward in (28) (the paper does not)");
    a->VisitStruct("setpoint", &setpoint);
    a->VisitStruct("line", &line);
    a->VisitStruct("circle", &circle);
  }
};

// Initial state, section 6.4 and docs/conventions.md: at rest at the origin, level,
// |varpi_i| = 300 rad/s with varpi_1,3 < 0 and varpi_2,4 > 0.
struct InitialConfig {
  Eigen::Vector3d position{0.0, 0.0, 0.0};                    // m
  Eigen::Vector3d velocity{0.0, 0.0, 0.0};                    // m/s
  Eigen::Vector3d attitude{0.0, 0.0, 0.0};                    // roll, pitch, yaw (Z-Y-X) [rad]
  Eigen::Vector3d body_rates{0.0, 0.0, 0.0};                  // omega_B [rad/s]
  Eigen::Vector4d rotor_speed{-300.0, 300.0, -300.0, 300.0};  // signed varpi [rad/s]

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("position", &position, "initial position [m]");
    a->Visit("velocity", &velocity, "initial velocity [m/s]");
    a->Visit("attitude", &attitude, "initial roll, pitch, yaw [rad]");
    a->Visit("body_rates", &body_rates, "initial omega_B [rad/s]");
    a->Visit("rotor_speed", &rotor_speed,
             "initial signed rotor speeds [rad/s]; 1 and 3 negative, 2 and 4 positive");
  }
};

struct SimConfig {
  double duration = 100.0;    // s
  double settle_time = 50.0;  // s; sup_error, ise, iae and effort are taken over t >= this
  // m; soft_sup_error's smoothing: the Kreisselmeier-Steinhauser maximum of the planar error
  // over the step ends after settle_time, at most sup_error + width ln(steps) (README).
  double soft_sup_width = 1e-4;
  // dop853 | dopri5 (adaptive, error control) | rk4 (fixed step). The defaults put every
  // paper config within 2e-8 m of a converged reference, at 0.09-0.42 of the time of a
  // hand-written RK4 loop at 5 ms (README, "Integration and accuracy").
  std::string integrator = "dop853";
  double step = 0.005;    // s; rk4 step, or the first trial step of dopri5 and dop853
  double rtol = 1e-6;     // dopri5, dop853 relative tolerance
  double atol = 1e-6;     // dopri5, dop853 absolute tolerance
  double max_step = 0.2;  // s; dopri5, dop853 largest step
  // Fault detection: a run stops with status `diverged` beyond these, `singular` below the
  // decoupling margin.
  double max_attitude = 1.2;            // rad, bound on |roll| and |pitch|
  double max_position_error = 1000.0;   // m
  double min_decoupling_margin = 1e-3;  // normalized |det| of the decoupling matrix
  // Bound on the work of one run: accepted plus rejected integrator steps. Validate() rejects
  // settings that need more steps up front (rk4 step, adaptive max_step, gait period, output
  // interval against the duration); a run that still reaches it (adaptive, tight tolerances)
  // stops with status `step_limit`. 1e7 is over 300x the longest shipped run (150 s at
  // 5 ms, 3e4 steps) and a few seconds of work.
  int max_steps = 10000000;

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("duration", &duration, "simulated time [s]");
    a->Visit("settle_time", &settle_time,
             "start of the window for sup_error, ise, iae, effort [s]");
    a->Visit("soft_sup_width", &soft_sup_width,
             "smoothing width of soft_sup_error, a smooth maximum of the planar error [m]");
    a->VisitChoice("integrator", &integrator, {"rk4", "dopri5", "dop853"},
                   "dop853 (adaptive Dormand-Prince 8(5,3)), dopri5 (adaptive Dormand-Prince "
                   "5(4)) or rk4 (fixed step)");
    a->Visit("step", &step, "rk4 step, dopri5 and dop853 initial step [s]");
    a->Visit("rtol", &rtol, "dopri5, dop853 relative tolerance");
    a->Visit("atol", &atol, "dopri5, dop853 absolute tolerance");
    a->Visit("max_step", &max_step, "dopri5, dop853 largest step [s]");
    a->Visit("max_attitude", &max_attitude, "|roll|, |pitch| beyond this: diverged [rad]");
    a->Visit("max_position_error", &max_position_error, "position error beyond this: diverged [m]");
    a->Visit("min_decoupling_margin", &min_decoupling_margin,
             "normalized |det| of the decoupling matrix below this: singular");
    a->Visit("max_steps", &max_steps,
             "most integrator steps (accepted + rejected) of one run; beyond: step_limit");
  }
};

struct OutputConfig {
  bool trajectory = true;  // write trajectory.csv
  double interval = 0.01;  // s between trajectory rows (0: every integrator step)
  bool plot = true;        // write plot.png where gnuplot is installed
  // Bound on the rows of one flight's trajectory (about 360 bytes each in trajectory.csv, 290
  // in Python's arrays): a flight that reaches it writes no more rows but the last, at t_end
  // (summary.json's trajectory_truncated, and a warning). Checked when the flight runs, not
  // by Validate(): only `simulate` and `reproduce` keep rows, and an adaptive run's steps
  // are not known before it runs.
  int max_rows = 1000000;

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("trajectory", &trajectory, "write trajectory.csv");
    a->Visit("interval", &interval, "time between trajectory rows [s], 0 = every step");
    a->Visit("plot", &plot, "write plot.png (needs gnuplot)");
    a->Visit("max_rows", &max_rows,
             "most trajectory rows of one flight; beyond: only the last row, at the end");
  }
};

// The whole configuration of one simulated flight.
struct Config {
  VehicleConfig vehicle;
  PlantConfig plant;
  GaitConfig gait;
  ControllerConfig controller;
  ReferenceConfig reference;
  InitialConfig initial;
  SimConfig sim;
  OutputConfig output;

  template <class Archive>
  void Serialize(Archive* a) {
    a->VisitStruct("vehicle", &vehicle);
    a->VisitStruct("plant", &plant);
    a->VisitStruct("gait", &gait);
    a->VisitStruct("controller", &controller);
    a->VisitStruct("reference", &reference);
    a->VisitStruct("initial", &initial);
    a->VisitStruct("sim", &sim);
    a->VisitStruct("output", &output);
  }
};

// A value that cannot be simulated, named by its dot path (e.g. "vehicle.mass").
struct ConfigIssue {
  std::string key;
  std::string message;
  // Other keys the issue is about (e.g. sim.duration for a step count): a loader blames the
  // first of key, related... that was set explicitly.
  std::vector<std::string> related = {};
};

// Checks impossible values: any non-finite number (first, alone: the other checks would only
// echo it), non-positive mass, inertia, period, duration, step; |amplitude| >= pi/2;
// sim.max_attitude >= pi/2; output.max_rows < 2 (t = 0 and the end); and runs that would
// need more than sim.max_steps steps (rk4 step, adaptive max_step, gait period, output
// interval against sim.duration). Returns every issue found, in key order; empty when the
// config is valid.
std::vector<ConfigIssue> Validate(const Config& config);

// Convenience: true when Validate() finds nothing; otherwise *why (if given) lists the issues.
bool IsValid(const Config& config, std::string* why = nullptr);

}  // namespace tiltopt
