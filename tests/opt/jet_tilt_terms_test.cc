// A run on ceres::Jet whose gait and controller model carry no derivative (a gain problem's)
// multiplies its Jets by the double tilt terms (TiltTimes, controller.h; ClosedLoop keeps
// their double values in ClosedLoopWorkspace::tilt_plain), and by the plant's when a
// sampled plant is plain as well (ClosedLoop::PlantDynamics). The reference is the same run
// with the gait also seeded in a fourth direction: its tilt terms are then Jets and go
// through Jet-times-Jet products, the path the finite-difference gradient checks cover. The
// two must agree in the values and in the gain directions. Likewise for the run's times:
// without derivative they are doubles (rk4, dopri5 and dop853 multiply by double steps),
// against a reference whose gait period is seeded.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "tiltopt/core/closed_loop.h"
#include "tiltopt/core/config.h"
#include "tiltopt/core/simulation.h"

namespace tiltopt {
namespace {

using Jet = ceres::Jet<double, 4>;  // 0-2: three gains; 3: the gait (reference run only)

// `sampled`: a plant that is not the controller's model (mass, inertia, center of mass).
Config Flight(const std::string& gait, bool sampled) {
  Config c;
  c.gait.type = gait;
  if (gait == "fixed") c.gait.angles = Eigen::Vector4d(0.3, 0.3, -0.3, -0.3);
  c.reference.type = "line";
  c.sim.integrator = "rk4";
  c.sim.duration = 5.0;
  c.sim.settle_time = 1.0;
  if (sampled) {
    c.plant.mass = 1.03 * c.vehicle.mass;
    c.plant.inertia = 0.97 * c.vehicle.inertia;
    c.plant.center_of_mass = Eigen::Vector3d(2e-3, -1e-3, 0.0);
  }
  return c;
}

// Which gait parameter the fourth direction seeds: none (a gain problem's run), the tilt
// (the amplitude, or a fixed angle), or the period (then the step ends move with it and the
// run's times are Jets).
enum class GaitSeed { kNone, kTilt, kPeriod };

ClosedLoop<Jet> Model(const Config& c, GaitSeed seed) {
  ControllerParams<Jet> k = ControllerParams<Jet>::FromConfig(c.controller, c.reference);
  Gait<Jet> gait = Gait<Jet>::FromConfig(c.gait);
  k.attitude_k1[0].v[0] = 1.0;
  k.attitude_k3[1].v[1] = 1.0;
  k.altitude_k2.v[2] = 1.0;
  if (seed == GaitSeed::kTilt) {
    (c.gait.type == "fixed" ? gait.fixed_angles[0] : gait.amplitude).v[3] = 1.0;
  } else if (seed == GaitSeed::kPeriod) {
    gait.period.v[3] = 1.0;
  }
  return ClosedLoop<Jet>(Vehicle<Jet>::FromConfig(c.vehicle), gait, k,
                         Reference<Jet>::FromConfig(c.reference), c.sim.settle_time,
                         Plant<Jet>::FromConfig(c.plant, c.vehicle));
}

// Whether an evaluation at t took the double tilt terms, and the plant's (seen where the
// plant's terms are computed per evaluation: the continuous and periodic gaits).
struct PlainTerms {
  bool controller = false, plant = false;
};
PlainTerms TakesPlainTerms(const ClosedLoop<Jet>& model, const Config& c, double t) {
  ClosedLoopState<Jet> dx;
  ClosedLoopWorkspace<Jet> ws;
  ws.plant_scratch_plain.thrust.setZero();
  model.Derivative(t, t, model.InitialState(c.initial), &dx, &ws);
  return {ws.tilt_plain != nullptr, ws.plant_scratch_plain.thrust.norm() > 0.0};
}

// Final state and ise after 5 s of `c`, values and the three gain directions. The two runs'
// tilt terms differ by rounding only (the reference's are Jet arithmetic, whose division
// multiplies by the reciprocal; the double terms are the double run's), a few ulps that the
// closed loop carries along: measured at most 1.5e-14 (values) and 2.4e-13 (derivatives,
// fixed gait) relative to each quantity's scale (its largest |value| or |derivative| over
// the state), 6e-15 on ise. 1e-9 bounds that with room, and is below what a wrong product
// gives: the plain products off by 1e-7 relative move the results by 2e-8 to 3e-6; M in
// place of F crashes the plain run (both checked by hand).
void ExpectPlainTermsGiveTheJetTermsRun(const Config& c, GaitSeed reference = GaitSeed::kTilt) {
  const ClosedLoop<Jet> plain = Model(c, GaitSeed::kNone), seeded = Model(c, reference);
  const PlainTerms taken = TakesPlainTerms(plain, c, 1.3);
  ASSERT_TRUE(taken.controller);
  const bool per_evaluation = c.gait.type == "cat_trot_continuous" || c.gait.type == "periodic";
  EXPECT_EQ(taken.plant, per_evaluation && c.plant.mass.has_value());
  ASSERT_FALSE(TakesPlainTerms(seeded, c, 1.3).controller);
  const RunOptions o = RunOptions::FromConfig(c.sim);
  const auto observe = [](double, const auto&) {};
  const RunResult<Jet> a = RunClosedLoop(plain, plain.InitialState(c.initial), o, observe);
  const RunResult<Jet> b = RunClosedLoop(seeded, seeded.InitialState(c.initial), o, observe);
  ASSERT_EQ(a.status, RunStatus::kOk);
  ASSERT_EQ(b.status, RunStatus::kOk);
  if (reference == GaitSeed::kPeriod) {  // the reference's step ends moved with the period
    ASSERT_NE(b.final_state[StateIndex::kPosition].v[3], 0.0);
  }
  double value_scale = 0.0;
  Eigen::Vector3d derivative_scale = Eigen::Vector3d::Zero();
  for (int i = 0; i < StateIndex::kSize; ++i) {
    value_scale = std::max(value_scale, std::abs(b.final_state[i].a));
    derivative_scale = derivative_scale.cwiseMax(b.final_state[i].v.head<3>().cwiseAbs());
  }
  ASSERT_GT(derivative_scale.minCoeff(), 0.0);  // every gain moved the flight
  for (int i = 0; i < StateIndex::kSize; ++i) {
    EXPECT_NEAR(a.final_state[i].a, b.final_state[i].a, 1e-9 * value_scale) << "state " << i;
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(a.final_state[i].v[j], b.final_state[i].v[j], 1e-9 * derivative_scale[j])
          << "state " << i << ", gain " << j;
    }
    EXPECT_EQ(a.final_state[i].v[3], 0.0);  // the plain run has no gait direction
  }
  EXPECT_NEAR(a.ise.a, b.ise.a, 1e-9 * std::abs(b.ise.a));
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(a.ise.v[j], b.ise.v[j], 1e-9 * std::abs(b.ise.v[j])) << "gain " << j;
  }
}

// Every gait with ideal servos, on the model's own plant and on a sampled one.
TEST(JetTiltTerms, DoubleTiltTermsOfAPlainGaitGiveTheJetTermsValuesAndGainDerivatives) {
  for (const bool sampled : {false, true}) {
    for (const std::string gait :
         {"fixed", "cat_trot_instant", "cat_trot_continuous", "periodic"}) {
      SCOPED_TRACE(gait + (sampled ? ", sampled plant" : ", the model's plant"));
      ExpectPlainTermsGiveTheJetTermsRun(Flight(gait, sampled));
    }
  }
}

// A run whose times carry no derivative steps in double t and h (Rk4Step's double factors;
// dopri5 and dop853 likewise), one whose gait period is seeded in T: the reference here,
// for each integrator, on both cat trots (the gaits with breakpoints). Same tolerance as
// above; a step h off by 1e-7 relative in the double-time path alone fails it (checked by
// hand in Rk4Piece and in AdaptiveTrial).
TEST(JetTiltTerms, DoubleTimesOfAPlainGaitGiveTheJetTimesValuesAndGainDerivatives) {
  for (const std::string integrator : {"rk4", "dopri5", "dop853"}) {
    for (const std::string gait : {"cat_trot_instant", "cat_trot_continuous"}) {
      SCOPED_TRACE(gait + ", " + integrator);
      Config c = Flight(gait, false);
      c.sim.integrator = integrator;
      ExpectPlainTermsGiveTheJetTermsRun(c, GaitSeed::kPeriod);
    }
  }
}

}  // namespace
}  // namespace tiltopt
