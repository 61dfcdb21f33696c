// Scalar-generic helpers shared by the templated model, controller and integrator.
//
// Every function of the closed loop is templated on the scalar T so that forward-mode
// automatic differentiation (ceres::Jet) can flow through a whole simulation. Decisions
// that must be made on numbers (step acceptance, fault detection, which gait segment a
// step lies in) are taken on Value(x), the plain double part, never inside the dynamics.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross()
#include <cmath>

namespace tiltopt {

template <class T>
using Vec2 = Eigen::Matrix<T, 2, 1>;
template <class T>
using Vec3 = Eigen::Matrix<T, 3, 1>;
template <class T>
using Vec4 = Eigen::Matrix<T, 4, 1>;
template <class T>
using Mat3 = Eigen::Matrix<T, 3, 3>;
template <class T>
using Mat4 = Eigen::Matrix<T, 4, 4>;
template <class T>
using Mat34 = Eigen::Matrix<T, 3, 4>;

// The double value of a scalar. The generic case reads member `a`, the value part of
// ceres::Jet, so core needs no Ceres header; double is the identity.
template <class T>
struct ScalarTraits {
  static double Value(const T& x) { return x.a; }
};
template <>
struct ScalarTraits<double> {
  static double Value(double x) { return x; }
};
template <class T>
inline double Value(const T& x) {
  return ScalarTraits<T>::Value(x);
}
template <class T, int R, int C>
inline Eigen::Matrix<double, R, C> Values(const Eigen::Matrix<T, R, C>& m) {
  return m.unaryExpr([](const T& x) { return Value(x); });
}

// x with its value replaced by v and its derivative kept: x - Value(x) is exactly zero in
// the value part, so the value is v bit for bit. A run carrying its times as ceres::Jet
// uses it where Jet arithmetic rounds differently from double (Jet / s multiplies by 1 / s),
// so that a Jet run's values stay those of the double run.
template <class T>
inline T WithValue(const T& x, double v) {
  return x - T(Value(x)) + T(v);
}

// atan2 for any scalar. For double, x > 0 (the usual case: small yaw errors) takes atan(y / x),
// which is the same angle at about a third of glibc's atan2 cost; other scalars (ceres::Jet)
// use their own atan2. A math-library shortcut, not a branch of the model.
template <class T>
inline T Atan2(const T& y, const T& x) {
  using std::atan2;
  return atan2(y, x);
}
template <>
inline double Atan2(const double& y, const double& x) {
  return x > 0.0 ? std::atan(y / x) : std::atan2(y, x);
}

// Skew-symmetric matrix: Hat(a) * b == a.cross(b) (the "hat" of eq. (6)).
template <class T>
inline Mat3<T> Hat(const Vec3<T>& a) {
  Mat3<T> m;
  m << T(0), -a[2], a[1], a[2], T(0), -a[0], -a[1], a[0], T(0);
  return m;
}

}  // namespace tiltopt
