// The templated run loop: integrates a ClosedLoop<T> from an initial state to the end of
// the flight, ending steps at every breakpoint (gait switches and kinks, settle_time),
// accumulating the metrics and stopping on faults with a status instead of throwing.
//
// Simulate() in simulate.h is the double instance behind `tiltopt simulate`; an optimizer
// instantiates RunClosedLoop with ceres::Jet to get exact gradients of the metrics.
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <string>
#include <type_traits>

#include "tiltopt/core/closed_loop.h"
#include "tiltopt/core/config.h"
#include "tiltopt/core/integrator.h"
#include "tiltopt/core/simulate.h"

namespace tiltopt {

enum class IntegratorType { kRk4, kDopri5 };
IntegratorType ParseIntegratorType(const std::string& name);  // throws std::invalid_argument

// Numerical settings of a run (sim.* of the config).
struct RunOptions {
  double duration = 100.0;
  IntegratorType integrator = IntegratorType::kRk4;
  double step = 0.005;
  double rtol = 1e-9, atol = 1e-9, max_step = 0.05;
  double max_attitude = 1.2;
  double max_position_error = 1000.0;
  double min_decoupling_margin = 1e-3;
  long max_steps = 10000000;                // accepted + rejected steps, see SimConfig
  const std::atomic<bool>* stop = nullptr;  // raised: stop with status kInterrupted
  // Test hook: when false, steps ignore the breakpoints (only to show what aligning them buys).
  bool align_breakpoints = true;
  // dopri5: largest spacing of the dense-output samples that find sup_error inside a step.
  double sup_spacing = 0.002;
  // dopri5: when > 0, the observer also sees the dense output at the multiples of this
  // interval inside each step (trajectory rows on a grid despite long steps).
  double sample_interval = 0.0;

  static RunOptions FromConfig(const SimConfig& c);
};

// The time an observer of RunClosedLoop gets: the T copy when it accepts one (a Jet run's
// observer that evaluates the model at the step end, so that its derivative sees the step
// end move), else the double (an observer taking `double`).
template <class T, class State, class Observer>
struct ObservedTime {
  static constexpr bool kTakesT = std::is_invocable_v<Observer&, const T&, const State&>;
  static auto Of(double t, const T& t_value) {
    if constexpr (kTakesT) {
      return t_value;
    } else {
      return t;
    }
  }
};

template <class T>
struct RunResult {
  RunStatus status = RunStatus::kOk;
  std::string cause;
  double t_end = 0.0;
  ClosedLoopState<T> final_state;
  Vec3<T> final_error;
  // Planar, over t >= settle_time: at step ends (rk4), on the dense output (dopri5).
  T sup_error = T(0);
  T ise = T(0), iae = T(0), effort = T(0);
  double min_decoupling_margin = std::numeric_limits<double>::infinity();
  double max_rotor_speed = 0.0;
  // The two above as T, for gradients of constraints on them.
  T min_decoupling_margin_value = T(std::numeric_limits<double>::infinity());
  T max_rotor_speed_value = T(0);
  double max_attitude = 0.0;
  // The plant's actuators (see RunSummary), with the T copies for gradients.
  double max_tilt_rate = 0.0, max_rotor_acceleration = 0.0;
  T max_tilt_rate_value = T(0), max_rotor_acceleration_value = T(0);
  T rotor_saturation_time = T(0);
  long rhs_evaluations = 0;
  long steps = 0;
  long rejected_steps = 0;
};

// The reference's double values (for sampling the tracking error without derivatives).
template <class T>
Reference<double> ReferenceValues(const Reference<T>& r) {
  Reference<double> d;
  d.type = r.type;
  d.point = Values(r.point);
  d.velocity = Values(r.velocity);
  d.radius = Value(r.radius);
  d.angular_rate = Value(r.angular_rate);
  return d;
}

// Step-size update after an accepted dopri5 step of size h. A step cut short by a breakpoint
// (h below the step it was meant to be, `h_wanted`, capped at max_step) says nothing against
// that size: the next one starts from the larger of the two rather than shrinking.
inline double NextAdaptiveStep(double h, double h_wanted, double max_step, double err,
                               Dopri5StepControl* control) {
  const double next = control->Next(h, err, true);
  return h < std::min(h_wanted, max_step) ? std::max(next, h_wanted) : next;
}

// An accepted dopri5 step from (t, x) to (t + h, x_next) with its stages, t and h also as T
// (see RunClosedLoop: they move with the gait period when the step ends at a breakpoint).
template <class T>
struct AcceptedStep {
  using State = ClosedLoopState<T>;
  double t, h;
  const T& t_value;
  const T& h_value;
  const State& x;
  const State& x_next;
  const Dopri5Stages<State>& k;
};

// Raises *sup to the largest planar tracking error |e_xy| inside the accepted step, found on
// its dense output: samples at most `spacing` apart, the largest refined to the vertex of
// the parabola through it and its neighbours (the error is smooth inside a step, which ends
// at the gait's breakpoints). The sampling and the choice of the instant use double values;
// the error at that instant is evaluated in T (by the envelope theorem, the derivative of a
// maximum is the partial one at its argmax).
template <class T>
void DenseSupError(const ClosedLoop<T>& model, const Reference<double>& reference,
                   const AcceptedStep<T>& s, double spacing, T* sup) {
  using State = ClosedLoopState<T>;
  constexpr int p = StateIndex::kPosition;
  const auto xy = [](const State& v) { return Values(Vec2<T>(v.template segment<2>(p))); };
  Dopri5Stages<Vec2<double>> k2;
  k2.k1 = xy(s.k.k1), k2.k3 = xy(s.k.k3), k2.k4 = xy(s.k.k4), k2.k5 = xy(s.k.k5);
  k2.k6 = xy(s.k.k6), k2.k7 = xy(s.k.k7);
  const Vec2<double> x2 = xy(s.x), x_next2 = xy(s.x_next);
  const auto planar_squared = [&](double theta) {
    const Vec2<double> e = reference.At(s.t + theta * s.h).position.template head<2>() -
                           Dopri5DenseOutput<2>(x2, x_next2, k2, s.h, theta);
    return e.squaredNorm();
  };
  const int n = std::max(2, static_cast<int>(std::ceil(s.h / spacing)));
  const double d = 1.0 / n;
  double best = planar_squared(0.0);
  int best_i = 0;
  for (int i = 1; i <= n; ++i) {
    const double f = planar_squared(i * d);
    if (f > best) best = f, best_i = i;
  }
  // The parabola through the largest sample and its neighbours (the two nearest inside the
  // step when it is an end: the peak may lie just inside the step), fitted to |e_xy|.
  const int c = std::clamp(best_i, 1, n - 1);
  const double f_left = std::sqrt(planar_squared((c - 1) * d)),
               f_mid = std::sqrt(planar_squared(c * d)),
               f_right = std::sqrt(planar_squared((c + 1) * d));
  const double curvature = f_left - 2.0 * f_mid + f_right;
  if (!(curvature < 0.0)) return;  // no interior maximum near the best sample
  const double theta =
      std::clamp(c * d + 0.5 * d * (f_left - f_right) / curvature, (c - 1) * d, (c + 1) * d);
  const double sup_value = Value(*sup);
  if (!(planar_squared(theta) > sup_value * sup_value)) return;
  using std::sqrt;
  const Vec3<T> e = model.reference().At(T(s.t_value + theta * s.h_value)).position -
                    Dopri5DenseOutput<3>(s.x, s.x_next, s.k, s.h_value, theta, p);
  const T value = sqrt(e[0] * e[0] + e[1] * e[1]);
  if (Value(value) > Value(*sup)) *sup = value;
}

// With interval > 0, calls observer(tau, x(tau)) on the dense output of the accepted step at
// each multiple tau of the interval in (t, t + h) (the step's end is the caller's call). The
// T time is the step's instant at the same fraction of it, with tau as its value.
template <class T, class Observer>
void DenseObserve(const ClosedLoop<T>& model, const AcceptedStep<T>& s, double interval,
                  Observer&& observer) {
  using State = ClosedLoopState<T>;
  if (!(interval > 0.0)) return;
  constexpr int kN = State::RowsAtCompileTime;
  const double t_end = s.t + s.h, eps = 1e-9 * std::max(1.0, t_end);
  for (double i = std::floor((s.t + eps) / interval) + 1.0; i * interval < t_end - eps; ++i) {
    const double tau = i * interval, theta = (tau - s.t) / s.h;
    State xi = Dopri5DenseOutput<kN>(s.x, s.x_next, s.k, s.h_value, theta);
    model.Project(&xi);
    const T tau_value = WithValue(T(s.t_value + theta * s.h_value), tau);
    observer(ObservedTime<T, State, Observer>::Of(tau, tau_value), xi);
  }
}

// Calls `observer(t, x)` at t = 0 and after every accepted step (with the normalized state),
// and with dopri5 and opt.sample_interval > 0 also at the interval's multiples in between;
// the observer may evaluate the model itself if it needs controller diagnostics. t is a T
// when the observer takes one (see ObservedTime), else a double.
//
// Times are carried twice: as doubles, for every decision (breakpoints, step counts,
// faults), and as T, for the derivatives: a step that ends at a gait breakpoint k T/2 ends
// at a T that moves with the period, and with rk4 so do the steps before it that divide the
// span, so one Jet run sees the grid move with the period as a finite difference of two runs
// does (for double, the two copies are the same numbers). dopri5's other steps keep their
// double sizes (the error control's choices, piecewise constant in the parameters).
// Breakpoints closer than a tenth of sim.step to settle_time or to the end are merged into
// them (ClosedLoop::NextBreakpoint): otherwise a period whose breakpoint falls on one of them
// (T = 2 s with settle_time 20 s) would be a kink of every metric sampled on the grid
// (sup_error), as a perturbation of T either way puts a sliver step on a different side. A
// merged switch moves by at most that tenth of a step; the derivative is that of the merged
// grid.
template <class T, class Observer>
RunResult<T> RunClosedLoop(const ClosedLoop<T>& model, const ClosedLoopState<T>& x0,
                           const RunOptions& opt, Observer&& observer) {
  using State = ClosedLoopState<T>;
  RunResult<T> r;
  ClosedLoopWorkspace<T> ws;
  State x = x0;
  double t = 0.0;
  T t_value = T(0);  // t, as a T (see above)
  const double settle = model.settle_time();
  const double sin_max_attitude = std::sin(opt.max_attitude);
  const double tan_max_attitude = std::tan(opt.max_attitude);
  double max_abs_r20 = 0.0, max_roll_ratio = 0.0;  // see the attitude check below

  // Per-step bookkeeping on double values; returns false when the run must stop.
  auto after_step = [&](double t_new, const T& t_new_value, const State& x_new) -> bool {
    const bool finite = Values(x_new).allFinite();
    const bool trim_exists = ws.min_decoupler_slack > 0.0;  // the exact decoupler's
    r.min_decoupling_margin = std::min(r.min_decoupling_margin, ws.min_margin);
    // A step that went through a singular decoupling matrix (or produced a non-finite state)
    // is not a state of the vehicle: the run reports the last accepted one (t, x).
    const bool failed = !finite || !trim_exists || ws.min_margin < opt.min_decoupling_margin;
    const double t_kept = failed ? t : t_new;
    const T& t_kept_value = failed ? t_value : t_new_value;
    const State& x_kept = failed ? x : x_new;
    r.t_end = t_kept;
    r.final_state = x_kept;
    r.final_error = model.reference().At(t_kept_value).position -
                    x_kept.template segment<3>(StateIndex::kPosition);
    const Vec3<T>& e = r.final_error;
    if (!trim_exists) {
      r.status = RunStatus::kSingular;
      r.cause =
          "controller.decoupler exact: no roll and pitch produce the commanded horizontal "
          "acceleration at this tilt (u_x^2 + n_y^2 > 1, docs/exact_decoupler.md); a smaller "
          "position error or tilt, or another decoupler (in the step after t = " +
          std::to_string(t) + ")";
      return false;
    }
    if (!finite) {
      r.status = RunStatus::kDiverged;
      r.cause = "non-finite state in the step after t = " + std::to_string(t);
      return false;
    }
    if (ws.min_margin < opt.min_decoupling_margin) {
      r.status = RunStatus::kSingular;
      r.cause = "decoupling matrix near singular (normalized |det| " +
                std::to_string(ws.min_margin) + ") in the step after t = " + std::to_string(t);
      return false;
    }
    const Vec4<T> speed = x_new.template segment<4>(StateIndex::kRotorSpeed);
    for (int i = 0; i < 4; ++i) {
      // Eq. (16) needs varpi_1,3 < 0 and varpi_2,4 > 0 throughout.
      const double signed_speed = (i % 2 == 0 ? -1.0 : 1.0) * Value(speed[i]);
      const double min_speed = model.plant().rotor_min_speed;
      if (std::abs(Value(speed[i])) > r.max_rotor_speed) {
        using std::abs;
        r.max_rotor_speed = std::abs(Value(speed[i]));
        r.max_rotor_speed_value = abs(speed[i]);
      }
      if (signed_speed <= min_speed) {
        r.status = RunStatus::kDiverged;
        r.cause = "rotor " + std::to_string(i + 1) +
                  (min_speed == 0.0 ? " speed crossed zero"
                                    : " speed fell to plant.rotor.min_speed (" +
                                          std::to_string(min_speed) + " rad/s)");
        return false;
      }
    }
    // |pitch| <= m  <=>  |R20| <= sin m;  |roll| <= m  <=>  R22 > 0 and |R21| <= tan(m) R22
    // (m < pi/2; R's last row is (-sin pitch, sin roll cos pitch, cos roll cos pitch)). No
    // transcendental per step: the largest |R20| and |R21| / R22 become angles at the end.
    const Vec4<double> q = Values(Vec4<T>(x_new.template segment<4>(StateIndex::kQuaternion)));
    const double r20 = 2.0 * (q[1] * q[3] - q[0] * q[2]);
    const double r21 = 2.0 * (q[2] * q[3] + q[0] * q[1]);
    const double r22 = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]);
    max_abs_r20 = std::max(max_abs_r20, std::abs(r20));
    if (r22 > 0.0) max_roll_ratio = std::max(max_roll_ratio, std::abs(r21) / r22);
    if (std::abs(r20) > sin_max_attitude || !(r22 > 0.0) ||
        std::abs(r21) > tan_max_attitude * r22) {
      const Vec3<double> rpy = EulerFromRotation(RotationFromQuaternion<double>(q));
      const double tilt = std::max(std::abs(rpy[0]), std::abs(rpy[1]));
      r.max_attitude = std::max(r.max_attitude, tilt);
      r.status = RunStatus::kDiverged;
      r.cause =
          "attitude beyond sim.max_attitude (|roll| or |pitch| " + std::to_string(tilt) + " rad)";
      return false;
    }
    const double e_norm = Values(e).norm();
    if (e_norm > opt.max_position_error) {
      r.status = RunStatus::kDiverged;
      r.cause = "position error beyond sim.max_position_error (" + std::to_string(e_norm) + " m)";
      return false;
    }
    if (t_new >= settle) {
      using std::sqrt;
      const T planar = sqrt(e[0] * e[0] + e[1] * e[1]);
      if (Value(planar) > Value(r.sup_error)) r.sup_error = planar;
    }
    return true;
  };

  // Every run is bounded: at most opt.max_steps steps (accepted and rejected), and it stops
  // when *opt.stop is raised (a signal handler); both end the run with a status.
  auto may_continue = [&]() -> bool {
    if (opt.stop != nullptr && opt.stop->load(std::memory_order_relaxed)) {
      r.status = RunStatus::kInterrupted;
      r.cause = "interrupted at t = " + std::to_string(t);
      return false;
    }
    if (r.steps + r.rejected_steps >= opt.max_steps) {
      r.status = RunStatus::kStepLimit;
      r.cause = "reached sim.max_steps (" + std::to_string(opt.max_steps) +
                " steps) at t = " + std::to_string(t) +
                "; increase sim.max_steps, or loosen sim.rtol/sim.atol";
      return false;
    }
    return true;
  };

  const auto observe = [&] { observer(ObservedTime<T, State, Observer>::Of(t, t_value), x); };
  observe();
  bool running = after_step(0.0, t_value, x);
  double h_adaptive = opt.step;
  const double merge = 0.1 * opt.step;  // see above
  State x_new;
  Dopri5Stages<State> stages;
  Dopri5StepControl step_control;
  bool have_k1 = false;  // stages.k1 = f(t, x) on the coming step's piece (first same as last)
  const Reference<double> reference_values = ReferenceValues(model.reference());
  while (running && t < opt.duration) {
    double t_break = opt.duration;
    T t_break_value = T(opt.duration);
    if (opt.align_breakpoints) {
      T b_value;
      const double b = model.NextBreakpoint(t, merge, &b_value);
      if (b < t_break - merge) {  // one within `merge` of the end is merged into it
        t_break = b;
        t_break_value = b_value;
      }
    }
    if (opt.integrator == IntegratorType::kRk4) {
      // Equal steps that end exactly at the breakpoint, as many as make them closest to
      // opt.step. Rounding (rather than ceil) puts the jump of the step count at half-integer
      // span / step, away from the round values a schedule usually has: a gait period of
      // exactly 2 s with 5 ms steps sits at 200, where ceil would jump to 201 steps under a
      // perturbation of 1e-6 s and turn finite-difference derivatives into noise.
      const double t0 = t;
      const T t0_value = t_value;
      const double span = t_break - t0;
      // (Clamped before the conversion to long; the step cap ends such a run long before.)
      const double wanted = std::min(std::round(span / opt.step), 1e18);
      const long n = std::max(1L, static_cast<long>(wanted));
      const double h = span / static_cast<double>(n);
      // (As the double h bit for bit: a Jet quotient rounds differently.)
      const T h_value = WithValue((t_break_value - t0_value) / T(static_cast<double>(n)), h);
      for (long i = 1; i <= n && running; ++i) {
        if (!(running = may_continue())) break;
        const double t_next = (i == n) ? t_break : t0 + static_cast<double>(i) * h;
        const T t_next_value =
            (i == n) ? t_break_value : t0_value + T(static_cast<double>(i)) * h_value;
        Rk4Step(model, t_value, T(t_next_value - t_value), x, &x_new, &ws);
        model.Project(&x_new);
        ++r.steps;
        running = after_step(t_next, t_next_value, x_new);
        if (running) {
          x = x_new;
          t = t_next;
          t_value = t_next_value;
          observe();
        }
      }
    } else {
      while (running && t < t_break) {
        if (!(running = may_continue())) break;
        double h = std::min({h_adaptive, opt.max_step, t_break - t});
        // Do not leave a sliver before the breakpoint.
        if (t_break - (t + h) < 1e-3 * h) h = t_break - t;
        if (!(t + h > t)) {  // a step below the resolution of t would never end the run
          r.status = RunStatus::kDiverged;
          r.cause = "step size underflow at t = " + std::to_string(t);
          running = false;
          break;
        }
        // A rejected trial's stages may visit states far from the solution: they must not
        // count toward the smallest decoupling margin or the exact decoupler's trim slack
        // (either would stop the run singular).
        // The step that ends at the breakpoint ends at its T; the others have a fixed size.
        const bool to_break = h == t_break - t;
        const T h_value = to_break ? T(t_break_value - t_value) : T(h);
        if (!have_k1) {
          model.Derivative(t_value, t + 0.5 * h, x, &stages.k1, &ws);
          have_k1 = true;
          // f at the accepted state itself has no inverse ((20) fails at t = 0, or after a
          // switch): no step size cures that, and every trial would be rejected down to an
          // underflow. Stop singular with (t, x), as rk4 does after its step.
          if (ws.min_margin < opt.min_decoupling_margin || !(ws.min_decoupler_slack > 0.0)) {
            running = after_step(t, t_value, x);
            break;
          }
        }
        const double margin_before = ws.min_margin;
        const T margin_value_before = ws.min_margin_value;
        const double slack_before = ws.min_decoupler_slack;
        const double err =
            Dopri5Step(model, t_value, h_value, x, &stages, &x_new, &ws, opt.rtol, opt.atol);
        if (err > 1.0) {
          ws.min_margin = margin_before;
          ws.min_margin_value = margin_value_before;
          ws.min_decoupler_slack = slack_before;
        }
        if (err <= 1.0) {
          model.Project(&x_new);
          ++r.steps;
          const double t_next = to_break ? t_break : t + h;
          const T t_next_value = to_break ? t_break_value : T(t_value + h_value);
          running = after_step(t_next, t_next_value, x_new);
          if (running) {
            const AcceptedStep<T> step{t, h, t_value, h_value, x, x_new, stages};
            if (t_next > settle) {
              DenseSupError(model, reference_values, step, opt.sup_spacing, &r.sup_error);
            }
            DenseObserve(model, step, opt.sample_interval, observer);
            x = x_new;
            t = t_next;
            t_value = t_next_value;
            observe();
          }
          // The next step starts from f(t, x) = k7 unless the piece changes at a breakpoint
          // (or the projection may have clamped a rotor speed).
          have_k1 = t_next != t_break && !model.plant().rotor_limits;
          if (have_k1) stages.k1 = stages.k7;
          h_adaptive = NextAdaptiveStep(h, h_adaptive, opt.max_step, err, &step_control);
        } else {
          ++r.rejected_steps;
          h_adaptive = step_control.Next(h, err, false);
          if (h_adaptive < 1e-12 * std::max(1.0, t)) {
            r.status = RunStatus::kDiverged;
            r.cause = "step size underflow at t = " + std::to_string(t);
            r.t_end = t;
            running = false;
          }
        }
      }
    }
  }
  r.rhs_evaluations = ws.evaluations;
  r.min_decoupling_margin_value = ws.min_margin_value;
  r.max_attitude = std::max(
      r.max_attitude, std::max(std::asin(std::min(1.0, max_abs_r20)), std::atan(max_roll_ratio)));
  if (r.min_decoupling_margin == std::numeric_limits<double>::infinity()) {
    r.min_decoupling_margin = ws.min_margin;
  }
  r.ise = r.final_state[StateIndex::kIse];
  r.iae = r.final_state[StateIndex::kIae];
  r.effort = r.final_state[StateIndex::kEffort];
  r.rotor_saturation_time = r.final_state[StateIndex::kSaturationTime];
  r.max_tilt_rate = ws.max_tilt_rate;
  r.max_tilt_rate_value = ws.max_tilt_rate_value;
  r.max_rotor_acceleration = ws.max_rotor_acceleration;
  r.max_rotor_acceleration_value = ws.max_rotor_acceleration_value;
  return r;
}

}  // namespace tiltopt
