#include "tiltopt/core/simulate.h"

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "tiltopt/core/batch.h"
#include "tiltopt/core/simulation.h"

namespace tiltopt {

const char* RunStatusName(RunStatus s) {
  switch (s) {
    case RunStatus::kOk:
      return "ok";
    case RunStatus::kDiverged:
      return "diverged";
    case RunStatus::kSingular:
      return "singular";
    case RunStatus::kStepLimit:
      return "step_limit";
    case RunStatus::kInterrupted:
      return "interrupted";
  }
  return "unknown";
}

const char* FailureCause(RunStatus status, const std::string& cause) {
  if (status == RunStatus::kOk) return "";
  if (status == RunStatus::kSingular) return "singular";
  // The texts RunClosedLoop (simulation.h) writes.
  auto starts = [&](const char* prefix) { return cause.rfind(prefix, 0) == 0; };
  if (starts("rotor ")) return "rotor_speed";
  if (starts("attitude beyond")) return "attitude";
  if (starts("position error beyond")) return "position";
  if (starts("non-finite")) return "non_finite";
  if (starts("step size underflow")) return "step_underflow";
  return "other";
}

GaitType ParseGaitType(const std::string& name) {
  if (name == "fixed") return GaitType::kFixed;
  if (name == "cat_trot_instant") return GaitType::kCatTrotInstant;
  if (name == "cat_trot_continuous") return GaitType::kCatTrotContinuous;
  if (name == "periodic") return GaitType::kPeriodic;
  throw std::invalid_argument("unknown gait type '" + name + "'");
}

WaveformType ParseWaveformType(const std::string& name) {
  if (name == "square") return WaveformType::kSquare;
  if (name == "triangle") return WaveformType::kTriangle;
  if (name == "sine") return WaveformType::kSine;
  if (name == "smooth_square") return WaveformType::kSmoothSquare;
  if (name == "fourier") return WaveformType::kFourier;
  throw std::invalid_argument("unknown gait waveform '" + name + "'");
}

ReferenceType ParseReferenceType(const std::string& name) {
  if (name == "setpoint") return ReferenceType::kSetpoint;
  if (name == "line") return ReferenceType::kLine;
  if (name == "circle") return ReferenceType::kCircle;
  throw std::invalid_argument("unknown reference type '" + name + "'");
}

DecouplerType ParseDecouplerType(const std::string& name) {
  if (name == "conventional") return DecouplerType::kConventional;
  if (name == "modified") return DecouplerType::kModified;
  if (name == "exact") return DecouplerType::kExact;
  throw std::invalid_argument("unknown decoupler '" + name + "'");
}

IntegratorType ParseIntegratorType(const std::string& name) {
  if (name == "rk4") return IntegratorType::kRk4;
  if (name == "dopri5") return IntegratorType::kDopri5;
  if (name == "dop853") return IntegratorType::kDop853;
  throw std::invalid_argument("unknown integrator '" + name + "'");
}

RunOptions RunOptions::FromConfig(const SimConfig& c) {
  RunOptions o;
  o.duration = c.duration;
  o.integrator = ParseIntegratorType(c.integrator);
  o.step = c.step;
  o.rtol = c.rtol;
  o.atol = c.atol;
  o.max_step = c.max_step;
  o.max_attitude = c.max_attitude;
  o.max_position_error = c.max_position_error;
  o.min_decoupling_margin = c.min_decoupling_margin;
  o.max_steps = c.max_steps;
  o.soft_sup_width = c.soft_sup_width;
  return o;
}

namespace {

TrajectorySample MakeSample(const ClosedLoop<double>& model, double t,
                            const ClosedLoopState<double>& x, ClosedLoopWorkspace<double>* ws) {
  ClosedLoopState<double> xdot;
  model.Derivative(t, t, x, &xdot, ws);
  TrajectorySample s;
  s.t = t;
  s.position = ws->plant.position;
  s.velocity = ws->plant.velocity;
  s.attitude = EulerFromRotation(ws->plant.R_WB);
  s.omega_B = ws->plant.omega_B;
  s.rotor_speed = ws->plant.rotor_speed;
  s.tilt = ws->alpha;
  s.tilt_command = ws->alpha_command;
  s.reference = ws->reference.position;
  s.error = ws->reference.position - ws->plant.position;
  s.attitude_reference = ws->control.attitude_reference;
  s.decoupling_margin = ws->decoupling_margin;
  return s;
}

}  // namespace

RunSummary Simulate(const Config& config, const TrajectorySink& sink,
                    const std::atomic<bool>* stop) {
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(config);
  RunOptions options = RunOptions::FromConfig(config.sim);
  options.stop = stop;
  // Trajectory rows on the multiples of output.interval, from dopri5's dense output.
  if (sink) options.sample_interval = config.output.interval;
  const ClosedLoopState<double> x0 = model.InitialState(config.initial);

  ClosedLoopWorkspace<double> sample_ws;
  const double interval = config.output.interval;
  double next_sample = 0.0;
  double last_sample = -1.0;
  // At most output.max_rows rows, the last one kept for t_end (the bound on a trajectory's
  // disk and memory; an adaptive run's rows at every step are not known before it runs).
  long rows = 0;
  long over = 0;         // calls past the first max_rows - 1 rows (more than one: rows lost)
  double last_over = 0;  // the time of the last of them
  // Time spent in the sink (file output) is not the simulation's own wall time.
  std::chrono::steady_clock::duration sink_time{0};
  auto observer = [&](double t, const ClosedLoopState<double>& x) {
    if (!sink || t < next_sample - 1e-9 * std::max(1.0, t)) return;
    if (rows >= config.output.max_rows - 1) {
      ++over;
      last_over = t;
      return;
    }
    ++rows;
    const TrajectorySample sample = MakeSample(model, t, x, &sample_ws);
    const auto sink_start = std::chrono::steady_clock::now();
    sink(sample);
    sink_time += std::chrono::steady_clock::now() - sink_start;
    last_sample = t;
    // Rows on the multiples of the interval (or at every step when it is 0), the next one
    // computed rather than counted up to: a step may pass many multiples at once.
    if (interval > 0.0) {
      next_sample = (std::floor((t + 1e-9 * std::max(1.0, t)) / interval) + 1.0) * interval;
    }
  };

  const auto start = std::chrono::steady_clock::now();
  const RunResult<double> r = RunClosedLoop(model, x0, options, observer);
  const auto finish = std::chrono::steady_clock::now();
  const bool final_row = sink && r.t_end != last_sample && r.final_state.allFinite();
  if (final_row) sink(MakeSample(model, r.t_end, r.final_state, &sample_ws));

  RunSummary s = SummaryOf(r);
  s.wall_time_s = std::chrono::duration<double>(finish - start - sink_time).count();
  // Nothing was lost when the one row over the quota is the end, written just above.
  s.trajectory_truncated = over > 1 || (over == 1 && (last_over != r.t_end || !final_row));
  return s;
}

RunSummary SummaryOf(const RunResult<double>& r) {
  RunSummary s;
  s.status = r.status;
  s.cause = r.cause;
  s.t_end = r.t_end;
  s.final_error = r.final_error;
  s.sup_error = r.sup_error;
  s.soft_sup_error = r.soft_sup_error;
  s.ise = r.ise;
  s.iae = r.iae;
  s.effort = r.effort;
  s.min_decoupling_margin = r.min_decoupling_margin;
  s.max_rotor_speed = r.max_rotor_speed;
  s.max_attitude = r.max_attitude;
  s.max_tilt_rate = r.max_tilt_rate;
  s.rotor_saturation_time = r.rotor_saturation_time;
  s.max_rotor_acceleration = r.max_rotor_acceleration;
  s.rhs_evaluations = r.rhs_evaluations;
  s.steps = r.steps;
  s.rejected_steps = r.rejected_steps;
  return s;
}

// The double instance is compiled here once; other translation units include the templates.
template class ClosedLoop<double>;

void Transfer(Wire& w, RunSummary& s) {
  w(s.status)(s.cause)(s.t_end)(s.final_error)(s.sup_error)(s.soft_sup_error)(s.ise)(s.iae)(
      s.effort);
  w(s.min_decoupling_margin)(s.max_rotor_speed)(s.max_attitude)(s.max_tilt_rate);
  w(s.rotor_saturation_time)(s.max_rotor_acceleration)(s.wall_time_s);
  w(s.rhs_evaluations)(s.steps)(s.rejected_steps)(s.trajectory_truncated);
}

}  // namespace tiltopt
