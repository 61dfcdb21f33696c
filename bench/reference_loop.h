// The reference for every speed figure: the paper's closed loop written by hand, as one
// plain function over plain arrays (no templates, no Eigen, no model/workspace split),
// fixed-step RK4, and a 4x4 partial-pivot solve of the decoupling system at every
// right-hand-side evaluation.
//
// Same equations and conventions as include/tiltopt/core/ (docs/conventions.md): (1)-(6) with the
// quaternion form of (6), the gaits (33)-(34) with alpha = (-rho, -rho, rho, rho), the
// decoupler (7)-(11), the third-order PD (26)-(27), the position PD (28) and the feedback
// linearization (18)-(19) with body rates as attitude derivatives. Steps end at every
// multiple of T/2 (and the stage that selects the gait's piece is the step's midpoint), so
// the instant switch keeps fourth order, exactly as the toolkit's run loop does. It computes
// what the toolkit reports for a run: final state and error, sup_error at step ends over
// t >= settle_time, and ise, iae, effort integrated as states. It does no fault detection
// beyond tracking the smallest |det| of the decoupling matrix.
//
// Written the way a careful engineer would write it by hand: the tilt-dependent terms
// (one sin/cos pair, F, tau, the hover thrust vector) are recomputed only when rho changes;
// the same math-library calls as the toolkit (atan for roll, asin for pitch).
//
// tests/bench/reference_loop_test.cc asserts that it agrees with the toolkit's closed loop.
#pragma once

#include "tiltopt/core/config.h"

namespace tiltopt_bench {

// Everything the loop reads, as plain numbers.
struct HandLoopInput {
  double mass, arm_length, gravity, kf, km, inertia[3];
  int gait;  // 0 fixed, 1 cat trot instant (33), 2 cat trot continuous (34)
  double rho, amplitude, period;
  bool modified_decoupler;
  bool acceleration_feedforward;
  double yaw_reference;
  double att_k1[3], att_k2[3], att_k3[3];
  double alt_k1, alt_k2, alt_k3;
  double pos_k1[2], pos_k2[2];
  int reference;  // 0 setpoint, 1 line, 2 circle
  double ref_point[3], ref_velocity[3], radius, angular_rate;
  double x0[17];  // position, velocity, quaternion (w, x, y, z), omega_B, signed varpi
  double step, duration, settle_time;
};

struct HandLoopOutput {
  double state[20];  // x0's layout, then ise, iae, effort
  double final_error[3];
  double sup_error = 0.0, ise = 0.0, iae = 0.0, effort = 0.0;
  double min_abs_determinant = 0.0;
  long evaluations = 0, steps = 0;
};

// The input for a config the loop covers: no plant block, no explicit fixed-gait angles.
// Throws std::invalid_argument otherwise.
HandLoopInput HandLoopInputFromConfig(const tiltopt::Config& c);

HandLoopOutput RunHandWrittenLoop(const HandLoopInput& in);

}  // namespace tiltopt_bench
