#include "reference_loop.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace tiltopt_bench {

HandLoopInput HandLoopInputFromConfig(const tiltopt::Config& c) {
  if (c.plant.OverridesVehicle() || c.plant.servo.time_constant != 0.0 ||
      std::isfinite(c.plant.rotor.max_speed) || std::isfinite(c.plant.rotor.max_acceleration)) {
    throw std::invalid_argument("the hand-written loop has no plant block");
  }
  if (c.gait.angles) throw std::invalid_argument("the hand-written loop needs gait.rho");
  HandLoopInput in{};
  const tiltopt::VehicleConfig& v = c.vehicle;
  in.mass = v.mass;
  in.arm_length = v.arm_length;
  in.gravity = v.gravity;
  in.kf = v.thrust_coefficient;
  in.km = v.drag_coefficient;
  for (int i = 0; i < 3; ++i) in.inertia[i] = v.inertia[i];
  in.gait = c.gait.type == "fixed" ? 0 : c.gait.type == "cat_trot_instant" ? 1 : 2;
  in.rho = c.gait.rho;
  in.amplitude = c.gait.amplitude;
  in.period = c.gait.period;
  in.modified_decoupler = c.controller.decoupler == "modified";
  in.acceleration_feedforward = c.reference.acceleration_feedforward;
  in.yaw_reference = c.controller.yaw_reference;
  for (int i = 0; i < 3; ++i) {
    in.att_k1[i] = c.controller.attitude.k1[i];
    in.att_k2[i] = c.controller.attitude.k2[i];
    in.att_k3[i] = c.controller.attitude.k3[i];
  }
  in.alt_k1 = c.controller.altitude.k1;
  in.alt_k2 = c.controller.altitude.k2;
  in.alt_k3 = c.controller.altitude.k3;
  for (int i = 0; i < 2; ++i) {
    in.pos_k1[i] = c.controller.position.k1[i];
    in.pos_k2[i] = c.controller.position.k2[i];
  }
  const tiltopt::ReferenceConfig& r = c.reference;
  in.reference = r.type == "setpoint" ? 0 : r.type == "line" ? 1 : 2;
  for (int i = 0; i < 3; ++i) {
    in.ref_point[i] = in.reference == 0   ? r.setpoint.position[i]
                      : in.reference == 1 ? r.line.start[i]
                                          : r.circle.center[i];
    in.ref_velocity[i] = r.line.velocity[i];
  }
  in.radius = r.circle.radius;
  in.angular_rate = r.circle.angular_rate;
  const tiltopt::InitialConfig& x = c.initial;
  for (int i = 0; i < 3; ++i) {
    in.x0[i] = x.position[i];
    in.x0[3 + i] = x.velocity[i];
    in.x0[10 + i] = x.body_rates[i];
  }
  // Z-Y-X Euler angles to (w, x, y, z).
  const double cr = std::cos(x.attitude[0] / 2), sr = std::sin(x.attitude[0] / 2);
  const double cp = std::cos(x.attitude[1] / 2), sp = std::sin(x.attitude[1] / 2);
  const double cy = std::cos(x.attitude[2] / 2), sy = std::sin(x.attitude[2] / 2);
  in.x0[6] = cr * cp * cy + sr * sp * sy;
  in.x0[7] = sr * cp * cy - cr * sp * sy;
  in.x0[8] = cr * sp * cy + sr * cp * sy;
  in.x0[9] = cr * cp * sy - sr * sp * cy;
  for (int i = 0; i < 4; ++i) in.x0[13 + i] = x.rotor_speed[i];
  in.step = c.sim.step;
  in.duration = c.sim.duration;
  in.settle_time = c.sim.settle_time;
  return in;
}

// Solves a x = b in place (b becomes x) by Gaussian elimination with partial pivoting;
// returns det a.
static double Solve4(double a[4][4], double b[4]) {
  double det = 1.0;
  for (int k = 0; k < 4; ++k) {
    int p = k;
    for (int i = k + 1; i < 4; ++i) {
      if (std::fabs(a[i][k]) > std::fabs(a[p][k])) p = i;
    }
    if (p != k) {
      for (int j = 0; j < 4; ++j) std::swap(a[k][j], a[p][j]);
      std::swap(b[k], b[p]);
      det = -det;
    }
    det *= a[k][k];
    for (int i = k + 1; i < 4; ++i) {
      const double f = a[i][k] / a[k][k];
      for (int j = k + 1; j < 4; ++j) a[i][j] -= f * a[k][j];
      b[i] -= f * b[k];
    }
  }
  for (int k = 3; k >= 0; --k) {
    for (int j = k + 1; j < 4; ++j) b[k] -= a[k][j] * b[j];
    b[k] /= a[k][k];
  }
  return det;
}

HandLoopOutput RunHandWrittenLoop(const HandLoopInput& in) {
  HandLoopOutput out;
  const double m = in.mass, g = in.gravity;
  const double lkf = in.arm_length * in.kf, km = in.km, kf = in.kf;
  const double s_psi = std::sin(in.yaw_reference), c_psi = std::cos(in.yaw_reference);
  const double A = in.amplitude, T = in.period;
  out.min_abs_determinant = std::numeric_limits<double>::infinity();

  // Tilt terms of the current rho: F (3x4), M = I_B^-1 tau (3x4), hover lateral force.
  double cached_rho = std::numeric_limits<double>::quiet_NaN();
  double F[3][4], M[3][4], hover_fx = 0.0, hover_fy = 0.0;

  // x' = f(t, x); `ts` (the step's midpoint) selects the gait's piece.
  auto rhs = [&](double t, double ts, const double* x, double* dx) {
    ++out.evaluations;
    double rho = in.rho;
    if (in.gait != 0) {
      const double n = std::floor(ts / T);
      const bool first_half = ts - n * T <= 0.5 * T;
      if (in.gait == 1) {
        rho = first_half ? A : -A;
      } else {
        const double phase = t - n * T;
        rho = first_half ? A - 4 * A * phase / T : -A + 4 * A * (phase - 0.5 * T) / T;
      }
    }
    if (rho != cached_rho) {
      cached_rho = rho;
      const double s = std::sin(rho), c = std::cos(rho);
      const double sa[4] = {-s, -s, s, s}, ca[4] = {c, c, c, c};  // alpha = (-rho,-rho,rho,rho)
      const double Fn[3][4] = {{0, kf * sa[1], 0, -kf * sa[3]},
                               {kf * sa[0], 0, -kf * sa[2], 0},
                               {-kf * ca[0], kf * ca[1], -kf * ca[2], kf * ca[3]}};
      const double tau[3][4] = {{0, lkf * ca[1] - km * sa[1], 0, -lkf * ca[3] + km * sa[3]},
                                {lkf * ca[0] + km * sa[0], 0, -lkf * ca[2] - km * sa[2], 0},
                                {lkf * sa[0] - km * ca[0], -lkf * sa[1] - km * ca[1],
                                 lkf * sa[2] - km * ca[2], -lkf * sa[3] - km * ca[3]}};
      double D[4][4], w_hover[4] = {0, 0, 0, g};
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 4; ++j) {
          F[i][j] = Fn[i][j];
          M[i][j] = tau[i][j] / in.inertia[i];
          D[i][j] = M[i][j];
        }
      }
      for (int j = 0; j < 4; ++j) D[3][j] = F[2][j] / m;
      Solve4(D, w_hover);  // (11): M w* = 0, [0 0 1] F w* / m = g
      hover_fx = hover_fy = 0.0;
      for (int j = 0; j < 4; ++j) {
        hover_fx += F[0][j] * w_hover[j];
        hover_fy += F[1][j] * w_hover[j];
      }
    }

    const double* p = x;
    const double* v = x + 3;
    const double* q = x + 6;
    const double* om = x + 10;
    const double* wr = x + 13;
    const double qs = 2.0 / (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    const double R[3][3] = {{1 - qs * (q[2] * q[2] + q[3] * q[3]), qs * (q[1] * q[2] - q[0] * q[3]),
                             qs * (q[1] * q[3] + q[0] * q[2])},
                            {qs * (q[1] * q[2] + q[0] * q[3]), 1 - qs * (q[1] * q[1] + q[3] * q[3]),
                             qs * (q[2] * q[3] - q[0] * q[1])},
                            {qs * (q[1] * q[3] - q[0] * q[2]), qs * (q[2] * q[3] + q[0] * q[1]),
                             1 - qs * (q[1] * q[1] + q[2] * q[2])}};
    const double roll = std::atan(R[2][1] / R[2][2]), pitch = std::asin(-R[2][0]);

    double w[4], thrust[3] = {0, 0, 0}, omdot[3] = {0, 0, 0};
    for (int j = 0; j < 4; ++j) w[j] = wr[j] * std::fabs(wr[j]);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 4; ++j) {
        thrust[i] += F[i][j] * w[j];
        omdot[i] += M[i][j] * w[j];
      }
    }
    double acc[3];
    for (int i = 0; i < 3; ++i)
      acc[i] = (R[i][0] * thrust[0] + R[i][1] * thrust[1] + R[i][2] * thrust[2]) / m;
    acc[2] -= g;

    // Reference (41)-(44).
    double pr[3], vr[3] = {0, 0, 0}, ar[3] = {0, 0, 0};
    for (int i = 0; i < 3; ++i) pr[i] = in.ref_point[i];
    if (in.reference == 1) {
      for (int i = 0; i < 3; ++i) {
        pr[i] += in.ref_velocity[i] * t;
        vr[i] = in.ref_velocity[i];
      }
    } else if (in.reference == 2) {
      const double wt = in.angular_rate * t, cw = std::cos(wt), sw = std::sin(wt);
      const double r = in.radius, wc = in.angular_rate;
      pr[0] += r * cw;
      pr[1] += r * sw;
      vr[0] = -r * wc * sw;
      vr[1] = r * wc * cw;
      ar[0] = -r * wc * wc * cw;
      ar[1] = -r * wc * wc * sw;
    }

    // Position PD (28) and the decoupler (7)-(11).
    double ad[2];
    for (int i = 0; i < 2; ++i) {
      ad[i] = (in.acceleration_feedforward ? ar[i] : 0.0) + in.pos_k1[i] * (vr[i] - v[i]) +
              in.pos_k2[i] * (pr[i] - p[i]);
    }
    double phi_r = (ad[0] * s_psi - ad[1] * c_psi) / g;
    double theta_r = (ad[0] * c_psi + ad[1] * s_psi) / g;
    if (in.modified_decoupler) {
      phi_r += hover_fy / (m * g);
      theta_r -= hover_fx / (m * g);
    }
    const double yx = c_psi * R[0][0] + s_psi * R[1][0], yy = s_psi * R[0][0] - c_psi * R[1][0];
    const double err[3] = {phi_r - roll, theta_r - pitch,
                           yx > 0 ? std::atan(yy / yx) : std::atan2(yy, yx)};

    // (26)-(27) and the system (18) in U: Delta U = nu, Delta = [M; a] diag(2|varpi|).
    double nu[4], delta[4][4];
    for (int i = 0; i < 3; ++i) {
      nu[i] = -in.att_k1[i] * omdot[i] - in.att_k2[i] * om[i] + in.att_k3[i] * err[i];
    }
    const double cross[3] = {om[1] * thrust[2] - om[2] * thrust[1],
                             om[2] * thrust[0] - om[0] * thrust[2],
                             om[0] * thrust[1] - om[1] * thrust[0]};
    nu[3] = in.alt_k1 * (ar[2] - acc[2]) + in.alt_k2 * (vr[2] - v[2]) + in.alt_k3 * (pr[2] - p[2]) -
            (R[2][0] * cross[0] + R[2][1] * cross[1] + R[2][2] * cross[2]) / m;
    for (int j = 0; j < 4; ++j) {
      const double two_abs = 2.0 * std::fabs(wr[j]);
      for (int i = 0; i < 3; ++i) delta[i][j] = M[i][j] * two_abs;
      delta[3][j] = (R[2][0] * F[0][j] + R[2][1] * F[1][j] + R[2][2] * F[2][j]) / m * two_abs;
    }
    const double det = Solve4(delta, nu);  // nu is now U
    if (std::fabs(det) < out.min_abs_determinant) out.min_abs_determinant = std::fabs(det);

    for (int i = 0; i < 3; ++i) {
      dx[i] = v[i];
      dx[3 + i] = acc[i];
      dx[10 + i] = omdot[i];
    }
    dx[6] = -0.5 * (q[1] * om[0] + q[2] * om[1] + q[3] * om[2]);
    dx[7] = 0.5 * (q[0] * om[0] + q[2] * om[2] - q[3] * om[1]);
    dx[8] = 0.5 * (q[0] * om[1] + q[3] * om[0] - q[1] * om[2]);
    dx[9] = 0.5 * (q[0] * om[2] + q[1] * om[1] - q[2] * om[0]);
    for (int j = 0; j < 4; ++j) dx[13 + j] = nu[j];
    const double in_window = ts >= in.settle_time ? 1.0 : 0.0;
    const double e[3] = {pr[0] - p[0], pr[1] - p[1], pr[2] - p[2]};
    const double e2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    dx[17] = in_window * e2;
    dx[18] = in_window * std::sqrt(e2 + 1e-300);
    dx[19] = in_window * (nu[0] * nu[0] + nu[1] * nu[1] + nu[2] * nu[2] + nu[3] * nu[3]);
  };

  double x[20], k1[20], k2[20], k3[20], k4[20], xs[20];
  for (int i = 0; i < 17; ++i) x[i] = in.x0[i];
  x[17] = x[18] = x[19] = 0.0;
  // Steps end at every multiple of T/2 (the cat trots' switches and kinks) and at the end;
  // settle_time must be on that grid (it is for the paper's runs: 50 s, T = 2 s).
  const double segment = in.gait == 0 ? in.duration : 0.5 * T;
  double t = 0.0;
  for (long k = 0; k * segment < in.duration; ++k) {
    const double t0 = k * segment;
    const double t1 = std::fmin(t0 + segment, in.duration);
    const long n = std::lround((t1 - t0) / in.step) > 0 ? std::lround((t1 - t0) / in.step) : 1;
    const double h = (t1 - t0) / n;
    for (long s = 1; s <= n; ++s) {
      const double t_next = s == n ? t1 : t0 + s * h, hs = t_next - t, ts = t + 0.5 * hs;
      rhs(t, ts, x, k1);
      for (int i = 0; i < 20; ++i) xs[i] = x[i] + 0.5 * hs * k1[i];
      rhs(t + 0.5 * hs, ts, xs, k2);
      for (int i = 0; i < 20; ++i) xs[i] = x[i] + 0.5 * hs * k2[i];
      rhs(t + 0.5 * hs, ts, xs, k3);
      for (int i = 0; i < 20; ++i) xs[i] = x[i] + hs * k3[i];
      rhs(t + hs, ts, xs, k4);
      for (int i = 0; i < 20; ++i) x[i] += hs / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
      const double qn = std::sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9]);
      for (int i = 6; i < 10; ++i) x[i] /= qn;
      t = t_next;
      ++out.steps;
      if (t >= in.settle_time) {
        double pr0 = in.ref_point[0], pr1 = in.ref_point[1];
        if (in.reference == 1) {
          pr0 += in.ref_velocity[0] * t;
          pr1 += in.ref_velocity[1] * t;
        } else if (in.reference == 2) {
          pr0 += in.radius * std::cos(in.angular_rate * t);
          pr1 += in.radius * std::sin(in.angular_rate * t);
        }
        const double planar = std::hypot(pr0 - x[0], pr1 - x[1]);
        if (planar > out.sup_error) out.sup_error = planar;
      }
    }
  }

  for (int i = 0; i < 20; ++i) out.state[i] = x[i];
  double pr[3] = {in.ref_point[0], in.ref_point[1], in.ref_point[2]};
  if (in.reference == 1) {
    for (int i = 0; i < 3; ++i) pr[i] += in.ref_velocity[i] * t;
  } else if (in.reference == 2) {
    pr[0] += in.radius * std::cos(in.angular_rate * t);
    pr[1] += in.radius * std::sin(in.angular_rate * t);
  }
  for (int i = 0; i < 3; ++i) out.final_error[i] = pr[i] - x[i];
  out.ise = x[17];
  out.iae = x[18];
  out.effort = x[19];
  return out;
}

}  // namespace tiltopt_bench
