// The paper's controller (section 3): position PD (28), attitude-position decoupler
// (conventional (7)-(8), modified (9)-(11), (29)-(30), or the exact trim that (9)-(11)
// linearize, ExactAttitudeReference below), third-order PD (26)-(27) and
// feedback linearization (18)-(19), with the conventions of docs/conventions.md:
//  - attitude rows use body rates: y'(1..3) := omega_B, y''(1..3) := omega_B' =
//    I_B^-1 tau(alpha) w, so the attitude rows of the decoupling matrix are
//    I_B^-1 tau(alpha) 2 diag|varpi|; the altitude row is exact, with the drift term Ma;
//  - the references phi_r, theta_r come from the decoupler and their derivatives are zero;
//  - K_f is not applied twice in (11) and (18).
#pragma once

#include <Eigen/LU>  // 3x3 inverse and determinant
#include <cmath>
#include <limits>
#include <string>
#include <type_traits>

#include "tiltopt/core/config.h"
#include "tiltopt/core/reference.h"
#include "tiltopt/core/types.h"
#include "tiltopt/core/vehicle.h"

namespace tiltopt {

enum class DecouplerType { kConventional, kModified, kExact };

DecouplerType ParseDecouplerType(const std::string& name);  // throws std::invalid_argument

template <class T>
struct ControllerParams {
  DecouplerType decoupler = DecouplerType::kModified;
  bool acceleration_feedforward = false;
  T yaw_reference = T(0);                                // psi_r [rad]
  T yaw_reference_sin = T(0), yaw_reference_cos = T(1);  // kept with it by SetYawReference
  Vec3<T> attitude_k1, attitude_k2, attitude_k3;         // diagonals of K_P1, K_P2, K_P3 (26)
  T altitude_k1, altitude_k2, altitude_k3;               // K_PZ1, K_PZ2, K_PZ3 (27)
  Vec2<T> position_k1, position_k2;                      // (K_X1, K_Y1), (K_X2, K_Y2) (28)

  static ControllerParams FromConfig(const ControllerConfig& c, const ReferenceConfig& r) {
    ControllerParams p;
    p.decoupler = ParseDecouplerType(c.decoupler);
    p.acceleration_feedforward = r.acceleration_feedforward;
    p.SetYawReference(T(c.yaw_reference));
    p.attitude_k1 = c.attitude.k1.cast<T>();
    p.attitude_k2 = c.attitude.k2.cast<T>();
    p.attitude_k3 = c.attitude.k3.cast<T>();
    p.altitude_k1 = T(c.altitude.k1);
    p.altitude_k2 = T(c.altitude.k2);
    p.altitude_k3 = T(c.altitude.k3);
    p.position_k1 = c.position.k1.cast<T>();
    p.position_k2 = c.position.k2.cast<T>();
    return p;
  }

  void SetYawReference(const T& psi_r) {
    using std::cos;
    using std::sin;
    yaw_reference = psi_r;
    yaw_reference_sin = sin(psi_r);
    yaw_reference_cos = cos(psi_r);
  }
};

// Everything that depends on the tilt angles only; constant for a fixed gait, so the
// closed loop computes it once there.
//
// The decoupling matrix of (18) is Delta = A diag(2|varpi|) with A = [M; a^T], where
// M = I_B^-1 tau(alpha) (3x4, fixed by the tilt) and a^T = [0 0 1] R F(alpha) / m (the only
// row that depends on the attitude). det A = a . c, where c holds the cofactors of A's last
// row (c depends on M only, and M c = 0), and A z = (v, v4) is solved by
//   z = M^+ v + c (v4 - a . M^+ v) / (a . c)
// with any right inverse M^+ of M. Both are branch-free for any scalar and cost a few dozen
// flops once M^+ and c are known.
template <class T>
struct TiltTerms {
  Vec4<T> alpha;
  TiltTrig<T> trig;                      // sin and cos of alpha (the plant's (3)-(5) reuse them)
  Mat34<T> thrust;                       // F(alpha), eq. (3)
  Mat34<T> torque_per_inertia;           // M = I_B^-1 tau(alpha), eqs. (4)-(5)
  Eigen::Matrix<T, 4, 3> right_inverse;  // M^T (M M^T)^-1
  Vec4<T> last_row_cofactors;            // c: det([M; x^T]) = x . c for every x
  Vec2<T> hover_lateral_force;           // (F_X, F_Y) of (11) [N]

  static TiltTerms Compute(const Vehicle<T>& v, const Vec4<T>& alpha) {
    return Compute(v, alpha, TiltTrig<T>::Of(alpha));
  }
  // The cat-trot pattern alpha = (-rho, -rho, rho, rho), from one sin/cos pair.
  static TiltTerms CatTrot(const Vehicle<T>& v, const T& rho) {
    return Compute(v, Vec4<T>(-rho, -rho, rho, rho), TiltTrig<T>::CatTrot(rho));
  }

  // `trig` holds the sines and cosines of `alpha`.
  static TiltTerms Compute(const Vehicle<T>& v, const Vec4<T>& alpha, const TiltTrig<T>& trig) {
    TiltTerms r;
    r.alpha = alpha;
    r.trig = trig;
    r.thrust = ThrustMatrix(v, trig);
    const Mat34<T> torque = TorqueMatrix(v, trig);
    for (int i = 0; i < 3; ++i) r.torque_per_inertia.row(i) = torque.row(i) / v.inertia[i];
    r.SetRightInverseAndCofactors();
    // (11) as docs/conventions.md reads it: the hover thrust vector w* solves
    // [M; [0 0 1] F / m] w* = (0, 0, 0, g), i.e. w* = c g / (a0 . c) with a0 = [0 0 1] F / m;
    // (F_X, F_Y) are the first two rows of F w*. (11) prints K_f a second time; F already
    // contains it.
    const Vec4<T> a0 = r.thrust.row(2).transpose() / v.mass;
    const Vec4<T> w_hover = r.last_row_cofactors * (v.gravity / a0.dot(r.last_row_cofactors));
    r.hover_lateral_force = r.thrust.template topRows<2>() * w_hover;
    return r;
  }

  // M^+ and c in closed form. For every tilt vector M has the zero pattern of (5),
  //   M = [0 a 0 b; c 0 d 0; e f g h],
  // so the four 3x3 minors of [M; x^T] expand to c = (-d P, b Q, c P, -a Q) with
  // P = a h - b f, Q = c g - d e, and the Gram matrix G = M M^T has G01 = 0 (rows 0 and 1
  // of M have disjoint support), which leaves five entries for its adjugate.
  void SetRightInverseAndCofactors() {
    const Mat34<T>& m = torque_per_inertia;
    const T &a = m(0, 1), &b = m(0, 3), &c = m(1, 0), &d = m(1, 2);
    const T &e = m(2, 0), &f = m(2, 1), &g = m(2, 2), &h = m(2, 3);
    const T p = a * h - b * f, q = c * g - d * e;
    last_row_cofactors << -d * p, b * q, c * p, -a * q;
    const T g00 = a * a + b * b, g11 = c * c + d * d, g02 = a * f + b * h, g12 = c * e + d * g;
    const T g22 = e * e + f * f + g * g + h * h;
    // G^-1 = adj(G) / det G, G symmetric.
    const T n00 = g11 * g22 - g12 * g12, n01 = g02 * g12, n02 = -g02 * g11;
    const T n11 = g00 * g22 - g02 * g02, n12 = -g00 * g12, n22 = g00 * g11;
    const T inverse_det = T(1) / (g00 * n00 + g02 * n02);
    Mat3<T> gram_inverse;
    gram_inverse << n00, n01, n02, n01, n11, n12, n02, n12, n22;
    gram_inverse *= inverse_det;
    // M^+ = M^T G^-1, row j from the two non-zero entries of M's column j.
    right_inverse.row(0) = c * gram_inverse.row(1) + e * gram_inverse.row(2);
    right_inverse.row(1) = a * gram_inverse.row(0) + f * gram_inverse.row(2);
    right_inverse.row(2) = d * gram_inverse.row(1) + g * gram_inverse.row(2);
    right_inverse.row(3) = b * gram_inverse.row(0) + h * gram_inverse.row(2);
  }

  // det of the near-hover matrix [M; [0 0 1] F / m] behind condition (20).
  T HoverDeterminant(const T& mass) const {
    return (thrust.row(2).transpose() / mass).dot(last_row_cofactors);
  }

  // The same terms in scalar U into *r (for terms computed in double: U's promotion of each),
  // in place: the hot loop's scratch is not a fresh Jet, which would be zeroed first.
  template <class U>
  void CastTo(TiltTerms<U>* r) const {
    CastAnglesTo(r);
    r->thrust = thrust.template cast<U>();
    r->torque_per_inertia = torque_per_inertia.template cast<U>();
    r->right_inverse = right_inverse.template cast<U>();
    r->last_row_cofactors = last_row_cofactors.template cast<U>();
  }
  // Only the angles, their sines and cosines and (F_X, F_Y) of (11) in scalar U into *r:
  // what a run that multiplies by the double terms (TiltTimes) still reads as U
  // (ClosedLoop::PromotePlainTilt).
  template <class U>
  void CastAnglesTo(TiltTerms<U>* r) const {
    r->alpha = alpha.template cast<U>();
    r->trig.s = trig.s.template cast<U>();
    r->trig.c = trig.c.template cast<U>();
    r->hover_lateral_force = hover_lateral_force.template cast<U>();
  }
  // The products' terms, which a run that multiplies by their double copies leaves unread
  // (after CastAnglesTo), left as they were: without NDEBUG (the sanitizer build) set to NaN,
  // so that a reader shows (as PlantTiltTerms::MarkUnread).
  void MarkProductTermsUnread() {
#ifndef NDEBUG
    const T nan(std::numeric_limits<double>::quiet_NaN());
    thrust.setConstant(nan);
    torque_per_inertia.setConstant(nan);
    right_inverse.setConstant(nan);
    last_row_cofactors.setConstant(nan);
#endif
  }
};

// Products with a tilt term m (F, M, M^+, c of TiltTerms) in the hot loop. `plain` is m's
// double copy when the tilt terms carry no derivative (a plain gait and model in a run on
// Jets seeded elsewhere, ClosedLoop::GaitTiltTerms), else null. With it, a Jet run
// multiplies its Jets by doubles (kTakesDoubleFactors, types.h); the same values, and
// derivatives that differ at most in the sign of a zero. Other scalars always take m.

// m x.
template <class T, int R, int C, int K>
Eigen::Matrix<T, R, K> TiltTimes(const Eigen::Matrix<T, R, C>& m,
                                 const Eigen::Matrix<double, R, C>* plain,
                                 const Eigen::Matrix<T, C, K>& x) {
  if constexpr (kTakesDoubleFactors<T>) {
    if (plain) return *plain * x;
  }
  return m * x;
}
// x m.
template <class T, int R, int C, int K>
Eigen::Matrix<T, K, C> TimesTilt(const Eigen::Matrix<T, K, R>& x, const Eigen::Matrix<T, R, C>& m,
                                 const Eigen::Matrix<double, R, C>* plain) {
  if constexpr (kTakesDoubleFactors<T>) {
    if (plain) return x * *plain;
  }
  return x * m;
}
// x . m for a vector m.
template <class T, int R>
T TiltDot(const Eigen::Matrix<T, R, 1>& x, const Eigen::Matrix<T, R, 1>& m,
          const Eigen::Matrix<double, R, 1>* plain) {
  if constexpr (kTakesDoubleFactors<T>) {
    if (plain) return x.dot(*plain);
  }
  return x.dot(m);
}
// m s for a vector m and a scalar s.
template <class T, int R>
Eigen::Matrix<T, R, 1> TiltScaled(const Eigen::Matrix<T, R, 1>& m,
                                  const Eigen::Matrix<double, R, 1>* plain, const T& s) {
  if constexpr (kTakesDoubleFactors<T>) {
    if (plain) return *plain * s;
  }
  return m * s;
}

// The plant quantities the controller reads.
template <class T>
struct PlantView {
  Vec3<T> position, velocity;  // world frame
  Mat3<T> R_WB;                // body to world
  Vec2<T> roll_pitch;          // roll, pitch of R_WB (Z-Y-X Euler angles)
  Vec3<T> omega_B;             // body rates
  Vec3<T> omega_B_dot;         // I_B^-1 tau(alpha) w, eq. (4)
  Vec3<T> acceleration;        // P'' of eq. (1)
  Vec3<T> thrust_B;            // F(alpha) w, body-frame force
  Vec4<T> rotor_speed;         // signed varpi
  Vec4<T> tilt_rate;           // alpha' (the servos', or the gait's for ideal servos)
  bool tilt_moves = false;     // alpha can change during the flight (not a fixed ideal gait)
};

// The exact decoupler (controller.decoupler: exact; derivation in docs/exact_decoupler.md).
//
// While the attitude is held (omega_B' = 0 in (4)), tau(alpha) w = 0, so w is parallel to
// the hover thrust vector w* of (11) and the body-frame force F(alpha) w is parallel to
// f = F(alpha) w* = (F_X, F_Y, m g) (docs/conventions.md reading of (11)). Eq. (1) then produces
// the horizontal acceleration (X'', Y'') exactly when R(phi, theta, psi_r) f is parallel to d =
// (X''_d, Y''_d, g) (the altitude row of (18) sets the magnitude). With u = f / |f| and n =
// Rz(psi_r)^T d / |d| this is Ry(theta) Rx(phi) u = n (Z-Y-X angles, (2)):
//   - Rx keeps u_x, so the first row of Ry(-theta) n = Rx(phi) u reads
//     n_x cos(theta) - n_z sin(theta) = u_x, i.e. theta = atan2(n_x, n_z) - asin(u_x / r),
//     r = sqrt(n_x^2 + n_z^2) (the branch through theta = 0 at hover);
//   - phi is then the angle that turns (u_y, u_z) into (v_y, v_z) = (n_y, n_x sin(theta) +
//     n_z cos(theta)) (equal lengths, since Ry and Rx keep norms).
// A closed form, no iteration. Linearized in the small angles and in f_x, f_y << m g it is
// (29)-(30) with (9)-(10): phi = -Y''_d/g + F_Y/(m g), theta = X''_d/g - F_X/(m g) at psi_r = 0.
// A solution exists iff u_x^2 <= r^2 = 1 - n_y^2; `slack` = 1 - n_y^2 - u_x^2 says how far
// from that edge the command is. asin(s) is written atan2(s, sqrt(|1 - s^2|)) so that an
// infeasible command stays finite (the run stops on slack <= 0, simulation.h): no branch.
template <class T>
struct ExactAttitude {
  T roll, pitch;
  T slack;  // 1 - n_y^2 - u_x^2: a solution exists iff > 0
};

template <class T>
ExactAttitude<T> ExactAttitudeReference(const Vehicle<T>& v, const TiltTerms<T>& tilt,
                                        const Vec2<T>& accel_d, const T& s_psi, const T& c_psi) {
  using std::abs;
  using std::cos;
  using std::sin;
  using std::sqrt;
  const T& fx = tilt.hover_lateral_force[0];
  const T& fy = tilt.hover_lateral_force[1];
  const T fz = v.mass * v.gravity;
  const T u_x = fx / sqrt(fx * fx + fy * fy + fz * fz);
  // d in the yaw frame, unnormalized (only its direction matters): Rz(psi_r)^T d.
  const T dx = c_psi * accel_d[0] + s_psi * accel_d[1];
  const T dy = -s_psi * accel_d[0] + c_psi * accel_d[1];
  const T& dz = v.gravity;
  const T d_norm2 = dx * dx + dy * dy + dz * dz;
  ExactAttitude<T> out;
  // r^2 - u_x^2 = (dx^2 + dz^2 - u_x^2 |d|^2) / |d|^2; asin(u_x / r) as an atan2.
  const T slack_scaled = dx * dx + dz * dz - u_x * u_x * d_norm2;
  out.slack = slack_scaled / d_norm2;
  out.pitch = Atan2(dx, dz) - Atan2(T(u_x * sqrt(d_norm2)), T(sqrt(abs(slack_scaled))));
  const T vy = dy, vz = sin(out.pitch) * dx + cos(out.pitch) * dz;
  out.roll = Atan2(T(fy * vz - fz * vy), T(fy * vy + fz * vz));
  return out;
}

// d/dt of the exact decoupler's (phi_r, theta_r) along the flight, fed forward into (26) (the
// paper takes the reference derivatives as zero): a central difference over +-kStep in time
// of ExactAttitudeReference at alpha +- kStep alpha' and accel_d +- kStep accel_d', with
// accel_d' = K_1 (P_r'' - P'') + K_2 (P_r' - P') from (28) (the reference's jerk is zero or
// not fed forward). Truncation O(kStep^2) and roundoff 1e-16 / kStep, both below 1e-9 of the
// rate. The tilt terms are recomputed only when the tilt moves.
template <class T>
Vec2<T> ExactAttitudeReferenceRate(const Vehicle<T>& v, const TiltTerms<T>& tilt,
                                   const PlantView<T>& x, const ReferencePoint<T>& ref,
                                   const ControllerParams<T>& k, const Vec2<T>& accel_d,
                                   const T& s_psi, const T& c_psi) {
  constexpr double kStep = 1e-4;  // s
  const Vec2<T> accel_rate =
      k.position_k1.cwiseProduct(ref.acceleration.template head<2>() -
                                 x.acceleration.template head<2>()) +
      k.position_k2.cwiseProduct(ref.velocity.template head<2>() - x.velocity.template head<2>());
  const Vec2<T> step_accel = accel_rate * T(kStep);
  ExactAttitude<T> ahead, behind;
  if (x.tilt_moves) {
    const Vec4<T> step_alpha = x.tilt_rate * T(kStep);
    ahead = ExactAttitudeReference(v, TiltTerms<T>::Compute(v, tilt.alpha + step_alpha),
                                   Vec2<T>(accel_d + step_accel), s_psi, c_psi);
    behind = ExactAttitudeReference(v, TiltTerms<T>::Compute(v, tilt.alpha - step_alpha),
                                    Vec2<T>(accel_d - step_accel), s_psi, c_psi);
  } else {
    ahead = ExactAttitudeReference(v, tilt, Vec2<T>(accel_d + step_accel), s_psi, c_psi);
    behind = ExactAttitudeReference(v, tilt, Vec2<T>(accel_d - step_accel), s_psi, c_psi);
  }
  return Vec2<T>(ahead.roll - behind.roll, ahead.pitch - behind.pitch) * T(0.5 / kStep);
}

template <class T>
struct ControlOutput {
  Vec4<T> rotor_acceleration;  // U = varpi', eq. (19)
  Vec2<T> attitude_reference;  // (phi_r, theta_r), eqs. (29)-(30)
  T determinant;               // det of the decoupling matrix Delta of (18)
  T decoupler_slack = T(1);    // exact decoupler: ExactAttitude::slack (1 for the others)
};

// The scalars the control law takes from the model and the yaw reference: sin and cos of
// psi_r, 1/g and 1/(m g) of (7)-(10), 1/m of the altitude row of (18). They change only with
// the model, so the closed loop computes them once (Of), in T arithmetic as the law used
// them (a Jet's inverse_g / m multiplies by 1/m, which rounds unlike the double quotient).
template <class S>
struct ControlFactors {
  S yaw_sin, yaw_cos, inverse_g, inverse_mg, inverse_mass;

  static ControlFactors Of(const Vehicle<S>& v, const ControllerParams<S>& k) {
    ControlFactors f;
    f.yaw_sin = k.yaw_reference_sin;
    f.yaw_cos = k.yaw_reference_cos;
    f.inverse_g = S(1) / v.gravity;
    f.inverse_mg = f.inverse_g / v.mass;
    f.inverse_mass = S(1) / v.mass;
    return f;
  }

  // The values as doubles in *out; true when that loses nothing (each IsPlain): a Jet run
  // whose model and yaw reference carry no derivative (a gain problem) then multiplies by
  // the doubles (one multiplication per direction, not a Jet product), the same values.
  bool PlainValues(ControlFactors<double>* out) const {
    bool plain = tiltopt::PlainCopy(yaw_sin, &out->yaw_sin);
    plain = tiltopt::PlainCopy(yaw_cos, &out->yaw_cos) && plain;
    plain = tiltopt::PlainCopy(inverse_g, &out->inverse_g) && plain;
    plain = tiltopt::PlainCopy(inverse_mg, &out->inverse_mg) && plain;
    return tiltopt::PlainCopy(inverse_mass, &out->inverse_mass) && plain;
  }
};

// One evaluation of the control law, with the factors f of scalar S (T, or double in a Jet
// run whose factors carry no derivative); see ComputeControl.
template <class T, class S>
void ControlLaw(const Vehicle<T>& v, const ControllerParams<T>& k, const TiltTerms<T>& tilt,
                const PlantView<T>& x, const ReferencePoint<T>& ref, const TiltTerms<double>* plain,
                const ControlFactors<S>& f, ControlOutput<T>* out) {
  using std::abs;
  using std::atan2;
  using std::cos;
  using std::sin;

  // Position PD (28); the acceleration is fed forward only on request (section 6.3).
  const Vec2<T> accel_ff =
      k.acceleration_feedforward ? Vec2<T>(ref.acceleration.template head<2>()) : Vec2<T>::Zero();
  const Vec2<T> accel_d =
      accel_ff +
      k.position_k1.cwiseProduct(ref.velocity.template head<2>() - x.velocity.template head<2>()) +
      k.position_k2.cwiseProduct(ref.position.template head<2>() - x.position.template head<2>());

  // Decoupler: (7)-(8), plus (F_Y, -F_X)/(m g) for the modified one (9)-(10), (29)-(30).
  const S& s_psi = f.yaw_sin;
  const S& c_psi = f.yaw_cos;
  T phi_r = (accel_d[0] * s_psi - accel_d[1] * c_psi) * f.inverse_g;
  T theta_r = (accel_d[0] * c_psi + accel_d[1] * s_psi) * f.inverse_g;
  if (k.decoupler == DecouplerType::kModified) {
    phi_r += tilt.hover_lateral_force[1] * f.inverse_mg;
    theta_r -= tilt.hover_lateral_force[0] * f.inverse_mg;
  }
  Vec3<T> attitude_reference_rate = Vec3<T>::Zero();  // zero for (7)-(11), as the paper
  out->decoupler_slack = T(1);
  if (k.decoupler == DecouplerType::kExact) {
    const T& s_yaw = k.yaw_reference_sin;
    const T& c_yaw = k.yaw_reference_cos;
    const ExactAttitude<T> exact = ExactAttitudeReference(v, tilt, accel_d, s_yaw, c_yaw);
    phi_r = exact.roll;
    theta_r = exact.pitch;
    out->decoupler_slack = exact.slack;
    attitude_reference_rate.template head<2>() =
        ExactAttitudeReferenceRate(v, tilt, x, ref, k, accel_d, s_yaw, c_yaw);
  }
  out->attitude_reference << phi_r, theta_r;

  // Third-order PD (26) on (phi, theta, psi); reference derivatives are zero. The yaw error
  // psi_r - psi, wrapped to (-pi, pi], comes straight from R: (cos psi, sin psi) is
  // (R00, R10) up to the positive factor cos(theta), and atan2 ignores that factor.
  const T r00 = x.R_WB(0, 0), r10 = x.R_WB(1, 0);
  const Vec3<T> angle_error(phi_r - x.roll_pitch[0], theta_r - x.roll_pitch[1],
                            Atan2(T(s_psi * r00 - c_psi * r10), T(c_psi * r00 + s_psi * r10)));
  Vec4<T> v_desired;
  v_desired.template head<3>() = -k.attitude_k1.cwiseProduct(x.omega_B_dot) +
                                 k.attitude_k2.cwiseProduct(attitude_reference_rate - x.omega_B) +
                                 k.attitude_k3.cwiseProduct(angle_error);
  // (27) on Z, with Z_r''' = 0 for the references of section 6.
  v_desired[3] = k.altitude_k1 * (ref.acceleration[2] - x.acceleration[2]) +
                 k.altitude_k2 * (ref.velocity[2] - x.velocity[2]) +
                 k.altitude_k3 * (ref.position[2] - x.position[2]);

  // Decoupling matrix and drift of (18): Delta = A diag(2|varpi|), w_i' = 2|varpi_i| varpi_i'
  // (16). Ma = [0 0 1] R omega^ F w / m (the alpha' = 0 assumption (17) drops the rest).
  const Eigen::Matrix<T, 1, 3> r_row3 = x.R_WB.row(2) * f.inverse_mass;
  const Vec4<T> a = TimesTilt(r_row3, tilt.thrust, plain ? &plain->thrust : nullptr).transpose();
  v_desired[3] -= r_row3.dot(x.omega_B.cross(x.thrust_B));

  // Solve A z = v_desired by the block formula of TiltTerms; then U = z / (2|varpi|).
  // A singular A gives a zero determinant and non-finite U, which the run loop reports.
  const Vec4<double>* c_plain = plain ? &plain->last_row_cofactors : nullptr;
  const T det_a = TiltDot(a, tilt.last_row_cofactors, c_plain);
  const Vec4<T> z_p = TiltTimes(tilt.right_inverse, plain ? &plain->right_inverse : nullptr,
                                Vec3<T>(v_desired.template head<3>()));
  const Vec4<T> z =
      z_p + TiltScaled(tilt.last_row_cofactors, c_plain, T((v_desired[3] - a.dot(z_p)) / det_a));
  T det_delta = det_a;
  for (int i = 0; i < 4; ++i) {
    const T two_abs_speed = 2.0 * abs(x.rotor_speed[i]);
    out->rotor_acceleration[i] = z[i] / two_abs_speed;
    det_delta *= two_abs_speed;
  }
  out->determinant = det_delta;
}

// One evaluation of the control law. Delta U = v is solved by the branch-free block formula
// of TiltTerms (no pivoting, so it works for any scalar); the determinant of Delta is
// reported so the caller can stop a run that approaches a singularity. `plain`: tilt's
// double values when it carries no derivative (TiltTimes), or null; `plain_factors`:
// `factors` as doubles when they carry none (ControlFactors::PlainValues), or null. Into *out
// in place (the hot loop's workspace; a Jet constructed afresh is zeroed first).
template <class T>
void ComputeControl(const Vehicle<T>& v, const ControllerParams<T>& k, const TiltTerms<T>& tilt,
                    const PlantView<T>& x, const ReferencePoint<T>& ref,
                    const TiltTerms<double>* plain, const ControlFactors<T>& factors,
                    const ControlFactors<double>* plain_factors, ControlOutput<T>* out) {
  if constexpr (kTakesDoubleFactors<T>) {
    if (plain_factors) return ControlLaw(v, k, tilt, x, ref, plain, *plain_factors, out);
  }
  ControlLaw(v, k, tilt, x, ref, plain, factors, out);
}

}  // namespace tiltopt
