// Reference trajectories of section 6: setpoint (41), line (42), circle (43)-(44).
#pragma once

#include <cmath>
#include <string>

#include "tiltopt/core/config.h"
#include "tiltopt/core/types.h"

namespace tiltopt {

enum class ReferenceType { kSetpoint, kLine, kCircle };

ReferenceType ParseReferenceType(const std::string& name);  // throws std::invalid_argument

template <class T>
struct ReferencePoint {
  Vec3<T> position, velocity, acceleration;  // m, m/s, m/s^2
};

template <class T>
struct Reference {
  ReferenceType type = ReferenceType::kSetpoint;
  Vec3<T> point = Vec3<T>::Zero();     // setpoint position, line start, or circle center
  Vec3<T> velocity = Vec3<T>::Zero();  // line velocity
  T radius = T(5);
  T angular_rate = T(0.1);

  static Reference FromConfig(const ReferenceConfig& c) {
    Reference r;
    r.type = ParseReferenceType(c.type);
    switch (r.type) {
      case ReferenceType::kSetpoint:
        r.point = c.setpoint.position.cast<T>();
        break;
      case ReferenceType::kLine:
        r.point = c.line.start.cast<T>();
        r.velocity = c.line.velocity.cast<T>();
        break;
      case ReferenceType::kCircle:
        r.point = c.circle.center.cast<T>();
        r.radius = T(c.circle.radius);
        r.angular_rate = T(c.circle.angular_rate);
        break;
    }
    return r;
  }

  // t is a double or a T (the time of a step end that moves with the gait period).
  template <class Time>
  ReferencePoint<T> At(const Time& t) const {
    ReferencePoint<T> p;
    At(t, &p);
    return p;
  }
  // Into *p in place (the hot loop's workspace: a Jet constructed afresh is zeroed first). A
  // double t multiplies a Jet as a double (kTakesDoubleFactors), the same values.
  template <class Time>
  void At(const Time& t, ReferencePoint<T>* p) const {
    const TimeFactor<Time, T> time(t);
    p->velocity.setZero();
    p->acceleration.setZero();
    switch (type) {
      case ReferenceType::kSetpoint:
        p->position = point;
        break;
      case ReferenceType::kLine:
        p->position = point + velocity * time;
        p->velocity = velocity;
        break;
      case ReferenceType::kCircle: {
        using std::cos;
        using std::sin;
        const T angle = angular_rate * time;
        const T c = cos(angle), s = sin(angle);
        p->position = point + Vec3<T>(radius * c, radius * s, T(0));
        p->velocity = Vec3<T>(-radius * angular_rate * s, radius * angular_rate * c, T(0));
        p->acceleration = Vec3<T>(-radius * angular_rate * angular_rate * c,
                                  -radius * angular_rate * angular_rate * s, T(0));
        break;
      }
    }
  }
};

}  // namespace tiltopt
