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
#include <type_traits>
#include <utility>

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
// ceres::Jet, so core needs no Ceres header; double is the identity. A batch of lanes
// (Lanes<N>, lanes.h) has one value per lane: its Value is itself, and Shared() reads a
// quantity all its lanes share (a gait parameter), for decisions taken once for the batch.
// Identical(x, y): the same value and the same derivatives (member `v`), so the same
// function of the parameters to first order. IsPlain(x): x is T(Shared(x)), a double
// promoted (no derivative; in a batch, the same in every lane).
template <class T>
struct ScalarTraits {
  static double Value(const T& x) { return x.a; }
  static double Shared(const T& x) { return x.a; }
  static bool Identical(const T& x, const T& y) { return x.a == y.a && x.v == y.v; }
  static bool IsPlain(const T& x) {
    if constexpr (std::is_arithmetic_v<decltype(x.v)>) {
      return x.v == 0.0;  // one direction held as a number (a test's dual number)
    } else {
      return (x.v.array() == 0.0).all();
    }
  }
};
template <>
struct ScalarTraits<double> {
  static double Value(double x) { return x; }
  static double Shared(double x) { return x; }
  static bool Identical(double x, double y) { return x == y; }
  static bool IsPlain(double) { return true; }
};
template <class T>
inline auto Value(const T& x) {
  return ScalarTraits<T>::Value(x);
}
template <class T>
inline double Shared(const T& x) {
  return ScalarTraits<T>::Shared(x);
}
template <class T>
inline bool Identical(const T& x, const T& y) {
  return ScalarTraits<T>::Identical(x, y);
}
template <class T>
inline bool IsPlain(const T& x) {
  return ScalarTraits<T>::IsPlain(x);
}
// *to = Shared(from), entry by entry for a matrix; false when that loses something (an
// entry that is not IsPlain). For the parameter visitors of Vehicle and Gait.
template <class T>
inline bool PlainCopy(const T& from, double* to) {
  if (!IsPlain(from)) return false;  // first: a batch's Shared() asserts its lanes agree
  *to = Shared(from);
  return true;
}
template <class T, int R, int C>
inline bool PlainCopy(const Eigen::Matrix<T, R, C>& from, Eigen::Matrix<double, R, C>* to) {
  bool plain = true;
  for (int k = 0; k < R * C; ++k) plain = PlainCopy(from(k), &(*to)(k)) && plain;
  return plain;
}
// What Value returns (double; Lanes<N> for a batch) and what comparing two of them gives
// (bool; a LaneMask<N>): decisions on values are taken per lane with Select.
template <class T>
using ValueType = decltype(Value(std::declval<const T&>()));
template <class T>
using MaskType = decltype(std::declval<ValueType<T>>() < std::declval<ValueType<T>>());

// Whether a factor with no derivative is better taken as a double: T is not double, is not a
// batch (ValueType double: a batch's Lanes must round and sum in the double run's order), and
// Eigen knows double * T as a T (ceres::Jet; not the tests' dual number). A Jet times a double
// costs one multiplication per direction, a Jet times a Jet with zero derivative two and an
// addition, for the same value.
template <class T, class = void>
struct MultipliesByDouble : std::false_type {};
template <class T>
struct MultipliesByDouble<
    T, std::void_t<typename Eigen::ScalarBinaryOpTraits<
           double, T, Eigen::internal::scalar_product_op<double, T>>::ReturnType>>
    : std::true_type {};
template <class T>
constexpr bool kTakesDoubleFactors =
    !std::is_same_v<T, double> && std::is_same_v<ValueType<T>, double> &&
    MultipliesByDouble<T>::value;

// The type a factor of time (t, h) takes: double where the time is a double and T takes
// double factors, else T (the time itself, or a double promoted). The same values either way.
template <class Time, class T>
using TimeFactor =
    std::conditional_t<std::is_same_v<Time, double> && kTakesDoubleFactors<T>, double, T>;

// x / d, with d's double copy `plain` when d carries no derivative (else null) and T takes
// double factors: ceres' Jet / double multiplies by the reciprocal as Jet / Jet does, so the
// same value for one multiplication per direction instead of three.
template <class T>
inline T Quotient(const T& x, const T& d, const double* plain) {
  if constexpr (kTakesDoubleFactors<T>) {
    if (plain) return x / *plain;
  }
  return x / d;
}

// c ? a : b. For a batch's LaneMask the choice is made lane by lane (lanes.h).
template <class T>
inline T Select(bool c, const T& a, const T& b) {
  return c ? a : b;
}

// A running minimum of the monitors: where v < *value, (*value, *copy) = (v, make()), the T
// copy that of the selected evaluation (its derivative). One branch for double and Jet
// (make() runs only when taken), a blend per lane for a batch.
template <class V, class T, class Make>
inline void KeepSmaller(const V& v, Make&& make, V* value, T* copy) {
  const auto smaller = v < *value;
  if constexpr (std::is_same_v<std::decay_t<decltype(smaller)>, bool>) {
    if (smaller) *value = v, *copy = make();
  } else {
    *copy = Select(smaller, T(make()), *copy);
    *value = Select(smaller, v, *value);
  }
}
// The running maximum, likewise.
template <class V, class T, class Make>
inline void KeepLarger(const V& v, Make&& make, V* value, T* copy) {
  const auto larger = *value < v;
  if constexpr (std::is_same_v<std::decay_t<decltype(larger)>, bool>) {
    if (larger) *value = v, *copy = make();
  } else {
    *copy = Select(larger, T(make()), *copy);
    *value = Select(larger, v, *value);
  }
}
template <class T, int R, int C>
inline Eigen::Matrix<double, R, C> Values(const Eigen::Matrix<T, R, C>& m) {
  return m.unaryExpr([](const T& x) { return Value(x); });
}
// m.allFinite() in a few vectorized operations: 0 * inf and 0 * NaN are NaN, 0 * x is 0 for
// every finite x. In ClosedLoopRun's check after every step it saves 2.3 % of a plain rk4
// run's instructions and 2.7 % of a batch's (callgrind).
template <int R, int C>
inline bool AllFinite(const Eigen::Matrix<double, R, C>& m) {
  return !std::isnan((m * 0.0).sum());
}
template <class T, int R, int C>
inline Eigen::Matrix<double, R, C> SharedValues(const Eigen::Matrix<T, R, C>& m) {
  return m.unaryExpr([](const T& x) { return Shared(x); });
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
// which is the same angle at about a third of glibc's atan2 cost. A Jet (members a and v, as
// ScalarTraits reads them) takes that angle, where ceres' atan2 calls glibc's atan2, and its
// derivative (x dy - y dx) / (x^2 + y^2) as ceres computes it, the same bits. Other
// scalars use their own atan2 (a batch's Lanes, lanes.h, the double one per lane). A
// math-library shortcut, not a branch of the model.
template <class T>
inline T Atan2(const T& y, const T& x) {
  if constexpr (std::is_same_v<T, double>) {
    return x > 0.0 ? std::atan(y / x) : std::atan2(y, x);
  } else if constexpr (kTakesDoubleFactors<T>) {
    T angle(Atan2(y.a, x.a));
    angle.v = (x.a * y.v - y.a * x.v) * (1.0 / (x.a * x.a + y.a * y.a));
    return angle;
  } else {
    using std::atan2;
    return atan2(y, x);
  }
}

// Skew-symmetric matrix: Hat(a) * b == a.cross(b) (the "hat" of eq. (6)).
template <class T>
inline Mat3<T> Hat(const Vec3<T>& a) {
  Mat3<T> m;
  m << T(0), -a[2], a[1], a[2], T(0), -a[0], -a[1], a[0], T(0);
  return m;
}

}  // namespace tiltopt
