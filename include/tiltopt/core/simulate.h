// One simulated flight of the closed loop, from a Config, with its summary metrics.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <functional>
#include <string>

#include "tiltopt/core/config.h"

namespace tiltopt {

// How a run ended. A fault is a result, never an exception: optimizers meet thousands.
enum class RunStatus {
  kOk,           // reached sim.duration
  kDiverged,     // non-finite state, rotor speed through zero, attitude or position bound
  kSingular,     // the control law has no inverse: normalized |det| of the decoupling matrix
                 // fell below sim.min_decoupling_margin, or the exact decoupler's trim has no
                 // solution
  kStepLimit,    // sim.max_steps integrator steps were taken before sim.duration
  kInterrupted,  // stopped on request (SIGINT/SIGTERM) before sim.duration
};
// "ok", "diverged", "singular", "step_limit", "interrupted"
const char* RunStatusName(RunStatus s);

// Why a run stopped, as one word for counting failures: "" (ok), "rotor_speed" (a rotor
// speed through zero or plant.rotor.min_speed), "attitude" (sim.max_attitude), "position"
// (sim.max_position_error), "non_finite", "step_underflow" (dop853, dopri5), "singular", "other".
const char* FailureCause(RunStatus status, const std::string& cause);

// What summary.json holds. Errors are reference minus actual (e_X = X_r - X).
struct RunSummary {
  RunStatus status = RunStatus::kOk;
  std::string cause;   // empty when ok; e.g. "rotor 2 speed crossed zero"
  double t_end = 0.0;  // s, where the run stopped
  Eigen::Vector3d final_error = Eigen::Vector3d::Zero();  // m, [e_X, e_Y, e_Z] at t_end
  // Over t >= sim.settle_time (empty window: zeros):
  double sup_error = 0.0;       // m, max planar error norm sqrt(e_X^2 + e_Y^2) (Figs. 8-9, 13-14)
  double soft_sup_error = 0.0;  // m, its smooth maximum over the step ends (RunResult)
  double ise = 0.0;             // m^2 s, integral of |e|^2 (3-D position error)
  double iae = 0.0;             // m s, integral of |e|
  double effort = 0.0;          // rad^2/s^3, integral of |U|^2 = |d varpi/dt|^2
  // Over the whole run:
  double min_decoupling_margin = 0.0;  // smallest normalized |det| of the decoupling matrix
  double max_rotor_speed = 0.0;        // rad/s, largest |varpi_i|
  double max_attitude = 0.0;           // rad, largest |roll| or |pitch|
  // The plant's actuators, over every evaluation of the dynamics (plant.h):
  double max_tilt_rate = 0.0;  // rad/s, largest servo rate |alpha_i'|; for an ideal servo the
                               // gait's own (4 A / T, infinite for an instant switch)
  double rotor_saturation_time = 0.0;   // s, time any rotor limit (plant.rotor) was active
  double max_rotor_acceleration = 0.0;  // rad/s^2, largest |U_i| the plant applied
  double wall_time_s = 0.0;             // the integration's own wall time
  long rhs_evaluations = 0;
  long steps = 0;           // accepted steps
  long rejected_steps = 0;  // dop853, dopri5 only
  // Simulate()'s sink reached output.max_rows rows before t_end: the rows stopped there
  // but the last, at t_end.
  bool trajectory_truncated = false;
};

// One row of trajectory.csv (sampled every output.interval). Every field is zero until set
// (Eigen's vectors are not initialized by their default constructor): a sample filled only
// in part writes zeros, never what the memory held before.
struct TrajectorySample {
  using V2 = Eigen::Vector2d;
  using V3 = Eigen::Vector3d;
  using V4 = Eigen::Vector4d;
  double t = 0.0;                      // s
  V3 position = V3::Zero();            // m, world frame
  V3 velocity = V3::Zero();            // m/s, world frame
  V3 attitude = V3::Zero();            // roll, pitch, yaw (Z-Y-X Euler angles of R_WB) [rad]
  V3 omega_B = V3::Zero();             // body rates [rad/s]
  V4 rotor_speed = V4::Zero();         // signed varpi_i [rad/s]
  V4 tilt = V4::Zero();                // alpha_i, the servos' actual angles [rad]
  V4 tilt_command = V4::Zero();        // alpha_cmd_i, the gait's [rad]
  V3 reference = V3::Zero();           // P_r [m]
  V3 error = V3::Zero();               // P_r - P [m]
  V2 attitude_reference = V2::Zero();  // phi_r, theta_r from the decoupler [rad]
  double decoupling_margin = 0.0;      // normalized |det| of the decoupling matrix
};

using TrajectorySink = std::function<void(const TrajectorySample&)>;

// Runs the flight described by `config` (which must be valid, see Validate()). `sink`, when
// set, receives a sample at t = 0, every output.interval, and at t_end, at most
// output.max_rows in all (RunSummary::trajectory_truncated). Raising *stop ends
// the run early with status kInterrupted.
RunSummary Simulate(const Config& config, const TrajectorySink& sink = nullptr,
                    const std::atomic<bool>* stop = nullptr);

// What Simulate() reports of its run's result r, but wall_time_s (zero here: Simulate times
// its own run, and a lane of a lockstep batch, plant_batch.h, has no time of its own).
template <class T>
struct RunResult;
RunSummary SummaryOf(const RunResult<double>& r);

// Every field of a RunSummary, for batch results crossing between processes (batch.h): a
// field added to RunSummary goes here too.
class Wire;
void Transfer(Wire& w, RunSummary& s);

}  // namespace tiltopt
