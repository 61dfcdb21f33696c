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
#include <vector>

#include "tiltopt/core/closed_loop.h"
#include "tiltopt/core/config.h"
#include "tiltopt/core/integrator.h"
#include "tiltopt/core/simulate.h"

namespace tiltopt {

enum class IntegratorType { kRk4, kDopri5, kDop853 };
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
  // dopri5, dop853: largest spacing of the dense-output samples that find sup_error inside
  // a step.
  double sup_spacing = 0.002;
  double soft_sup_width = 1e-4;  // m, see SimConfig
  // dopri5, dop853: when > 0, the observer also sees the dense output at the multiples of this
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

// Whether an observer of RunClosedLoop has StepStart(const T& decoupling_margin): rk4 steps
// call it with the decoupling margin of their first stage, f(t, x) at the state the observer
// was last called on (adaptive steps do not call it). Only the margin, not the workspace: it
// is what a lane of a lockstep batch (batched.h) can hand its run at no cost.
template <class T, class Observer, class = void>
struct ObservesStepStart : std::false_type {};
template <class T, class Observer>
struct ObservesStepStart<
    T, Observer,
    std::void_t<decltype(std::declval<Observer&>().StepStart(std::declval<const T&>()))>>
    : std::true_type {};

template <class T>
struct RunResult {
  RunStatus status = RunStatus::kOk;
  std::string cause;
  double t_end = 0.0;
  ClosedLoopState<T> final_state;
  Vec3<T> final_error;
  // Planar, over t >= settle_time: at step ends (rk4), on the dense output (dopri5, dop853).
  T sup_error = T(0);
  // The Kreisselmeier-Steinhauser maximum width ln(sum_k exp(|e_xy(t_k)| / width)) over the
  // step ends t_k >= settle_time (a smooth function of the parameters on rk4's fixed grid,
  // where sup_error has a kink wherever two instants tie): between the largest step-end
  // error and that plus width ln(number of step ends).
  T soft_sup_error = T(0);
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

// Step-size update after an accepted adaptive step of size h. A step cut short by a breakpoint
// (h below the step it was meant to be, `h_wanted`, capped at max_step) says nothing against
// that size: the next one starts from the larger of the two rather than shrinking.
inline double NextAdaptiveStep(double h, double h_wanted, double max_step, double err,
                               StepSizeControl* control) {
  const double next = control->Next(h, err, true);
  return h < std::min(h_wanted, max_step) ? std::max(next, h_wanted) : next;
}

// An accepted adaptive step from (t, x) to (t + h, x_next), t and h also as T (see
// RunClosedLoop: they move with the gait period when the step ends at a breakpoint), with
// f at both ends and the stages of the pair that took it (the other pointer null).
template <class T>
struct AcceptedStep {
  using State = ClosedLoopState<T>;
  double t, h;
  const T& t_value;
  const T& h_value;
  const State& x;
  const State& x_next;
  const State& f_start;  // f(t, x)
  const State& f_end;    // f(t + h, x_next)
  const Dopri5Stages<State>* dopri5;
  const Dop853Stages<State>* dop853;
};

// N components from `first` of a state, as scalar S (double: the values).
template <class S, int N, class State>
Eigen::Matrix<S, N, 1> SegmentAs(const State& v, int first) {
  Eigen::Matrix<S, N, 1> out;
  for (int i = 0; i < N; ++i) {
    if constexpr (std::is_same_v<S, double>) {
      out[i] = Value(v[first + i]);
    } else {
      out[i] = v[first + i];
    }
  }
  return out;
}

// The first N position components inside a dop853 step: the quintic Hermite through the
// position, its derivative (the velocity states) and its second derivative (f's velocity
// rows) at both ends, error O(h^6), with no evaluation (DOP853's own continuous extension
// needs three more per step).
template <class S, int N, class T>
QuinticHermite<S, N> PositionQuintic(const AcceptedStep<T>& s) {
  constexpr int p = StateIndex::kPosition, v = StateIndex::kVelocity;
  const auto seg = [](const ClosedLoopState<T>& x, int first) { return SegmentAs<S, N>(x, first); };
  const auto h = [&s] {  // the step as S: its double value, or its T
    if constexpr (std::is_same_v<S, double>) {
      return s.h;
    } else {
      return s.h_value;
    }
  }();
  return QuinticHermite<S, N>(seg(s.x, p), seg(s.x, v), seg(s.f_start, v), seg(s.x_next, p),
                              seg(s.x_next, v), seg(s.f_end, v), h);
}

// The reference's planar position at t0 + i dt for i = 0, 1, 2, ... in turn (the samples of
// DenseSupError): the circle's by turning the previous one by the angle of dt, one sin/cos
// pair for a whole step instead of one per sample. The rounding this accumulates (about i
// ulps of the radius) only moves the instant DenseSupError refines, never the error it
// reports, which it evaluates directly.
class PlanarReferenceWalk {
 public:
  PlanarReferenceWalk(const Reference<double>& reference, double t0, double dt)
      : reference_(reference), t0_(t0), dt_(dt) {
    if (reference.type != ReferenceType::kCircle) return;
    const double angle = reference.angular_rate * t0, turn = reference.angular_rate * dt;
    cos_ = std::cos(angle), sin_ = std::sin(angle);
    cos_turn_ = std::cos(turn), sin_turn_ = std::sin(turn);
  }

  Vec2<double> Next() {
    const Reference<double>& r = reference_;
    Vec2<double> xy = r.point.head<2>();
    if (r.type == ReferenceType::kLine) {
      xy += r.velocity.head<2>() * (t0_ + static_cast<double>(i_) * dt_);
    } else if (r.type == ReferenceType::kCircle) {
      xy += r.radius * Vec2<double>(cos_, sin_);
      const double c = cos_ * cos_turn_ - sin_ * sin_turn_;
      sin_ = sin_ * cos_turn_ + cos_ * sin_turn_;
      cos_ = c;
    }
    ++i_;
    return xy;
  }

 private:
  const Reference<double>& reference_;
  double t0_, dt_;
  long i_ = 0;
  double cos_ = 1.0, sin_ = 0.0, cos_turn_ = 1.0, sin_turn_ = 0.0;
};

// Raises *sup to the largest planar tracking error |e_xy| inside the accepted step, found on
// its dense output (planar(theta): the planar position at t + theta h in double; position(
// theta): the position in T): samples at most `spacing` apart, the largest refined to the
// vertex of the parabola through it and its neighbours (the error is smooth inside a step,
// which ends at the gait's breakpoints). The sampling and the choice of the instant use
// double values (the samples' squared errors are kept in *samples, a buffer the run reuses);
// the error at that instant is evaluated in T (by the envelope theorem, the derivative of a
// maximum is the partial one at its argmax).
template <class T, class Planar, class Position>
void SupOnDenseOutput(const ClosedLoop<T>& model, const Reference<double>& reference,
                      const AcceptedStep<T>& s, double spacing, std::vector<double>* samples,
                      T* sup, Planar&& planar, Position&& position) {
  const int n = std::max(2, static_cast<int>(std::ceil(s.h / spacing)));
  const double d = 1.0 / n;
  std::vector<double>& f = *samples;
  if (f.size() < static_cast<size_t>(n) + 1) f.resize(n + 1);
  PlanarReferenceWalk walk(reference, s.t, d * s.h);
  int best_i = 0;
  for (int i = 0; i <= n; ++i) {
    f[i] = (walk.Next() - planar(i * d)).squaredNorm();
    if (f[i] > f[best_i]) best_i = i;
  }
  // The parabola through the largest sample and its neighbours (the two nearest inside the
  // step when it is an end: the peak may lie just inside the step), fitted to |e_xy|.
  const int c = std::clamp(best_i, 1, n - 1);
  const double f_left = std::sqrt(f[c - 1]), f_mid = std::sqrt(f[c]), f_right = std::sqrt(f[c + 1]);
  const double curvature = f_left - 2.0 * f_mid + f_right;
  if (!(curvature < 0.0)) return;  // no interior maximum near the best sample
  const double theta =
      std::clamp(c * d + 0.5 * d * (f_left - f_right) / curvature, (c - 1) * d, (c + 1) * d);
  const double sup_value = Value(*sup);
  const Vec2<double> e_theta =
      reference.At(s.t + theta * s.h).position.template head<2>() - planar(theta);
  if (!(e_theta.squaredNorm() > sup_value * sup_value)) return;
  using std::sqrt;
  const Vec3<T> e =
      model.reference().At(T(s.t_value + theta * s.h_value)).position - position(theta);
  const T value = sqrt(e[0] * e[0] + e[1] * e[1]);
  if (Value(value) > Value(*sup)) *sup = value;
}

// SupOnDenseOutput on the step's dense output: dopri5's continuous extension, or for dop853
// the position's quintic Hermite (PositionQuintic).
template <class T>
void DenseSupError(const ClosedLoop<T>& model, const Reference<double>& reference,
                   const AcceptedStep<T>& s, double spacing, std::vector<double>* samples, T* sup) {
  using State = ClosedLoopState<T>;
  constexpr int p = StateIndex::kPosition;
  if (s.dopri5 == nullptr) {
    const QuinticHermite<double, 2> planar = PositionQuintic<double, 2>(s);
    const QuinticHermite<T, 3> position = PositionQuintic<T, 3>(s);
    SupOnDenseOutput(
        model, reference, s, spacing, samples, sup, [&](double th) { return planar.At(th); },
        [&](double th) { return position.At(th); });
    return;
  }
  const auto xy = [](const State& v) { return SegmentAs<double, 2>(v, p); };
  const Dopri5Stages<State>& k = *s.dopri5;
  Dopri5Stages<Vec2<double>> k2;
  k2.k1 = xy(k.k1), k2.k3 = xy(k.k3), k2.k4 = xy(k.k4), k2.k5 = xy(k.k5);
  k2.k6 = xy(k.k6), k2.k7 = xy(k.k7);
  const Dopri5Interpolant<double, 2> planar(xy(s.x), xy(s.x_next), k2, s.h);
  SupOnDenseOutput(
      model, reference, s, spacing, samples, sup, [&](double th) { return planar.At(th); },
      [&](double th) { return Dopri5DenseOutput<3>(s.x, s.x_next, k, s.h_value, th, p); });
}

// With interval > 0, calls observer(tau, x(tau)) on the dense output of the accepted step at
// each multiple tau of the interval in (t, t + h) (the step's end is the caller's call). The
// T time is the step's instant at the same fraction of it, with tau as its value. The dense
// output is dopri5's continuous extension (order 4), or DOP853's (order 7, three more
// evaluations on a scratch workspace, so that observing changes no monitor of the run).
template <class T, class Observer>
void DenseObserve(const ClosedLoop<T>& model, const AcceptedStep<T>& s, double interval,
                  Observer&& observer) {
  using State = ClosedLoopState<T>;
  if (!(interval > 0.0)) return;
  constexpr int kN = State::RowsAtCompileTime;
  const double t_end = s.t + s.h, eps = 1e-9 * std::max(1.0, t_end);
  const double first = std::floor((s.t + eps) / interval) + 1.0;
  if (!(first * interval < t_end - eps)) return;  // no multiple inside this step
  const auto observe_at = [&](const auto& dense) {
    for (double i = first; i * interval < t_end - eps; ++i) {
      const double tau = i * interval, theta = (tau - s.t) / s.h;
      State xi = dense.At(theta);
      model.Project(&xi);
      const T tau_value = WithValue(T(s.t_value + theta * s.h_value), tau);
      observer(ObservedTime<T, State, Observer>::Of(tau, tau_value), xi);
    }
  };
  if (s.dopri5 != nullptr) {
    observe_at(Dopri5Interpolant<T, kN>(s.x, s.x_next, *s.dopri5, s.h_value));
    return;
  }
  ClosedLoopWorkspace<T> scratch;
  observe_at(
      Dop853DenseOutput<State>(model, s.t_value, s.h_value, s.x, s.x_next, *s.dop853, &scratch));
}

// RK4's grid from t0 to a breakpoint: equal steps that end exactly at it, as many as make
// them closest to `step`. Rounding (rather than ceil) puts the jump of the step count at
// half-integer span / step, away from the round values a schedule usually has: a gait
// period of exactly 2 s with 5 ms steps sits at 200, where ceil would jump to 201 steps
// under a perturbation of 1e-6 s and turn finite-difference derivatives into noise.
struct Rk4Grid {
  double t0, t_break, h;
  long n;

  static Rk4Grid Of(double t0, double t_break, double step) {
    const double span = t_break - t0;
    // (Clamped before the conversion to long; the step cap ends such a run long before.)
    const double wanted = std::min(std::round(span / step), 1e18);
    const long n = std::max(1L, static_cast<long>(wanted));
    return {t0, t_break, span / static_cast<double>(n), n};
  }
  // The end of step i = 1..n.
  double At(long i) const { return i == n ? t_break : t0 + static_cast<double>(i) * h; }
};

namespace internal {

// One run of RunClosedLoop (below): the state it carries from step to step, and one member
// function per part of a step, so that each reads at once. Build it, call Run() once.
template <class T, class Observer>
class ClosedLoopRun {
 public:
  using State = ClosedLoopState<T>;

  ClosedLoopRun(const ClosedLoop<T>& model, const State& x0, const RunOptions& opt,
                Observer& observer)
      : model_(model),
        opt_(opt),
        observer_(observer),
        x_(x0),
        settle_(model.settle_time()),
        sin_max_attitude_(std::sin(opt.max_attitude)),
        tan_max_attitude_(std::tan(opt.max_attitude)),
        h_adaptive_(opt.step),
        merge_(0.1 * opt.step),
        step_control_(opt.integrator == IntegratorType::kDop853 ? StepSizeControl::Dop853()
                                                                : StepSizeControl::Dopri5()),
        reference_values_(ReferenceValues(model.reference())) {}

  RunResult<T> Run() {
    Start();
    while (running_ && t_ < opt_.duration) {
      T t_break_value;
      const double t_break = NextStop(t_, &t_break_value);
      if (opt_.integrator == IntegratorType::kRk4) {
        Rk4Piece(t_break, t_break_value);
      } else {
        AdaptivePiece(t_break, t_break_value);
      }
    }
    return Result();
  }

  // Where the piece of steps from t ends (also as a T): the next breakpoint, or the end.
  double NextStop(double t, T* value) const {
    *value = T(opt_.duration);
    if (!opt_.align_breakpoints) return opt_.duration;
    T b_value;
    const double b = model_.NextBreakpoint(t, merge_, &b_value);
    if (!(b < opt_.duration - merge_)) return opt_.duration;  // merged into the end
    *value = b_value;
    return b;
  }

  // A lockstep batch (batched.h) takes rk4 steps itself, for all its runs at once, and hands
  // each run its lane of each step: Start(), then StepStart() and TakeStep() while running(),
  // then Result(). A step goes through the checks and bookkeeping of a step of Rk4Piece, with
  // the monitors the lane's evaluations left in `lane` (VisitMonitors).
  void Start() {
    Observe();
    running_ = AfterStep(0.0, t_value_, x_);
  }
  bool running() const { return running_; }
  const State& state() const { return x_; }
  // The decoupling margin of the step's first stage in this lane (Rk4Piece's hook).
  void StepStart(const T& decoupling_margin) { ObserveStepStart(decoupling_margin); }
  void TakeStep(double t_next, const State& x_next, const ClosedLoopWorkspace<T>& lane) {
    static_assert(std::is_same_v<T, double>, "a batch's lanes are double runs");
    if (!(running_ = MayContinue())) return;
    VisitMonitors(lane, ws_, [](const auto& from, auto& to) { to = from; });
    x_new_ = x_next;
    ++r_.steps;
    running_ = AfterStep(t_next, t_next, x_new_);
    if (running_) Advance(t_next, t_next);
  }
  RunResult<T> Result() {
    Finish();
    return std::move(r_);
  }

 private:
  bool Stop(RunStatus status, std::string cause) {
    r_.status = status;
    r_.cause = std::move(cause);
    return false;
  }

  void Observe() { observer_(ObservedTime<T, State, Observer>::Of(t_, t_value_), x_); }
  void ObserveStepStart([[maybe_unused]] const T& decoupling_margin) {
    if constexpr (ObservesStepStart<T, Observer>::value) observer_.StepStart(decoupling_margin);
  }

  // The step to (t_next, x_new_) is accepted: it becomes the current state.
  void Advance(double t_next, const T& t_next_value) {
    x_ = x_new_;
    t_ = t_next;
    t_value_ = t_next_value;
    Observe();
  }

  // Per-step bookkeeping on double values; returns false when the run must stop.
  bool AfterStep(double t_new, const T& t_new_value, const State& x_new) {
    const bool finite = AllFinite(Values(x_new));
    const bool trim_exists = ws_.min_decoupler_slack > 0.0;  // the exact decoupler's
    r_.min_decoupling_margin = std::min(r_.min_decoupling_margin, ws_.min_margin);
    // A step that went through a singular decoupling matrix (or produced a non-finite state)
    // is not a state of the vehicle: the run reports the last accepted one (t, x).
    const bool failed = !finite || !trim_exists || ws_.min_margin < opt_.min_decoupling_margin;
    const T& t_kept_value = failed ? t_value_ : t_new_value;
    const State& x_kept = failed ? x_ : x_new;
    r_.t_end = failed ? t_ : t_new;
    r_.final_state = x_kept;
    r_.final_error = model_.reference().At(t_kept_value).position -
                     x_kept.template segment<3>(StateIndex::kPosition);
    if (!trim_exists) {
      return Stop(RunStatus::kSingular,
                  "controller.decoupler exact: no roll and pitch produce the commanded "
                  "horizontal acceleration at this tilt (u_x^2 + n_y^2 > 1, "
                  "docs/exact_decoupler.md); a smaller position error or tilt, or another "
                  "decoupler (in the step after t = " +
                      std::to_string(t_) + ")");
    }
    if (!finite) {
      return Stop(RunStatus::kDiverged,
                  "non-finite state in the step after t = " + std::to_string(t_));
    }
    if (ws_.min_margin < opt_.min_decoupling_margin) {
      return Stop(RunStatus::kSingular, "decoupling matrix near singular (normalized |det| " +
                                            std::to_string(ws_.min_margin) +
                                            ") in the step after t = " + std::to_string(t_));
    }
    return RotorSpeedsHold(x_new) && AttitudeHolds(x_new) && PositionErrorHolds(t_new);
  }

  bool RotorSpeedsHold(const State& x_new) {
    const Vec4<T> speed = x_new.template segment<4>(StateIndex::kRotorSpeed);
    for (int i = 0; i < 4; ++i) {
      // Eq. (16) needs varpi_1,3 < 0 and varpi_2,4 > 0 throughout.
      const double signed_speed = (i % 2 == 0 ? -1.0 : 1.0) * Value(speed[i]);
      const double min_speed = model_.plant().rotor_min_speed;
      if (std::abs(Value(speed[i])) > r_.max_rotor_speed) {
        using std::abs;
        r_.max_rotor_speed = std::abs(Value(speed[i]));
        r_.max_rotor_speed_value = abs(speed[i]);
      }
      if (signed_speed <= min_speed) {
        return Stop(RunStatus::kDiverged,
                    "rotor " + std::to_string(i + 1) +
                        (min_speed == 0.0 ? " speed crossed zero"
                                          : " speed fell to plant.rotor.min_speed (" +
                                                std::to_string(min_speed) + " rad/s)"));
      }
    }
    return true;
  }

  // |pitch| <= m  <=>  |R20| <= sin m;  |roll| <= m  <=>  R22 > 0 and |R21| <= tan(m) R22
  // (m < pi/2; R's last row is (-sin pitch, sin roll cos pitch, cos roll cos pitch)). No
  // transcendental per step: the largest |R20| and |R21| / R22 become angles in Finish().
  bool AttitudeHolds(const State& x_new) {
    const Vec4<double> q = Values(Vec4<T>(x_new.template segment<4>(StateIndex::kQuaternion)));
    const double r20 = 2.0 * (q[1] * q[3] - q[0] * q[2]);
    const double r21 = 2.0 * (q[2] * q[3] + q[0] * q[1]);
    const double r22 = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]);
    max_abs_r20_ = std::max(max_abs_r20_, std::abs(r20));
    if (r22 > 0.0) max_roll_ratio_ = std::max(max_roll_ratio_, std::abs(r21) / r22);
    if (std::abs(r20) <= sin_max_attitude_ && r22 > 0.0 &&
        std::abs(r21) <= tan_max_attitude_ * r22) {
      return true;
    }
    const Vec3<double> rpy = EulerFromRotation(RotationFromQuaternion<double>(q));
    const double tilt = std::max(std::abs(rpy[0]), std::abs(rpy[1]));
    r_.max_attitude = std::max(r_.max_attitude, tilt);
    return Stop(RunStatus::kDiverged, "attitude beyond sim.max_attitude (|roll| or |pitch| " +
                                          std::to_string(tilt) + " rad)");
  }

  // The error at the step end (r_.final_error): bounded, and its planar part raises
  // sup_error once the vehicle has settled.
  bool PositionErrorHolds(double t_new) {
    const Vec3<T>& e = r_.final_error;
    const double e_norm = Values(e).norm();
    if (e_norm > opt_.max_position_error) {
      return Stop(RunStatus::kDiverged, "position error beyond sim.max_position_error (" +
                                            std::to_string(e_norm) + " m)");
    }
    if (t_new >= settle_) {
      using std::sqrt;
      const T planar = sqrt(e[0] * e[0] + e[1] * e[1]);
      if (Value(planar) > Value(r_.sup_error)) r_.sup_error = planar;
      AddToSoftSup(planar);
    }
    return true;
  }

  // soft_sup_error as shift + width ln(soft_sup_sum_) with the shift the largest value so far
  // (a double: any constant gives the same function, and this one keeps exp() <= 1).
  void AddToSoftSup(const T& planar) {
    using std::exp;
    const double rho = 1.0 / opt_.soft_sup_width, v = Value(planar);
    if (v > soft_sup_shift_) {
      soft_sup_sum_ = soft_sup_sum_ * std::exp(rho * (soft_sup_shift_ - v));
      soft_sup_shift_ = v;
    }
    soft_sup_sum_ = soft_sup_sum_ + exp(rho * (planar - T(soft_sup_shift_)));
  }

  // Every run is bounded: at most opt.max_steps steps (accepted and rejected), and it stops
  // when *opt.stop is raised (a signal handler); both end the run with a status.
  bool MayContinue() {
    if (opt_.stop != nullptr && opt_.stop->load(std::memory_order_relaxed)) {
      return Stop(RunStatus::kInterrupted, "interrupted at t = " + std::to_string(t_));
    }
    if (r_.steps + r_.rejected_steps >= opt_.max_steps) {
      return Stop(RunStatus::kStepLimit, "reached sim.max_steps (" +
                                             std::to_string(opt_.max_steps) +
                                             " steps) at t = " + std::to_string(t_) +
                                             "; increase sim.max_steps, or loosen "
                                             "sim.rtol/sim.atol");
    }
    return true;
  }

  // rk4 from t to the breakpoint on the steps of Rk4Grid.
  void Rk4Piece(double t_break, const T& t_break_value) {
    const T t0_value = t_value_;
    const Rk4Grid grid = Rk4Grid::Of(t_, t_break, opt_.step);
    const long n = grid.n;
    // (As the double h bit for bit: a Jet quotient rounds differently.)
    const T h_value = WithValue((t_break_value - t0_value) / T(static_cast<double>(n)), grid.h);
    // Times without derivative (the period is not a parameter) step in double (Rk4Step).
    const bool plain_times = IsPlain(t0_value) && IsPlain(t_break_value);
    for (long i = 1; i <= n && running_; ++i) {
      if (!(running_ = MayContinue())) break;
      const double t_next = grid.At(i);
      const T t_next_value =
          (i == n) ? t_break_value : t0_value + T(static_cast<double>(i)) * h_value;
      const auto observe = [this](const ClosedLoopWorkspace<T>& ws) {
        ObserveStepStart(ws.decoupling_margin);
      };
      if (plain_times) {  // the same values as the T times below, in double
        Rk4Step(model_, Value(t_value_), Value(t_next_value) - Value(t_value_), x_, &x_new_, &ws_,
                &stages4_, observe);
      } else {
        Rk4Step(model_, t_value_, T(t_next_value - t_value_), x_, &x_new_, &ws_, &stages4_,
                observe);
      }
      model_.Project(&x_new_);
      ++r_.steps;
      running_ = AfterStep(t_next, t_next_value, x_new_);
      if (running_) Advance(t_next, t_next_value);
    }
  }

  // dopri5 or dop853 from t to the breakpoint: adaptive steps, the last one ending exactly at
  // it. A piece after a breakpoint starts with at most the first step of the previous such
  // piece (resized by its error norm, StepSizeControl::Elementary): the gait's switches
  // repeat the same transient every half period, and the step the smooth flight before the
  // switch wanted was rejected there 1-3 times (six evaluations each, with dopri5) on every
  // switch.
  void AdaptivePiece(double t_break, const T& t_break_value) {
    bool first_of_piece = t_ > 0.0;
    if (first_of_piece && h_after_break_ > 0.0) h_adaptive_ = std::min(h_adaptive_, h_after_break_);
    while (running_ && t_ < t_break) {
      if (!(running_ = MayContinue())) break;
      double h = std::min({h_adaptive_, opt_.max_step, t_break - t_});
      // Do not leave a sliver before the breakpoint.
      if (t_break - (t_ + h) < 1e-3 * h) h = t_break - t_;
      if (!(t_ + h > t_)) {  // a step below the resolution of t would never end the run
        running_ = Stop(RunStatus::kDiverged, "step size underflow at t = " + std::to_string(t_));
        break;
      }
      // The step that ends at the breakpoint ends at its T; the others have a fixed size.
      const bool to_break = h == t_break - t_;
      const T h_value = to_break ? T(t_break_value - t_value_) : T(h);
      if (!have_k1_ && !FirstStage(h)) break;
      const double err = AdaptiveTrial(h_value);
      if (err <= 1.0) {
        const double t_next = to_break ? t_break : t_ + h;
        AcceptAdaptive(h, h_value, t_next, to_break ? t_break_value : T(t_value_ + h_value), err);
        if (first_of_piece) h_after_break_ = step_control_.Elementary(h, err);
        first_of_piece = false;
        // The next step starts from f(t, x) at the step's end (first same as last) unless the
        // piece changes at a breakpoint (or the projection may have clamped a rotor speed).
        have_k1_ = t_next != t_break && !model_.plant().rotor_limits;
        if (have_k1_) StageAtStart() = StageAtEnd();
      } else {
        RejectAdaptive(h, err);
      }
    }
  }

  bool Dop853() const { return opt_.integrator == IntegratorType::kDop853; }
  // f(t, x) and f(t + h, x_next) of the method's stages.
  State& StageAtStart() { return Dop853() ? stages853_.k1 : stages_.k1; }
  const State& StageAtEnd() const { return Dop853() ? stages853_.k13 : stages_.k7; }

  // StageAtStart() = f(t, x) for a step of size h. False (and the run stopped singular with
  // (t, x), as rk4 does after its step) when f at the accepted state itself has no inverse
  // ((20) fails at t = 0, or after a switch): no step size cures that, and every trial
  // would be rejected down to an underflow.
  bool FirstStage(double h) {
    model_.Derivative(t_value_, t_ + 0.5 * h, x_, &StageAtStart(), &ws_);
    have_k1_ = true;
    if (ws_.min_margin < opt_.min_decoupling_margin || !(ws_.min_decoupler_slack > 0.0)) {
      running_ = AfterStep(t_, t_value_, x_);
      return false;
    }
    return true;
  }

  // One trial step into x_new_; returns its error norm (accepted when <= 1). A rejected
  // trial's stages may visit states far from the solution: they must not count toward the
  // smallest decoupling margin or the exact decoupler's trim slack (either would stop the
  // run singular), so a rejection restores both.
  double AdaptiveTrial(const T& h_value) {
    const double margin_before = ws_.min_margin;
    const T margin_value_before = ws_.min_margin_value;
    const double slack_before = ws_.min_decoupler_slack;
    const auto trial = [this](const auto& t, const auto& h) {
      return Dop853()
                 ? Dop853Step(model_, t, h, x_, &stages853_, &x_new_, &ws_, opt_.rtol, opt_.atol)
                 : Dopri5Step(model_, t, h, x_, &stages_, &x_new_, &ws_, opt_.rtol, opt_.atol);
    };
    // Times without derivative step in double (as Rk4Piece): the same values.
    const double err = IsPlain(t_value_) && IsPlain(h_value)
                           ? trial(Value(t_value_), Value(h_value))
                           : trial(t_value_, h_value);
    if (err > 1.0) {
      ws_.min_margin = margin_before;
      ws_.min_margin_value = margin_value_before;
      ws_.min_decoupler_slack = slack_before;
    }
    return err;
  }

  void AcceptAdaptive(double h, const T& h_value, double t_next, const T& t_next_value,
                      double err) {
    model_.Project(&x_new_);
    ++r_.steps;
    running_ = AfterStep(t_next, t_next_value, x_new_);
    if (running_) {
      const AcceptedStep<T> step{t_,
                                 h,
                                 t_value_,
                                 h_value,
                                 x_,
                                 x_new_,
                                 StageAtStart(),
                                 StageAtEnd(),
                                 Dop853() ? nullptr : &stages_,
                                 Dop853() ? &stages853_ : nullptr};
      if (t_next > settle_) {
        DenseSupError(model_, reference_values_, step, opt_.sup_spacing, &sup_samples_,
                      &r_.sup_error);
      }
      DenseObserve(model_, step, opt_.sample_interval, observer_);
      Advance(t_next, t_next_value);
    }
    h_adaptive_ = NextAdaptiveStep(h, h_adaptive_, opt_.max_step, err, &step_control_);
  }

  void RejectAdaptive(double h, double err) {
    ++r_.rejected_steps;
    h_adaptive_ = step_control_.Next(h, err, false);
    if (h_adaptive_ < 1e-12 * std::max(1.0, t_)) {
      running_ = Stop(RunStatus::kDiverged, "step size underflow at t = " + std::to_string(t_));
      r_.t_end = t_;
    }
  }

  // The totals the workspace and the per-step maxima hold, into the result.
  void Finish() {
    r_.rhs_evaluations = ws_.evaluations;
    r_.min_decoupling_margin_value = ws_.min_margin_value;
    r_.max_attitude = std::max(r_.max_attitude, std::max(std::asin(std::min(1.0, max_abs_r20_)),
                                                         std::atan(max_roll_ratio_)));
    if (r_.min_decoupling_margin == std::numeric_limits<double>::infinity()) {
      r_.min_decoupling_margin = ws_.min_margin;
    }
    if (Value(soft_sup_sum_) > 0.0) {
      using std::log;
      r_.soft_sup_error = T(soft_sup_shift_) + opt_.soft_sup_width * log(soft_sup_sum_);
    }
    r_.ise = r_.final_state[StateIndex::kIse];
    r_.iae = r_.final_state[StateIndex::kIae];
    r_.effort = r_.final_state[StateIndex::kEffort];
    r_.rotor_saturation_time = r_.final_state[StateIndex::kSaturationTime];
    r_.max_tilt_rate = ws_.max_tilt_rate;
    r_.max_tilt_rate_value = ws_.max_tilt_rate_value;
    r_.max_rotor_acceleration = ws_.max_rotor_acceleration;
    r_.max_rotor_acceleration_value = ws_.max_rotor_acceleration_value;
  }

  const ClosedLoop<T>& model_;
  const RunOptions& opt_;
  Observer& observer_;
  RunResult<T> r_;
  ClosedLoopWorkspace<T> ws_;
  State x_, x_new_;
  double t_ = 0.0;
  T t_value_ = T(0);  // t, as a T (see RunClosedLoop)
  bool running_ = true;
  const double settle_;
  const double sin_max_attitude_, tan_max_attitude_;
  double max_abs_r20_ = 0.0, max_roll_ratio_ = 0.0;  // see AttitudeHolds
  double h_adaptive_;
  double h_after_break_ = 0.0;  // the first trial after a breakpoint (0: none yet), see
                                // AdaptivePiece
  const double merge_;          // see RunClosedLoop
  StepSizeControl step_control_;
  Rk4Stages<State> stages4_;       // rk4's
  Dopri5Stages<State> stages_;     // dopri5's
  Dop853Stages<State> stages853_;  // dop853's
  bool have_k1_ = false;           // StageAtStart() = f(t, x) on the coming step's piece (FSAL)
  const Reference<double> reference_values_;
  std::vector<double> sup_samples_;                                   // DenseSupError's buffer
  double soft_sup_shift_ = -std::numeric_limits<double>::infinity();  // see AddToSoftSup
  T soft_sup_sum_ = T(0);
};

}  // namespace internal

// Calls `observer(t, x)` at t = 0 and after every accepted step (with the normalized state),
// and with dopri5 or dop853 and opt.sample_interval > 0 also at the interval's multiples in
// between;
// the observer may evaluate the model itself if it needs controller diagnostics, or, with
// a StepStart member (ObservesStepStart), read the margin of each rk4 step's first stage. t is a
// T when the observer takes one (see ObservedTime), else a double.
//
// Times are carried twice: as doubles, for every decision (breakpoints, step counts,
// faults), and as T, for the derivatives: a step that ends at a gait breakpoint k T/2 ends
// at a T that moves with the period, and with rk4 so do the steps before it that divide the
// span, so one Jet run sees the grid move with the period as a finite difference of two runs
// does (for double, the two copies are the same numbers). Adaptive steps that do not end at
// a breakpoint keep their double sizes (the error control's choices, piecewise constant in the
// parameters). Breakpoints closer than a tenth of sim.step to settle_time or to the end are merged
// into them (ClosedLoop::NextBreakpoint): otherwise a period whose breakpoint falls on one of them
// (T = 2 s with settle_time 20 s) would be a kink of every metric sampled on the grid
// (sup_error), as a perturbation of T either way puts a sliver step on a different side. A
// merged switch moves by at most that tenth of a step; the derivative is that of the merged
// grid.
template <class T, class Observer>
RunResult<T> RunClosedLoop(const ClosedLoop<T>& model, const ClosedLoopState<T>& x0,
                           const RunOptions& opt, Observer&& observer) {
  return internal::ClosedLoopRun<T, std::remove_reference_t<Observer>>(model, x0, opt, observer)
      .Run();
}

}  // namespace tiltopt
