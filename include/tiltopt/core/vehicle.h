// The tilt-rotor model of section 2: thrust matrix F(alpha), eq. (3), and torque matrix
// tau(alpha), eq. (5), with the vehicle parameters as scalars of type T.
#pragma once

#include <cmath>

#include "tiltopt/core/config.h"
#include "tiltopt/core/types.h"

namespace tiltopt {

template <class T>
struct Vehicle {
  T mass;                // kg
  T arm_length;          // m
  T gravity;             // m/s^2
  T thrust_coefficient;  // K_f [N s^2/rad^2]
  T drag_coefficient;    // K_m [N m s^2/rad^2]
  Vec3<T> inertia;       // diag(I_B) [kg m^2]

  static Vehicle FromConfig(const VehicleConfig& c) {
    return Vehicle{T(c.mass),
                   T(c.arm_length),
                   T(c.gravity),
                   T(c.thrust_coefficient),
                   T(c.drag_coefficient),
                   c.inertia.cast<T>()};
  }

  // Rotor speed at which an untilted, level vehicle hovers: 4 K_f varpi^2 = m g.
  T HoverRotorSpeed() const {
    using std::sqrt;
    return sqrt(mass * gravity / (T(4) * thrust_coefficient));
  }
};

// f(a.p, b.p) for each parameter p of two vehicles (the fields above, listed once here).
template <class A, class B, class F>
void VisitVehicleParameters(A& a, B& b, F&& f) {
  f(a.mass, b.mass);
  f(a.arm_length, b.arm_length);
  f(a.gravity, b.gravity);
  f(a.thrust_coefficient, b.thrust_coefficient);
  f(a.drag_coefficient, b.drag_coefficient);
  f(a.inertia, b.inertia);
}

// The vehicle as doubles (Shared) in *out; true when that is the same vehicle (every
// parameter IsPlain).
template <class T>
bool PlainVehicle(const Vehicle<T>& v, Vehicle<double>* out) {
  bool plain = true;
  VisitVehicleParameters(
      v, *out, [&](const auto& from, auto& to) { plain = PlainCopy(from, &to) && plain; });
  return plain;
}

// Sines and cosines of the four tilt angles, computed once per evaluation.
template <class T>
struct TiltTrig {
  Vec4<T> s, c;
  static TiltTrig Of(const Vec4<T>& alpha) {
    using std::cos;
    using std::sin;
    TiltTrig r;
    for (int i = 0; i < 4; ++i) {
      r.s[i] = sin(alpha[i]);
      r.c[i] = cos(alpha[i]);
    }
    return r;
  }
  // The cat-trot pattern alpha = (-rho, -rho, rho, rho) of (21)-(24): one sin/cos pair
  // (sin is odd and cos even, so this equals Of(alpha) bit for bit under IEEE arithmetic).
  static TiltTrig CatTrot(const T& rho) {
    using std::cos;
    using std::sin;
    const T s = sin(rho), c = cos(rho);
    TiltTrig r;
    r.s << -s, -s, s, s;
    r.c << c, c, c, c;
    return r;
  }
};

// Eq. (3): body-frame force per unit w_i = varpi_i |varpi_i|.
template <class T>
Mat34<T> ThrustMatrix(const Vehicle<T>& v, const TiltTrig<T>& a) {
  const T& kf = v.thrust_coefficient;
  Mat34<T> f;
  f << T(0), kf * a.s[1], T(0), -kf * a.s[3],  //
      kf * a.s[0], T(0), -kf * a.s[2], T(0),   //
      -kf * a.c[0], kf * a.c[1], -kf * a.c[2], kf * a.c[3];
  return f;
}

// Eq. (5): body-frame torque per unit w_i.
template <class T>
Mat34<T> TorqueMatrix(const Vehicle<T>& v, const TiltTrig<T>& a) {
  const T lkf = v.arm_length * v.thrust_coefficient;
  const T& km = v.drag_coefficient;
  Mat34<T> tau;
  tau << T(0), lkf * a.c[1] - km * a.s[1], T(0), -lkf * a.c[3] + km * a.s[3],  //
      lkf * a.c[0] + km * a.s[0], T(0), -lkf * a.c[2] - km * a.s[2], T(0),     //
      lkf * a.s[0] - km * a.c[0], -lkf * a.s[1] - km * a.c[1], lkf * a.s[2] - km * a.c[2],
      -lkf * a.s[3] - km * a.c[3];
  return tau;
}

// The near-hover decoupling matrix whose determinant is behind condition (20) and whose
// inverse gives the hover thrust vector of (11): D = [I_B^-1 tau(alpha); [0 0 1] F(alpha)/m].
// (11) prints K_f a second time; F already contains it (docs/conventions.md erratum), so it is not
// repeated.
template <class T>
Mat4<T> HoverDecouplingMatrix(const Vehicle<T>& v, const Mat34<T>& thrust, const Mat34<T>& torque) {
  Mat4<T> d;
  for (int i = 0; i < 3; ++i) d.row(i) = torque.row(i) / v.inertia[i];
  d.row(3) = thrust.row(2) / v.mass;
  return d;
}

}  // namespace tiltopt
