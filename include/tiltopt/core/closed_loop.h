// The closed loop: the dynamics (1)-(6) driven by the controller of section 3, as one
// right-hand side x' = f(t, x) over a flat state vector.
//
// Model/data split (as Crocoddyl's): ClosedLoop is immutable after construction and can be
// shared by parallel runs; everything an evaluation writes goes to a ClosedLoopWorkspace.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "tiltopt/core/config.h"
#include "tiltopt/core/controller.h"
#include "tiltopt/core/gait.h"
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
  static constexpr int kSize = 20;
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
  PlantView<T> plant;
  ControlOutput<T> control;
  ReferencePoint<T> reference;
  Vec4<T> alpha;
  TiltTerms<T> tilt_scratch;   // tilt terms of a time-varying gait (continuous cat trot)
  T decoupling_margin = T(0);  // |det Delta| / |det Delta_nominal|
  // Over all evaluations since the last reset:
  long evaluations = 0;
  double min_margin = std::numeric_limits<double>::infinity();
  T min_margin_value = T(std::numeric_limits<double>::infinity());  // the same, as a T
};

template <class T>
class ClosedLoop {
 public:
  using State = ClosedLoopState<T>;

  ClosedLoop(const Vehicle<T>& vehicle, const Gait<T>& gait, const ControllerParams<T>& control,
             const Reference<T>& reference, double settle_time)
      : vehicle_(vehicle),
        gait_(gait),
        control_(control),
        reference_(reference),
        settle_time_(settle_time) {
    if (gait_.type == GaitType::kFixed) {
      cached_[0] = TiltTerms<T>::Compute(vehicle_, gait_.fixed_angles);
    } else if (gait_.type == GaitType::kCatTrotInstant) {
      // Only two tilt vectors are ever visited: rho = +A and rho = -A.
      cached_[0] = TiltTerms<T>::Compute(vehicle_, gait_.Tilt(0.0, 0.0));
      cached_[1] = TiltTerms<T>::Compute(vehicle_, -gait_.Tilt(0.0, 0.0));
    }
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
    ReferencePoint<T> rest{Vec3<T>::Zero(), Vec3<T>::Zero(), Vec3<T>::Zero()};
    using std::abs;
    nominal_determinant_ =
        abs(ComputeControl(vehicle_, control_, untilted, hover, rest).determinant);
  }

  static ClosedLoop FromConfig(const Config& c) {
    return ClosedLoop(Vehicle<T>::FromConfig(c.vehicle), Gait<T>::FromConfig(c.gait),
                      ControllerParams<T>::FromConfig(c.controller, c.reference),
                      Reference<T>::FromConfig(c.reference), c.sim.settle_time);
  }

  State InitialState(const InitialConfig& init) const {
    State x = State::Zero();
    x.template segment<3>(StateIndex::kPosition) = init.position.cast<T>();
    x.template segment<3>(StateIndex::kVelocity) = init.velocity.cast<T>();
    x.template segment<4>(StateIndex::kQuaternion) =
        QuaternionFromEuler<T>(init.attitude.cast<T>());
    x.template segment<3>(StateIndex::kOmega) = init.body_rates.cast<T>();
    x.template segment<4>(StateIndex::kRotorSpeed) = init.rotor_speed.cast<T>();
    return x;
  }

  // x' = f(t, x). `t_select` picks the piece of a piecewise gait (see Gait::Tilt).
  void Derivative(double t, double t_select, const State& x, State* xdot,
                  ClosedLoopWorkspace<T>* ws) const {
    using std::abs;
    using std::sqrt;
    PlantView<T>& p = ws->plant;
    p.position = x.template segment<3>(StateIndex::kPosition);
    p.velocity = x.template segment<3>(StateIndex::kVelocity);
    const Vec4<T> q = x.template segment<4>(StateIndex::kQuaternion);
    p.R_WB = RotationFromQuaternion(q);
    p.roll_pitch = RollPitchFromRotation(p.R_WB);
    p.omega_B = x.template segment<3>(StateIndex::kOmega);
    p.rotor_speed = x.template segment<4>(StateIndex::kRotorSpeed);

    const TiltTerms<T>& tilt = TiltAt(t, t_select, &ws->tilt_scratch);
    ws->alpha = tilt.alpha;

    // w_i = varpi_i |varpi_i|, eq. (1).
    Vec4<T> w;
    for (int i = 0; i < 4; ++i) w[i] = p.rotor_speed[i] * abs(p.rotor_speed[i]);
    p.thrust_B = tilt.thrust * w;
    p.omega_B_dot = tilt.torque_per_inertia * w;           // (4)
    p.acceleration = p.R_WB * p.thrust_B / vehicle_.mass;  // (1)
    p.acceleration[2] -= vehicle_.gravity;

    ws->reference = reference_.At(t);
    ws->control = ComputeControl(vehicle_, control_, tilt, p, ws->reference);
    ws->decoupling_margin = abs(ws->control.determinant) / nominal_determinant_;
    ++ws->evaluations;
    if (Value(ws->decoupling_margin) < ws->min_margin) {
      // Selecting the smallest evaluation keeps its derivative (the min of smooth values).
      ws->min_margin = Value(ws->decoupling_margin);
      ws->min_margin_value = ws->decoupling_margin;
    }

    xdot->template segment<3>(StateIndex::kPosition) = p.velocity;
    xdot->template segment<3>(StateIndex::kVelocity) = p.acceleration;
    // q' = q (x) (0, omega_B) / 2, the quaternion form of (6).
    const Vec3<T>& om = p.omega_B;
    (*xdot)[StateIndex::kQuaternion + 0] = -(q[1] * om[0] + q[2] * om[1] + q[3] * om[2]) * T(0.5);
    (*xdot)[StateIndex::kQuaternion + 1] = (q[0] * om[0] + q[2] * om[2] - q[3] * om[1]) * T(0.5);
    (*xdot)[StateIndex::kQuaternion + 2] = (q[0] * om[1] + q[3] * om[0] - q[1] * om[2]) * T(0.5);
    (*xdot)[StateIndex::kQuaternion + 3] = (q[0] * om[2] + q[1] * om[1] - q[2] * om[0]) * T(0.5);
    xdot->template segment<3>(StateIndex::kOmega) = p.omega_B_dot;
    xdot->template segment<4>(StateIndex::kRotorSpeed) = ws->control.rotor_acceleration;

    // Cost integrands, switched on by the piece selector so that settle_time (a breakpoint
    // of the integration) starts the window exactly.
    const T in_window = T(t_select >= settle_time_ ? 1.0 : 0.0);
    const Vec3<T> e = ws->reference.position - p.position;
    const T e2 = e.squaredNorm();
    (*xdot)[StateIndex::kIse] = in_window * e2;
    // sqrt has an infinite derivative at 0; |e| = 0 exactly only at a perfect start.
    (*xdot)[StateIndex::kIae] = in_window * sqrt(e2 + T(1e-300));
    (*xdot)[StateIndex::kEffort] = in_window * ws->control.rotor_acceleration.squaredNorm();
  }

  // Projection after an accepted step: keep q a unit quaternion (the ODE preserves |q|; the
  // integrator only nearly does).
  static void Normalize(State* x) {
    auto q = x->template segment<4>(StateIndex::kQuaternion);
    using std::sqrt;
    const T n = sqrt(q.squaredNorm());
    q /= n;
  }

  // The next instant after t where f is not smooth in t: a gait switch or kink, or the
  // start of the cost window.
  double NextBreakpoint(double t) const {
    double b = gait_.NextBreakpoint(t);
    if (settle_time_ > t && settle_time_ < b) b = settle_time_;
    return b;
  }

  const Vehicle<T>& vehicle() const { return vehicle_; }
  const Gait<T>& gait() const { return gait_; }
  const ControllerParams<T>& controller() const { return control_; }
  const Reference<T>& reference() const { return reference_; }
  double settle_time() const { return settle_time_; }
  const T& nominal_determinant() const { return nominal_determinant_; }

 private:
  const TiltTerms<T>& TiltAt(double t, double t_select, TiltTerms<T>* scratch) const {
    switch (gait_.type) {
      case GaitType::kFixed:
        return cached_[0];
      case GaitType::kCatTrotInstant:
        return cached_[gait_.InFirstHalf(t_select) ? 0 : 1];
      case GaitType::kCatTrotContinuous:
        break;
    }
    *scratch = TiltTerms<T>::Compute(vehicle_, gait_.Tilt(t, t_select));
    return *scratch;
  }

  Vehicle<T> vehicle_;
  Gait<T> gait_;
  ControllerParams<T> control_;
  Reference<T> reference_;
  double settle_time_;
  TiltTerms<T> cached_[2];
  T nominal_determinant_;
};

}  // namespace tiltopt
