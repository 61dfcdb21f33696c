// The closed loop: the dynamics (1)-(6) driven by the controller of section 3, as one
// right-hand side x' = f(t, x) over a flat state vector.
//
// Model/data split (as Crocoddyl's): ClosedLoop is immutable after construction and can be
// shared by parallel runs; everything an evaluation writes goes to a ClosedLoopWorkspace.
#pragma once

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <type_traits>

#include "tiltopt/core/config.h"
#include "tiltopt/core/controller.h"
#include "tiltopt/core/gait.h"
#include "tiltopt/core/plant.h"
#include "tiltopt/core/reference.h"
#include "tiltopt/core/types.h"
#include "tiltopt/core/vehicle.h"

namespace tiltopt {

// Layout of the state vector.
struct StateIndex {
  static constexpr int kPosition = 0;     // P, world [m]
  static constexpr int kVelocity = 3;     // P', world [m/s]
  static constexpr int kQuaternion = 6;   // q_WB = (w, x, y, z), unit
  static constexpr int kOmega = 10;       // omega_B [rad/s]
  static constexpr int kRotorSpeed = 13;  // signed varpi_i [rad/s]
  // Running integrals of the cost over t >= settle_time, carried as states so that the
  // integrator computes them to its own order.
  static constexpr int kIse = 17;     // int |e|^2 dt
  static constexpr int kIae = 18;     // int |e| dt
  static constexpr int kEffort = 19;  // int |U|^2 dt
  // The plant's servo angles alpha_i (rad) and the time a rotor limit was active (s). With
  // an ideal plant they stay constant and out of the adaptive error norm.
  static constexpr int kTilt = 20;
  static constexpr int kSaturationTime = 24;
  static constexpr int kSize = 25;
  static constexpr int kModelSize = 20;  // the states of the paper's model
};

template <class T>
using ClosedLoopState = Eigen::Matrix<T, StateIndex::kSize, 1>;

// Rotation matrix of a quaternion (w, x, y, z), normalized on the fly so that the small
// drift of |q| between projections does not leak into R.
template <class T>
Mat3<T> RotationFromQuaternion(const Vec4<T>& q) {
  const T w = q[0], x = q[1], y = q[2], z = q[3];
  const T s = T(2) / (w * w + x * x + y * y + z * z);
  Mat3<T> r;
  r << T(1) - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y),  //
      s * (x * y + w * z), T(1) - s * (x * x + z * z), s * (y * z - w * x),   //
      s * (x * z - w * y), s * (y * z + w * x), T(1) - s * (x * x + y * y);
  return r;
}

// Z-Y-X Euler angles (roll, pitch, yaw) of R, the convention of eq. (2).
template <class T>
Vec3<T> EulerFromRotation(const Mat3<T>& r) {
  using std::atan2;
  using std::sqrt;
  return Vec3<T>(atan2(r(2, 1), r(2, 2)),
                 atan2(-r(2, 0), sqrt(r(2, 1) * r(2, 1) + r(2, 2) * r(2, 2))),
                 atan2(r(1, 0), r(0, 0)));
}

// Roll and pitch of R on the hot path. A run stops once |roll| or |pitch| exceeds
// sim.max_attitude < pi/2, so cos(roll) cos(pitch) = R22 > 0 and cos(pitch) > 0 there, and
// atan(R21 / R22) and asin(-R20) equal the atan2 forms of EulerFromRotation at about a third
// of the cost (glibc's atan2 was 40% of a right-hand-side evaluation).
template <class T>
Vec2<T> RollPitchFromRotation(const Mat3<T>& r) {
  using std::asin;
  using std::atan;
  return Vec2<T>(atan(r(2, 1) / r(2, 2)), asin(-r(2, 0)));
}

template <class T>
Vec4<T> QuaternionFromEuler(const Vec3<T>& rpy) {
  using std::cos;
  using std::sin;
  const T cr = cos(rpy[0] / T(2)), sr = sin(rpy[0] / T(2));
  const T cp = cos(rpy[1] / T(2)), sp = sin(rpy[1] / T(2));
  const T cy = cos(rpy[2] / T(2)), sy = sin(rpy[2] / T(2));
  return Vec4<T>(cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                 cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy);
}

// What an evaluation of the right-hand side leaves behind (for diagnostics, samples and
// fault detection), plus counters.
template <class T>
struct ClosedLoopWorkspace {
  PlantView<T> plant;  // what the controller reads (its model's y'' and Z'')
  ControlOutput<T> control;
  ReferencePoint<T> reference;
  Vec4<T> alpha;                         // actual tilt angles (the servos')
  Vec4<T> alpha_command;                 // the gait's
  Vec4<T> tilt_rate;                     // alpha' (zero for an ideal servo)
  Vec4<T> rotor_acceleration;            // U the plant applied (clipped)
  TiltTerms<T> tilt_scratch;             // tilt terms of a time-varying tilt
  TiltTerms<double> tilt_scratch_plain;  // its double values, when plain
  // The double values of the current evaluation's tilt terms when they carry no derivative
  // (a Jet run's plain gait, see ClosedLoop::GaitTiltTerms), else null: for TiltTimes.
  const TiltTerms<double>* tilt_plain = nullptr;
  PlantTiltTerms<T> plant_scratch;                // the plant's, likewise
  PlantTiltTerms<double> plant_scratch_plain;     // its double values, when plain
  Vec3<T> plant_acceleration, plant_omega_B_dot;  // the plant's (1) and (4)
  T decoupling_margin = T(0);                     // |det Delta| / |det Delta_nominal|
  // Over all evaluations since the last reset (the min/max select one evaluation, whose
  // derivative the T copy keeps); ValueType<T> is double, or one per lane in a batch:
  using Real = ValueType<T>;
  long evaluations = 0;
  Real min_margin = Real(std::numeric_limits<double>::infinity());
  T min_margin_value = T(std::numeric_limits<double>::infinity());  // the same, as a T
  Real max_tilt_rate = Real(0.0);                                   // rad/s, max_i |alpha_i'|
  T max_tilt_rate_value = T(0);
  Real max_rotor_acceleration = Real(0.0);  // rad/s^2, max_i |U_i| applied
  T max_rotor_acceleration_value = T(0);
  Real min_decoupler_slack = Real(std::numeric_limits<double>::infinity());  // exact decoupler

  // What tilt_scratch was computed for, with an ideal servo on the continuous cat trot (see
  // ClosedLoop::ContinuousTilt): the model, t and the gait's piece.
  const void* tilt_owner = nullptr;
  double tilt_time = 0.0, tilt_piece = 0.0;
  // plant_scratch is of tilt_scratch's angles: reused while ContinuousTilt reuses those.
  bool plant_scratch_current = false;
};

// f(a.m, b.m) for each monitor m of two workspaces (the list above, once): copies them, or
// takes one lane of a batch's (lanes.h).
template <class A, class B, class F>
void VisitMonitors(A& a, B& b, F&& f) {
  f(a.evaluations, b.evaluations);
  f(a.min_margin, b.min_margin);
  f(a.min_margin_value, b.min_margin_value);
  f(a.max_tilt_rate, b.max_tilt_rate);
  f(a.max_tilt_rate_value, b.max_tilt_rate_value);
  f(a.max_rotor_acceleration, b.max_rotor_acceleration);
  f(a.max_rotor_acceleration_value, b.max_rotor_acceleration_value);
  f(a.min_decoupler_slack, b.min_decoupler_slack);
}

template <class T>
class ClosedLoop {
 public:
  using State = ClosedLoopState<T>;

  // A plant that is the controller's model (`vehicle`) exactly.
  ClosedLoop(const Vehicle<T>& vehicle, const Gait<T>& gait, const ControllerParams<T>& control,
             const Reference<T>& reference, double settle_time)
      : ClosedLoop(vehicle, gait, control, reference, settle_time, Plant<T>::Ideal(vehicle)) {}

  // `vehicle` is the controller's model, `plant` what is simulated.
  ClosedLoop(const Vehicle<T>& vehicle, const Gait<T>& gait, const ControllerParams<T>& control,
             const Reference<T>& reference, double settle_time, const Plant<T>& plant)
      : vehicle_(vehicle),
        gait_(gait),
        control_(control),
        reference_(reference),
        plant_(plant),
        settle_time_(settle_time) {
    // First: the caches below take the double model's terms when these hold.
    plain_model_ = !std::is_same_v<T, double> && PlainVehicle(vehicle_, &plain_vehicle_);
    plain_tilt_ = plain_model_ && PlainGait(gait_, &plain_gait_);
    factors_ = ControlFactors<T>::Of(vehicle_, control_);
    plain_factors_ =
        kTakesDoubleFactors<T> && plain_model_ && factors_.PlainValues(&plain_factor_values_);
    plain_plant_terms_ = kTakesDoubleFactors<T> && plain_tilt_ && plant_.separate_body &&
                         PlainVehicle(plant_.body, &plain_plant_.body) &&
                         PlainCopy(plant_.center_of_mass, &plain_plant_.center_of_mass);
    // With ideal servos, a fixed gait visits one tilt vector and the instant switch two
    // (rho = +A and rho = -A): their terms are computed once.
    if (plant_.ideal_servo && gait_.type == GaitType::kFixed) {
      CacheTilt(0, gait_.fixed_angles);
    } else if (plant_.ideal_servo && gait_.type == GaitType::kCatTrotInstant) {
      CacheTilt(0, gait_.Tilt(0.0, 0.0));
      CacheTilt(1, -gait_.Tilt(0.0, 0.0));
    }
    ideal_tilt_rate_ = gait_.MaxTiltRate();
    // Normalization of the decoupling margin: |det Delta| of an untilted, level vehicle at
    // its hover rotor speed, so the margin reads 1 there.
    const TiltTerms<T> untilted = TiltTerms<T>::Compute(vehicle_, Vec4<T>::Zero());
    PlantView<T> hover;
    hover.R_WB.setIdentity();
    const T speed = vehicle_.HoverRotorSpeed();
    hover.rotor_speed << -speed, speed, -speed, speed;
    hover.position.setZero();
    hover.velocity.setZero();
    hover.roll_pitch.setZero();
    hover.omega_B.setZero();
    hover.omega_B_dot.setZero();
    hover.acceleration.setZero();
    hover.thrust_B.setZero();
    hover.tilt_rate.setZero();
    ReferencePoint<T> rest{Vec3<T>::Zero(), Vec3<T>::Zero(), Vec3<T>::Zero()};
    using std::abs;
    ControlOutput<T> at_hover;
    ComputeControl(vehicle_, control_, untilted, hover, rest, nullptr, factors_, nullptr,
                   &at_hover);
    nominal_determinant_ = abs(at_hover.determinant);
    plain_nominal_determinant_ =
        kTakesDoubleFactors<T> && PlainCopy(nominal_determinant_, &nominal_determinant_value_);
  }

  static ClosedLoop FromConfig(const Config& c) {
    return ClosedLoop(Vehicle<T>::FromConfig(c.vehicle), Gait<T>::FromConfig(c.gait),
                      ControllerParams<T>::FromConfig(c.controller, c.reference),
                      Reference<T>::FromConfig(c.reference), c.sim.settle_time,
                      Plant<T>::FromConfig(c.plant, c.vehicle));
  }

  State InitialState(const InitialConfig& init) const {
    State x = State::Zero();
    x.template segment<3>(StateIndex::kPosition) = init.position.cast<T>();
    x.template segment<3>(StateIndex::kVelocity) = init.velocity.cast<T>();
    x.template segment<4>(StateIndex::kQuaternion) =
        QuaternionFromEuler<T>(init.attitude.cast<T>());
    x.template segment<3>(StateIndex::kOmega) = init.body_rates.cast<T>();
    x.template segment<4>(StateIndex::kRotorSpeed) = init.rotor_speed.cast<T>();
    x.template segment<4>(StateIndex::kTilt) = gait_.Tilt(0.0, 0.0);  // servos at rest
    return x;
  }

  // x' = f(t, x). `t_select` picks the piece of a piecewise gait (see Gait::Tilt). t is a
  // double or a T (a run whose step ends move with the gait period, see RunClosedLoop).
  template <class Time>
  void Derivative(const Time& t, double t_select, const State& x, State* xdot,
                  ClosedLoopWorkspace<T>* ws) const {
    using std::abs;
    PlantView<T>& p = ws->plant;
    const Vec4<T> q = x.template segment<4>(StateIndex::kQuaternion);
    ReadState(x, q, &p);

    const TiltTerms<T>& tilt = TiltAt(t, t_select, x, ws);
    ws->alpha = tilt.alpha;
    if (control_.decoupler == DecouplerType::kExact) {  // the only reader of alpha'
      p.tilt_moves = gait_.TimeVarying() || !plant_.ideal_servo;
      p.tilt_rate = plant_.ideal_servo ? gait_.TiltRate(t, t_select) : ws->tilt_rate;
    }

    // w_i = varpi_i |varpi_i|, eq. (1). The controller's model of (1) and (4):
    Vec4<T> w;
    for (int i = 0; i < 4; ++i) w[i] = p.rotor_speed[i] * abs(p.rotor_speed[i]);
    const TiltTerms<double>* plain = ws->tilt_plain;
    p.thrust_B = TiltTimes(tilt.thrust, plain ? &plain->thrust : nullptr, w);
    p.omega_B_dot = TiltTimes(tilt.torque_per_inertia, plain ? &plain->torque_per_inertia : nullptr,
                              w);  // (4)
    Acceleration(p.R_WB, p.thrust_B, vehicle_, plain_model_ ? &plain_vehicle_ : nullptr,
                 &p.acceleration);  // (1)

    reference_.At(t, &ws->reference);
    ComputeControl(vehicle_, control_, tilt, p, ws->reference, plain, factors_,
                   plain_factors_ ? &plain_factor_values_ : nullptr, &ws->control);
    ws->decoupling_margin =
        Quotient(abs(ws->control.determinant), nominal_determinant_,
                 plain_nominal_determinant_ ? &nominal_determinant_value_ : nullptr);
    const ValueType<T> slack = Value(ws->control.decoupler_slack);  // std::min's choice:
    ws->min_decoupler_slack =
        Select(slack < ws->min_decoupler_slack, slack, ws->min_decoupler_slack);
    ++ws->evaluations;
    // Selecting the smallest evaluation keeps its derivative (the min of smooth values).
    KeepSmaller(
        Value(ws->decoupling_margin), [&] { return ws->decoupling_margin; }, &ws->min_margin,
        &ws->min_margin_value);

    // What the plant does: its own (1) and (4) where it is not the model, its rotor limits.
    const Vec3<T>* acceleration = &p.acceleration;
    const Vec3<T>* omega_B_dot = &p.omega_B_dot;
    if (plant_.separate_body) {
      PlantDynamics(tilt, t_select, w, ws);
      acceleration = &ws->plant_acceleration;
      omega_B_dot = &ws->plant_omega_B_dot;
    }
    const Vec4<T>* rotor_acceleration = &ws->control.rotor_acceleration;
    MaskType<T> rotor_limited(false);
    if (plant_.rotor_limits) {
      ws->rotor_acceleration = ws->control.rotor_acceleration;
      rotor_limited = plant_.ClipRotorAcceleration(p.rotor_speed, &ws->rotor_acceleration);
      rotor_acceleration = &ws->rotor_acceleration;
    }
    TrackActuators(*rotor_acceleration, ws);

    xdot->template segment<3>(StateIndex::kPosition) = p.velocity;
    xdot->template segment<3>(StateIndex::kVelocity) = *acceleration;
    // q' = q (x) (0, omega_B) / 2, the quaternion form of (6).
    const Vec3<T>& om = p.omega_B;
    (*xdot)[StateIndex::kQuaternion + 0] = -(q[1] * om[0] + q[2] * om[1] + q[3] * om[2]) * 0.5;
    (*xdot)[StateIndex::kQuaternion + 1] = (q[0] * om[0] + q[2] * om[2] - q[3] * om[1]) * 0.5;
    (*xdot)[StateIndex::kQuaternion + 2] = (q[0] * om[1] + q[3] * om[0] - q[1] * om[2]) * 0.5;
    (*xdot)[StateIndex::kQuaternion + 3] = (q[0] * om[2] + q[1] * om[1] - q[2] * om[0]) * 0.5;
    xdot->template segment<3>(StateIndex::kOmega) = *omega_B_dot;
    xdot->template segment<4>(StateIndex::kRotorSpeed) = *rotor_acceleration;
    xdot->template segment<4>(StateIndex::kTilt) = ws->tilt_rate;
    (*xdot)[StateIndex::kSaturationTime] = Select(rotor_limited, T(1.0), T(0.0));
    CostRates(t_select, ws->reference.position - p.position, *rotor_acceleration, xdot);
  }

  // The plant's position, velocity, attitude (R_WB from the unit quaternion q, and its roll
  // and pitch), body rates and rotor speeds from the state.
  static void ReadState(const State& x, const Vec4<T>& q, PlantView<T>* p) {
    p->position = x.template segment<3>(StateIndex::kPosition);
    p->velocity = x.template segment<3>(StateIndex::kVelocity);
    p->R_WB = RotationFromQuaternion(q);
    p->roll_pitch = RollPitchFromRotation(p->R_WB);
    p->omega_B = x.template segment<3>(StateIndex::kOmega);
    p->rotor_speed = x.template segment<4>(StateIndex::kRotorSpeed);
  }

  // The cost integrands of the position error e and the rotor accelerations, switched on by
  // the piece selector so that settle_time (a breakpoint of the integration) starts the
  // window exactly.
  void CostRates(double t_select, const Vec3<T>& e, const Vec4<T>& rotor_acceleration,
                 State* xdot) const {
    using std::sqrt;
    const double in_window = t_select >= settle_time_ ? 1.0 : 0.0;
    const T e2 = e.squaredNorm();
    (*xdot)[StateIndex::kIse] = in_window * e2;
    // sqrt has an infinite derivative at 0; |e| = 0 exactly only at a perfect start.
    (*xdot)[StateIndex::kIae] = in_window * sqrt(e2 + T(1e-300));
    (*xdot)[StateIndex::kEffort] = in_window * rotor_acceleration.squaredNorm();
  }

  // Projection after an accepted step: keep q a unit quaternion (the ODE preserves |q|; the
  // integrator only nearly does).
  static void Normalize(State* x) {
    auto q = x->template segment<4>(StateIndex::kQuaternion);
    using std::sqrt;
    const T n = sqrt(q.squaredNorm());
    q /= n;
  }

  // Normalize, and the plant's rotor speed limit (see plant.h).
  void Project(State* x) const {
    Normalize(x);
    if (!plant_.rotor_limits) return;
    Vec4<T> speed = x->template segment<4>(StateIndex::kRotorSpeed);
    plant_.ProjectRotorSpeed(&speed);
    x->template segment<4>(StateIndex::kRotorSpeed) = speed;
  }

  // How many leading states move (integrator.h): the servo and saturation states only with
  // lagging servos or rotor limits. Ideal ones stay constant: out of the adaptive error norm
  // (so an ideal plant takes the steps of the paper's model) and of a Jet state's
  // Dormand-Prince sums (integrator.h's Advance).
  int MovingStates() const {
    return plant_.ideal_servo && !plant_.rotor_limits ? StateIndex::kModelSize : StateIndex::kSize;
  }

  // The next instant after t where f is not smooth in t: a gait switch or kink, or the
  // start of the cost window.
  double NextBreakpoint(double t) const {
    T unused;
    return NextBreakpoint(t, 0.0, &unused);
  }
  // The same, also as a T in *value, whose derivative says how the instant moves with the
  // parameters: a gait breakpoint k T/2 with the period, settle_time not at all. A gait
  // breakpoint within `merge` of settle_time is merged into it (the cost window starts at a
  // fixed instant), and one within `merge` after t was merged into t: no sliver steps, and a
  // grid whose structure does not change when the period moves a breakpoint across
  // settle_time by less than `merge` (see RunClosedLoop). Two gait breakpoints within `merge`
  // of each other (rotors whose phases nearly agree) are merged into their midpoint, which
  // moves smoothly as the phases cross (Gait's coincident breakpoints give the same mean).
  double NextBreakpoint(double t, double merge, T* value) const {
    double b = gait_.NextBreakpoint(t, value);
    while (b - t <= merge) b = gait_.NextBreakpoint(b, value);
    if (merge > 0.0) {
      T after_value;
      const double after = gait_.NextBreakpoint(b, &after_value);
      if (after - b <= merge) {
        b = b + 0.5 * (after - b);
        *value = *value + T(0.5) * (after_value - *value);
      }
    }
    if (settle_time_ > t && settle_time_ <= b + merge) {
      b = settle_time_;
      *value = T(settle_time_);
    }
    return b;
  }

  const Vehicle<T>& vehicle() const { return vehicle_; }
  const Plant<T>& plant() const { return plant_; }
  const Gait<T>& gait() const { return gait_; }
  const ControllerParams<T>& controller() const { return control_; }
  const Reference<T>& reference() const { return reference_; }
  double settle_time() const { return settle_time_; }
  const T& nominal_determinant() const { return nominal_determinant_; }

 private:
  // The controller's tilt terms at the actual tilt; sets the command and the servo rates.
  // Inlined by force: once templated on the time, GCC 12 stopped inlining it into
  // Derivative, which cost the double RK4 run about 20 instructions per evaluation (1.8 %
  // of a fixed-gait line flight, callgrind) for a call that mostly returns a cached value.
  template <class Time>
  [[gnu::always_inline]] inline const TiltTerms<T>& TiltAt(const Time& t, double t_select,
                                                           const State& x,
                                                           ClosedLoopWorkspace<T>* ws) const {
    if (!plant_.ideal_servo) {
      ws->alpha_command = gait_.Tilt(t, t_select);
      const Vec4<T> alpha = x.template segment<4>(StateIndex::kTilt);
      ws->tilt_rate = plant_.ServoRate(ws->alpha_command, alpha);
      ws->tilt_scratch = TiltTerms<T>::Compute(vehicle_, alpha);
      ws->tilt_plain = nullptr;  // the servos' angles are states
      ws->tilt_owner = nullptr;  // not ContinuousTilt's
      ws->plant_scratch_current = false;
      return ws->tilt_scratch;
    }
    ws->tilt_rate.setZero();
    KeepLarger(
        Value(ideal_tilt_rate_), [&] { return ideal_tilt_rate_; }, &ws->max_tilt_rate,
        &ws->max_tilt_rate_value);
    const TiltTerms<T>* tilt = &ws->tilt_scratch;
    const TiltTerms<double>* plain = &ws->tilt_scratch_plain;
    switch (gait_.type) {
      case GaitType::kFixed:
        tilt = &cached_[0];
        plain = &cached_plain_[0];
        break;
      case GaitType::kCatTrotInstant:
        tilt = &cached_[gait_.InFirstHalf(t_select) ? 0 : 1];
        plain = &cached_plain_[gait_.InFirstHalf(t_select) ? 0 : 1];
        break;
      case GaitType::kCatTrotContinuous:
        ContinuousTilt(t, t_select, ws);
        break;
      case GaitType::kPeriodic:
        GaitTiltTerms(t, ws, [t_select](const auto& v, const auto& g, auto time) {
          using S = std::decay_t<decltype(v.mass)>;
          return TiltTerms<S>::Compute(v, g.Tilt(time, t_select));
        });
        ws->tilt_owner = nullptr;  // not ContinuousTilt's
        ws->plant_scratch_current = false;
        break;
    }
    ws->tilt_plain = kTakesDoubleFactors<T> && plain_tilt_ ? plain : nullptr;
    ws->alpha_command = tilt->alpha;
    return *tilt;
  }

  // The continuous cat trot's tilt terms into ws->tilt_scratch, computed once per (t, piece
  // of (34)): an RK4 step's two middle stages share t + h/2, and its last stage is the next
  // step's first. The same t and piece give the same rho bit for bit (Gait::Rho depends on
  // t, floor(t_select / T) and the half only), so reusing them changes no result.
  template <class Time>
  void ContinuousTilt(const Time& t, double t_select, ClosedLoopWorkspace<T>* ws) const {
    const double period = Shared(gait_.period);
    const double piece =
        2.0 * std::floor(t_select / period) + (gait_.InFirstHalf(t_select) ? 0 : 1);
    const double t_value = Value(t);
    if (ws->tilt_owner == this && ws->tilt_time == t_value && ws->tilt_piece == piece) return;
    GaitTiltTerms(t, ws, [t_select](const auto& v, const auto& g, auto time) {
      using S = std::decay_t<decltype(v.mass)>;
      return TiltTerms<S>::CatTrot(v, g.Rho(time, t_select));
    });
    ws->tilt_owner = this;
    ws->plant_scratch_current = false;
    ws->tilt_time = t_value;
    ws->tilt_piece = piece;
  }

  // terms(vehicle, gait, t): the tilt terms of the gait's own tilt at t (ideal servos), which
  // depend on t, the gait and the controller's model only. When these are plain (no
  // derivative: a Jet run seeded on gains; in a batch, the same in every lane, as the
  // controller's model and gait are) the terms are computed once in double and promoted:
  // one double evaluation instead of one in Jet arithmetic or one per lane, the same numbers
  // (a batch's lanes bit for bit; a Jet's derivatives zero as before, its values those of
  // the double run). A run's times carry only the gait's derivatives, so t is plain then.
  // Into ws->tilt_scratch; the double terms stay in ws->tilt_scratch_plain (a Jet run's
  // TiltTimes reads them).
  template <class Time, class Terms>
  void GaitTiltTerms(const Time& t, ClosedLoopWorkspace<T>* ws, Terms&& terms) const {
    if constexpr (!std::is_same_v<T, double>) {
      if (plain_tilt_) {
        assert(IsPlain(t));
        ws->tilt_scratch_plain = terms(plain_vehicle_, plain_gait_, Shared(t));
        PromotePlainTilt(ws->tilt_scratch_plain, &ws->tilt_scratch);
        return;
      }
    }
    ws->tilt_scratch = terms(vehicle_, gait_, t);
  }

  // A plain tilt's double terms as T (GaitTiltTerms, CacheTilt). A Jet run multiplies by the
  // double copies (ws->tilt_plain, TiltTimes) and reads as Jets only the angles, their trig
  // (the plant's terms of a sampled plant) and (F_X, F_Y) of (11), so only those are
  // promoted (a Jet<16> run spent 11 % of its time promoting the rest); the exact decoupler
  // reads the terms whole (ExactAttitudeReference), and a batch's Lanes take no double
  // factors.
  void PromotePlainTilt(const TiltTerms<double>& plain, TiltTerms<T>* out) const {
    if (kTakesDoubleFactors<T> && control_.decoupler != DecouplerType::kExact) {
      plain.CastAnglesTo(out);
      out->MarkProductTermsUnread();
    } else {
      plain.CastTo(out);
    }
  }

  // The plant's (1) and (4) at the actual tilt tilt.alpha (= ws->alpha), into the workspace.
  // A Jet run whose plant and tilt are plain takes the plant's terms in double, as the
  // controller's (TiltTimes): a sampled plant of a gain problem.
  void PlantDynamics(const TiltTerms<T>& tilt, double t_select, const Vec4<T>& w,
                     ClosedLoopWorkspace<T>* ws) const {
    const bool plain_now = plain_plant_terms_ && ws->tilt_plain != nullptr;
    const PlantTiltTerms<T>* terms = &ws->plant_scratch;
    const PlantTiltTerms<double>* plain = &ws->plant_scratch_plain;
    if (plant_.ideal_servo && gait_.type == GaitType::kFixed) {
      terms = &cached_plant_[0];
      plain = &cached_plant_plain_[0];
    } else if (plant_.ideal_servo && gait_.type == GaitType::kCatTrotInstant) {
      terms = &cached_plant_[gait_.InFirstHalf(t_select) ? 0 : 1];
      plain = &cached_plant_plain_[gait_.InFirstHalf(t_select) ? 0 : 1];
    } else if (!ws->plant_scratch_current) {  // tilt is ws->tilt_scratch
      if (plain_now) {
        ws->plant_scratch_plain =
            PlantTiltTerms<double>::Compute(plain_plant_, ws->tilt_plain->trig);
        ws->plant_scratch.MarkUnread();  // TiltTimes below takes the double terms
      } else {
        ws->plant_scratch = PlantTiltTerms<T>::Compute(plant_, tilt.trig);
      }
      ws->plant_scratch_current = true;
    }
    if (!plain_now) plain = nullptr;
    const Vec3<T> thrust_B = TiltTimes(terms->thrust, plain ? &plain->thrust : nullptr, w);
    ws->plant_omega_B_dot =
        TiltTimes(terms->torque_per_inertia, plain ? &plain->torque_per_inertia : nullptr, w);
    Acceleration(ws->plant.R_WB, thrust_B, plant_.body,
                 plain_plant_terms_ ? &plain_plant_.body : nullptr, &ws->plant_acceleration);
  }

  // Eq. (1), P'' = R F(alpha) w / m - g e_z, with thrust_B = F(alpha) w. `plain` is the
  // body's double copy when it carries no derivative (a Jet run's plain model), else null:
  // a Jet divided by a double multiplies by the reciprocal as Jet / Jet does, so the same
  // values for one multiplication per direction instead of three.
  static void Acceleration(const Mat3<T>& r_wb, const Vec3<T>& thrust_B, const Vehicle<T>& body,
                           const Vehicle<double>* plain, Vec3<T>* out) {
    if constexpr (kTakesDoubleFactors<T>) {
      if (plain) {
        *out = r_wb * thrust_B / plain->mass;
        (*out)[2] -= plain->gravity;
        return;
      }
    }
    *out = r_wb * thrust_B / body.mass;
    (*out)[2] -= body.gravity;
  }

  // The largest servo rate and applied rotor acceleration over all evaluations.
  void TrackActuators(const Vec4<T>& rotor_acceleration, ClosedLoopWorkspace<T>* ws) const {
    using std::abs;
    for (int i = 0; i < 4; ++i) {
      KeepLarger(
          abs(Value(rotor_acceleration[i])), [&] { return abs(rotor_acceleration[i]); },
          &ws->max_rotor_acceleration, &ws->max_rotor_acceleration_value);
      if (plant_.ideal_servo) continue;
      KeepLarger(
          abs(Value(ws->tilt_rate[i])), [&] { return abs(ws->tilt_rate[i]); }, &ws->max_tilt_rate,
          &ws->max_tilt_rate_value);
    }
  }

  // A Jet run's plain gait takes the double model's terms, promoted (GaitTiltTerms).
  void CacheTilt(int k, const Vec4<T>& alpha) {
    if (kTakesDoubleFactors<T> && plain_tilt_) {
      cached_plain_[k] = TiltTerms<double>::Compute(plain_vehicle_, SharedValues(alpha));
      PromotePlainTilt(cached_plain_[k], &cached_[k]);
    } else {
      cached_[k] = TiltTerms<T>::Compute(vehicle_, alpha);
    }
    if (!plant_.separate_body) return;
    if (plain_plant_terms_) {
      cached_plant_plain_[k] = PlantTiltTerms<double>::Compute(plain_plant_, SharedValues(alpha));
      cached_plant_plain_[k].CastTo(&cached_plant_[k]);
    } else {
      cached_plant_[k] = PlantTiltTerms<T>::Compute(plant_, alpha);
    }
  }

  Vehicle<T> vehicle_;
  Gait<T> gait_;
  ControllerParams<T> control_;
  Reference<T> reference_;
  Plant<T> plant_;
  double settle_time_;
  TiltTerms<T> cached_[2];
  TiltTerms<double> cached_plain_[2];  // their double values, when plain_tilt_ (TiltTimes)
  PlantTiltTerms<T> cached_plant_[2];
  PlantTiltTerms<double> cached_plant_plain_[2];  // likewise, when plain_plant_terms_
  T ideal_tilt_rate_ = T(0);  // |alpha'| of the gait itself (reported for ideal servos)
  T nominal_determinant_;
  // Its value, when it carries no derivative (a Jet run with a plain model): the margin is
  // then a Jet divided by a double, the same value.
  bool plain_nominal_determinant_ = false;
  double nominal_determinant_value_ = 0.0;
  // The control law's model factors, and their doubles when they carry no derivative.
  ControlFactors<T> factors_;
  bool plain_factors_ = false;
  ControlFactors<double> plain_factor_values_;
  // The controller's model, and with it the gait, as doubles, when they are plain
  // (Acceleration; GaitTiltTerms).
  bool plain_model_ = false;
  bool plain_tilt_ = false;
  Vehicle<double> plain_vehicle_;
  Gait<double> plain_gait_;
  // The plant's body and center of mass as doubles (all PlantTiltTerms reads), when they and
  // the tilt terms are plain in a Jet run (PlantDynamics).
  bool plain_plant_terms_ = false;
  Plant<double> plain_plant_;
};

}  // namespace tiltopt
