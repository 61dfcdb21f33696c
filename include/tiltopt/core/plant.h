// The simulated plant where it is not the controller's model (config block `plant:`): its own
// vehicle parameters in the dynamics (1)-(6), a center-of-mass offset, tilt servos that lag
// and are rate limited, and rotors whose speed and acceleration saturate.
//
// Equations (the model's (1)-(6) with these additions; no omega x I omega term, as (4)):
//  - Center of mass. The arm vectors r_i of (5) start at the arms' center; with the center
//    of mass at c (body frame) the torque about it is
//      sum_i (r_i - c) x f_i + drag torques = tau(alpha) w - c x (F(alpha) w),
//    so the plant's torque matrix is tau_c(alpha) = tau(alpha) - hat(c) F(alpha). The state
//    P is the center of mass; inertia is about it.
//  - Servos. alpha_i' = clamp((alpha_cmd_i - alpha_i) / time_constant, -rate_limit,
//    rate_limit), alpha_cmd from the gait; the angles are integrator states, and the
//    controller reads the actual alpha (as from an encoder). The right-hand side is only
//    piecewise smooth (where the clamp engages); it is integrated as it is (the README gives
//    the measured accuracy). time_constant = 0 is the ideal servo, alpha = alpha_cmd.
//  - Rotors. The plant applies U_i = clamp(U_cmd_i, -max_acceleration, max_acceleration), and
//    U_i = 0 where |varpi_i| >= max_speed and U_i would raise it; after each accepted step
//    |varpi_i| is projected back to max_speed (a step overshoots by at most h |U_i|).
//
// The controller is untouched: ControllerParams and vehicle.* stay its nominal model. Every
// parameter is a T, so derivatives with respect to plant keys flow like the vehicle's.
#pragma once

#include <cmath>
#include <limits>

#include "tiltopt/core/config.h"
#include "tiltopt/core/types.h"
#include "tiltopt/core/vehicle.h"

namespace tiltopt {

// x limited to [lo, hi], chosen on the double values: the derivative is that of the
// selected argument (a min/max of smooth functions), and no scalar needs a min/max of its own.
// (Select: lane by lane in a batch.)
template <class T>
T Clamp(const T& x, const T& lo, const T& hi) {
  return Select(Value(x) < Value(lo), lo, Select(Value(x) > Value(hi), hi, x));
}

template <class T>
struct Plant {
  Vehicle<T> body;  // the true vehicle of (1)-(6)
  Vec3<T> center_of_mass = Vec3<T>::Zero();
  T servo_time_constant = T(0);                                           // s
  T servo_rate_limit = T(std::numeric_limits<double>::infinity());        // rad/s
  T rotor_max_speed = T(std::numeric_limits<double>::infinity());         // rad/s
  T rotor_max_acceleration = T(std::numeric_limits<double>::infinity());  // rad/s^2
  ValueType<T> rotor_min_speed = ValueType<T>(0.0);  // rad/s, a fault threshold (no derivative)
  // Fixed at construction from the config, never from values of T:
  bool separate_body = false;  // PlantConfig::OverridesVehicle(): (1)-(6) use `body`
  bool ideal_servo = true;     // time constant 0: alpha = alpha_cmd, no servo states
  bool rotor_limits = false;   // a finite max_speed or max_acceleration

  // The plant that is exactly the controller's model (no `plant:` block).
  static Plant Ideal(const Vehicle<T>& model) {
    Plant p;
    p.body = model;
    return p;
  }

  static Plant FromConfig(const PlantConfig& c, const VehicleConfig& nominal) {
    Plant p;
    p.body = Vehicle<T>::FromConfig(c.Resolve(nominal));
    p.center_of_mass = c.center_of_mass.cast<T>();
    p.servo_time_constant = T(c.servo.time_constant);
    p.servo_rate_limit = T(c.servo.rate_limit);
    p.rotor_max_speed = T(c.rotor.max_speed);
    p.rotor_max_acceleration = T(c.rotor.max_acceleration);
    p.rotor_min_speed = ValueType<T>(c.rotor.min_speed);
    p.separate_body = c.OverridesVehicle();
    p.ideal_servo = c.servo.time_constant == 0.0;  // Validate() then requires no rate limit
    p.rotor_limits = std::isfinite(c.rotor.max_speed) || std::isfinite(c.rotor.max_acceleration);
    return p;
  }

  // Servo rates toward the command (see the header comment).
  Vec4<T> ServoRate(const Vec4<T>& command, const Vec4<T>& alpha) const {
    Vec4<T> rate;
    for (int i = 0; i < 4; ++i) {
      rate[i] = Clamp(T((command[i] - alpha[i]) / servo_time_constant), T(-servo_rate_limit),
                      servo_rate_limit);
    }
    return rate;
  }

  // The rotor acceleration the plant applies for the command *u (clipped in place). True
  // (per lane in a batch) when any limit is active.
  MaskType<T> ClipRotorAcceleration(const Vec4<T>& speed, Vec4<T>* u) const {
    using std::abs;
    MaskType<T> active(false);
    for (int i = 0; i < 4; ++i) {
      const T clipped = Clamp((*u)[i], T(-rotor_max_acceleration), rotor_max_acceleration);
      // Each mask named before it is combined: | and & (not || and &&, which a LaneMask
      // has not) on bool operands that are calls draw Clang's -Wbitwise-instead-of-logical.
      const MaskType<T> clipped_here = Value(clipped) != Value((*u)[i]);
      active = active | clipped_here;
      // At the speed limit, only what lowers |varpi_i| gets through.
      const MaskType<T> at_speed_limit = abs(Value(speed[i])) >= Value(rotor_max_speed);
      const MaskType<T> speeding_up = Value(clipped) * Value(speed[i]) > 0.0;
      const MaskType<T> blocked = at_speed_limit & speeding_up;
      (*u)[i] = Select(blocked, T(0), clipped);
      active = active | blocked;
    }
    return active;
  }

  // |varpi_i| <= max_speed after a step.
  void ProjectRotorSpeed(Vec4<T>* speed) const {
    using std::abs;
    for (int i = 0; i < 4; ++i) {
      const T& s = (*speed)[i];
      (*speed)[i] = Select(abs(Value(s)) > Value(rotor_max_speed),
                           Select(Value(s) < 0.0, T(-rotor_max_speed), rotor_max_speed), s);
    }
  }
};

// F(alpha) and I_B^-1 tau_c(alpha) of the plant at one tilt vector (tau_c: see the header).
template <class T>
struct PlantTiltTerms {
  Mat34<T> thrust;
  Mat34<T> torque_per_inertia;

  static PlantTiltTerms Compute(const Plant<T>& p, const Vec4<T>& alpha) {
    return Compute(p, TiltTrig<T>::Of(alpha));
  }
  // `trig` holds the sines and cosines of the tilt angles (the controller's TiltTerms has
  // them for the same angles: an ideal servo's plant tilts as commanded).
  static PlantTiltTerms Compute(const Plant<T>& p, const TiltTrig<T>& trig) {
    PlantTiltTerms r;
    r.thrust = ThrustMatrix(p.body, trig);
    const Mat34<T> torque = TorqueMatrix(p.body, trig) - Hat(p.center_of_mass) * r.thrust;
    for (int i = 0; i < 3; ++i) r.torque_per_inertia.row(i) = torque.row(i) / p.body.inertia[i];
    return r;
  }

  // The same terms in scalar U into *r, in place (as TiltTerms::CastTo).
  template <class U>
  void CastTo(PlantTiltTerms<U>* r) const {
    r->thrust = thrust.template cast<U>();
    r->torque_per_inertia = torque_per_inertia.template cast<U>();
  }
  // Terms a run leaves unread because it multiplies by their double copies (a Jet run,
  // TiltTimes), left as they were: without NDEBUG (the sanitizer build) set to NaN, so that
  // a reader shows.
  void MarkUnread() {
#ifndef NDEBUG
    const T nan(std::numeric_limits<double>::quiet_NaN());
    thrust.setConstant(nan);
    torque_per_inertia.setConstant(nan);
#endif
  }
};

}  // namespace tiltopt
