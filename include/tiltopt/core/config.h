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
//   a->Visit(name, &std::optional<Eigen::Vector4d>, doc)   // null when unset
//   a->VisitChoice(name, &std::string, choices, doc)       // one word from `choices`
//   a->VisitStruct(name, &sub_struct)                      // recurses into sub.Serialize(a)
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

namespace tiltopt {

// Vehicle parameters of eqs. (1)-(5); defaults are the paper's (section 2).
struct VehicleConfig {
  double mass = 0.429;                                 // kg
  double arm_length = 0.1785;                          // m
  double gravity = 9.8;                                // m/s^2 (the paper's 9.8 N/kg)
  double thrust_coefficient = 8.048e-6;                // K_f, N s^2 / rad^2
  double drag_coefficient = 2.423e-7;                  // K_m, N m s^2 / rad^2
  Eigen::Vector3d inertia{2.24e-3, 2.99e-3, 4.80e-3};  // diag(I_B), kg m^2

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("mass", &mass, "total mass m [kg]");
    a->Visit("arm_length", &arm_length, "arm length L [m]");
    a->Visit("gravity", &gravity, "gravitational acceleration g [m/s^2]");
    a->Visit("thrust_coefficient", &thrust_coefficient, "K_f [N s^2/rad^2]");
    a->Visit("drag_coefficient", &drag_coefficient, "K_m [N m s^2/rad^2]");
    a->Visit("inertia", &inertia, "diagonal of I_B [kg m^2]");
  }
};

// Tilt gait, section 4. alpha = (-rho, -rho, rho, rho) (eqs. (21)-(24), NOTES erratum of
// (31)-(32)).
struct GaitConfig {
  std::string type = "fixed";             // fixed | cat_trot_instant | cat_trot_continuous
  double rho = 0.65;                      // rad, fixed gait (section 4.1)
  std::optional<Eigen::Vector4d> angles;  // rad, fixed gait with four explicit angles
  double amplitude = 0.65;                // rad, cat-trot amplitude (0.65 in (33)-(34))
  double period = 2.0;                    // s, cat-trot period T

  template <class Archive>
  void Serialize(Archive* a) {
    a->VisitChoice("type", &type, {"fixed", "cat_trot_instant", "cat_trot_continuous"},
                   "gait: fixed (4.1), cat_trot_instant (33), cat_trot_continuous (34)");
    a->Visit("rho", &rho, "fixed gait tilt rho [rad]");
    a->Visit("angles", &angles, "fixed gait: four explicit tilt angles [rad], overrides rho");
    a->Visit("amplitude", &amplitude, "cat-trot amplitude [rad]");
    a->Visit("period", &period, "cat-trot period T [s]");
  }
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

struct ControllerConfig {
  std::string decoupler = "modified";  // conventional (7)-(8) | modified (9)-(11)
  double yaw_reference = 0.0;          // psi_r [rad]; the paper keeps it at zero
  AttitudeGains attitude;
  AltitudeGains altitude;
  PositionGains position;

  template <class Archive>
  void Serialize(Archive* a) {
    a->VisitChoice("decoupler", &decoupler, {"conventional", "modified"},
                   "attitude-position decoupler: conventional (7)-(8), modified (9)-(11)");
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

// Initial state, section 6.4 and NOTES: at rest at the origin, level, |varpi_i| = 300 rad/s
// with varpi_1,3 < 0 and varpi_2,4 > 0.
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
  double duration = 100.0;         // s
  double settle_time = 50.0;       // s; sup_error, ise, iae and effort are taken over t >= this
  std::string integrator = "rk4";  // rk4 (fixed step) | dopri5 (adaptive, error control)
  double step = 0.005;             // s; rk4 step, or the first trial step of dopri5
  double rtol = 1e-9;              // dopri5 relative tolerance
  double atol = 1e-9;              // dopri5 absolute tolerance
  double max_step = 0.05;          // s; dopri5 largest step
  // Fault detection: a run stops with status `diverged` beyond these, `singular` below the
  // decoupling margin.
  double max_attitude = 1.2;            // rad, bound on |roll| and |pitch|
  double max_position_error = 1000.0;   // m
  double min_decoupling_margin = 1e-3;  // normalized |det| of the decoupling matrix
  // Bound on the work of one run: accepted plus rejected integrator steps. Validate() rejects
  // settings that need more steps up front (rk4 step, dopri5 max_step, gait period, output
  // interval against the duration); a run that still reaches it (dopri5 on tight tolerances)
  // stops with status `step_limit`. 1e7 is over 300x the longest shipped run (150 s at
  // 5 ms, 3e4 steps) and a few seconds of work.
  int max_steps = 10000000;

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("duration", &duration, "simulated time [s]");
    a->Visit("settle_time", &settle_time,
             "start of the window for sup_error, ise, iae, effort [s]");
    a->VisitChoice("integrator", &integrator, {"rk4", "dopri5"},
                   "rk4 (fixed step) or dopri5 (adaptive Dormand-Prince 5(4))");
    a->Visit("step", &step, "rk4 step, dopri5 initial step [s]");
    a->Visit("rtol", &rtol, "dopri5 relative tolerance");
    a->Visit("atol", &atol, "dopri5 absolute tolerance");
    a->Visit("max_step", &max_step, "dopri5 largest step [s]");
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

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("trajectory", &trajectory, "write trajectory.csv");
    a->Visit("interval", &interval, "time between trajectory rows [s], 0 = every step");
    a->Visit("plot", &plot, "write plot.png (needs gnuplot)");
  }
};

// The whole configuration of one simulated flight.
struct Config {
  VehicleConfig vehicle;
  GaitConfig gait;
  ControllerConfig controller;
  ReferenceConfig reference;
  InitialConfig initial;
  SimConfig sim;
  OutputConfig output;

  template <class Archive>
  void Serialize(Archive* a) {
    a->VisitStruct("vehicle", &vehicle);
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
// sim.max_attitude >= pi/2; and runs that would need more than sim.max_steps steps (rk4
// step, dopri5 max_step, gait period, output interval against sim.duration). Returns every
// issue found, in key order; empty when the config is valid.
std::vector<ConfigIssue> Validate(const Config& config);

// Convenience: true when Validate() finds nothing; otherwise *why (if given) lists the issues.
bool IsValid(const Config& config, std::string* why = nullptr);

}  // namespace tiltopt
