// Batched runs (batched.h): sampled plants in lockstep, ClosedLoop<Lanes<N>>, each lane
// against an unbatched RunClosedLoop of the same config; and plant_batch.h, which runs
// sampled plants batched where it can, one by one where not.
//
// Tolerance: none, bit for bit. Every lane performs the double run's IEEE operations in the
// same order (lanes.h: + - * / and sqrt are correctly rounded in SIMD as in scalar code, and
// the transcendental functions are the same libm calls), so any difference in any bit is a
// lane that computed something else (a wrong lane in a blend, a decision taken for the whole
// batch). The issue allows "the last few ulps"; we need none. (A build that contracts a * b
// + c into FMAs differently in the two paths would break this: the portable build targets
// x86-64, and the native one, TILTOPT_ARCH, adds -mno-fma; see README "Speed".)
#include "tiltopt/core/batched.h"

#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "tiltopt/core/closed_loop.h"
#include "tiltopt/core/plant_batch.h"
#include "tiltopt/core/simulation.h"

namespace tiltopt {
namespace {

uint64_t Bits(double x) {
  uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}

// The paper's line flight (42), rk4 at the default 5 ms, short enough for a test, with a
// settle time inside it so the windowed metrics count.
Config LineConfig(const char* gait, const char* decoupler) {
  Config c;
  c.reference.type = "line";
  c.gait.type = gait;
  c.gait.waveform = "smooth_square";  // for "periodic": a tilt that moves on every step
  c.controller.decoupler = decoupler;
  c.sim.integrator = "rk4";
  c.sim.duration = 12.0;
  c.sim.settle_time = 4.0;
  return c;
}

RunResult<double> Unbatched(Config c, const PlantConfig& plant) {
  c.plant = plant;
  const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
  return RunClosedLoop(model, model.InitialState(c.initial), RunOptions::FromConfig(c.sim),
                       [](double, const ClosedLoopState<double>&) {});
}

#define EXPECT_SAME_BITS(a, b) EXPECT_EQ(Bits(a), Bits(b)) << #a << ": " << (a) << " vs " << (b)

void ExpectSameResult(const RunResult<double>& batched, const RunResult<double>& alone) {
  EXPECT_EQ(RunStatusName(batched.status), std::string(RunStatusName(alone.status)));
  EXPECT_EQ(batched.cause, alone.cause);
  EXPECT_SAME_BITS(batched.t_end, alone.t_end);
  EXPECT_EQ(batched.steps, alone.steps);
  EXPECT_EQ(batched.rhs_evaluations, alone.rhs_evaluations);
  for (int i = 0; i < StateIndex::kSize; ++i) {
    EXPECT_SAME_BITS(batched.final_state[i], alone.final_state[i]) << " state " << i;
  }
  for (int i = 0; i < 3; ++i) EXPECT_SAME_BITS(batched.final_error[i], alone.final_error[i]);
  EXPECT_SAME_BITS(batched.sup_error, alone.sup_error);
  EXPECT_SAME_BITS(batched.ise, alone.ise);
  EXPECT_SAME_BITS(batched.iae, alone.iae);
  EXPECT_SAME_BITS(batched.effort, alone.effort);
  EXPECT_SAME_BITS(batched.min_decoupling_margin, alone.min_decoupling_margin);
  EXPECT_SAME_BITS(batched.min_decoupling_margin_value, alone.min_decoupling_margin_value);
  EXPECT_SAME_BITS(batched.max_rotor_speed, alone.max_rotor_speed);
  EXPECT_SAME_BITS(batched.max_rotor_speed_value, alone.max_rotor_speed_value);
  EXPECT_SAME_BITS(batched.max_attitude, alone.max_attitude);
  EXPECT_SAME_BITS(batched.max_tilt_rate, alone.max_tilt_rate);
  EXPECT_SAME_BITS(batched.max_rotor_acceleration, alone.max_rotor_acceleration);
  EXPECT_SAME_BITS(batched.max_rotor_acceleration_value, alone.max_rotor_acceleration_value);
  EXPECT_SAME_BITS(batched.rotor_saturation_time, alone.rotor_saturation_time);
}

// Sampled plants with ideal servos: the nominal plant, mismatched bodies, a center-of-mass
// offset, rotor limits that engage, and plants that fail (too little thrust, too heavy, a
// rotor fault threshold above the flight's speeds) at different instants.
std::vector<PlantConfig> SampledPlants(const Config& c) {
  std::vector<PlantConfig> p(9);
  p[1].mass = c.vehicle.mass * 1.1;
  p[2].thrust_coefficient = c.vehicle.thrust_coefficient * 0.97;
  p[2].inertia = c.vehicle.inertia * 1.2;
  p[3].center_of_mass = Eigen::Vector3d(0.01, -0.005, 0.0);
  p[4].rotor.max_acceleration = 400.0;
  p[4].rotor.max_speed = 1.02 * Vehicle<double>::FromConfig(c.vehicle).HoverRotorSpeed();
  p[5].thrust_coefficient = c.vehicle.thrust_coefficient * 0.5;
  p[6].mass = c.vehicle.mass * 3.0;
  p[7].rotor.min_speed = 0.995 * Vehicle<double>::FromConfig(c.vehicle).HoverRotorSpeed();
  p[8].drag_coefficient = c.vehicle.drag_coefficient * 1.3;
  p[8].arm_length = c.vehicle.arm_length * 0.9;
  return p;
}

// A batch's controller model is plain (ClosedLoop::GaitTiltTerms computes its tilt terms
// once) only while every lane holds the same vehicle; a differing lane makes it not plain,
// and the check reads each lane before Shared() would assert that they agree.
TEST(Batched, AVehicleIsPlainOnlyWhileItsLanesAgree) {
  const VehicleConfig config;
  Vehicle<Lanes<4>> v = Vehicle<Lanes<4>>::FromConfig(config);
  Vehicle<double> out;
  ASSERT_TRUE(PlainVehicle(v, &out));
  EXPECT_EQ(out.mass, config.mass);
  EXPECT_EQ(out.inertia, config.inertia);
  v.inertia[1][2] *= 1.1;
  EXPECT_FALSE(PlainVehicle(v, &out));
}

// 9 plants in batches of 2 (the library's kPlantLanes) and of 4, the last one padded, every
// gait and the three decouplers: each lane's result is its unbatched run's, and some lanes
// fail while the others go on.
TEST(Batched, EachLaneIsItsUnbatchedRunBitForBit) {
  static_assert(kPlantLanes == 2, "test the width RunSampledPlants uses");
  int failed = 0, ok = 0;
  for (const char* gait : {"fixed", "cat_trot_instant", "cat_trot_continuous", "periodic"}) {
    for (const char* decoupler : {"conventional", "modified", "exact"}) {
      const Config c = LineConfig(gait, decoupler);
      const std::vector<PlantConfig> plants = SampledPlants(c);
      const RunOptions options = RunOptions::FromConfig(c.sim);
      const std::vector<RunResult<double>> by2 = RunBatchedRk4<2>(c, plants, options);
      const std::vector<RunResult<double>> by4 = RunBatchedRk4<4>(c, plants, options);
      ASSERT_EQ(by2.size(), plants.size());
      ASSERT_EQ(by4.size(), plants.size());
      for (size_t i = 0; i < plants.size(); ++i) {
        SCOPED_TRACE(std::string(gait) + " " + decoupler + " plant " + std::to_string(i));
        const RunResult<double> alone = Unbatched(c, plants[i]);
        ExpectSameResult(by2[i], alone);
        ExpectSameResult(by4[i], alone);
        (alone.status == RunStatus::kOk ? ok : failed) += 1;
      }
    }
  }
  // The set must exercise both: lanes that stop early next to lanes that finish.
  EXPECT_GE(failed, 9);
  EXPECT_GE(ok, 27);
}

// Lagging, rate-limited servos (the tilt angles are states), different per lane; 8 lanes.
TEST(Batched, ServoPlantsMatchTheirUnbatchedRuns) {
  const Config c = LineConfig("cat_trot_continuous", "modified");
  std::vector<PlantConfig> plants(6);
  for (size_t i = 0; i < plants.size(); ++i) {
    plants[i].servo.time_constant = 0.01 + 0.01 * static_cast<double>(i);
    plants[i].servo.rate_limit = 3.0 - 0.3 * static_cast<double>(i);
    plants[i].mass = c.vehicle.mass * (1.0 + 0.02 * static_cast<double>(i));
  }
  const std::vector<RunResult<double>> batched =
      RunBatchedRk4<8>(c, plants, RunOptions::FromConfig(c.sim));
  for (size_t i = 0; i < plants.size(); ++i) {
    SCOPED_TRACE("plant " + std::to_string(i));
    ExpectSameResult(batched[i], Unbatched(c, plants[i]));
  }
}

// Every call a run's observer gets, in order: 'x' for a state (t, then each entry), 'm' for
// a step start's decoupling margin (ObservesStepStart), as bits.
struct Recorder {
  std::vector<std::pair<char, uint64_t>> calls;
  void operator()(double t, const ClosedLoopState<double>& x) {
    calls.emplace_back('x', Bits(t));
    for (int i = 0; i < StateIndex::kSize; ++i) calls.emplace_back('x', Bits(x[i]));
  }
  void StepStart(const double& decoupling_margin) {
    calls.emplace_back('m', Bits(decoupling_margin));
  }
};

void ExpectSameCalls(const Recorder& batched, const Recorder& alone) {
  ASSERT_EQ(batched.calls.size(), alone.calls.size());
  for (size_t k = 0; k < alone.calls.size(); ++k) {
    ASSERT_EQ(batched.calls[k], alone.calls[k]) << "call entry " << k;
  }
}

// A lane's observer sees what it would as RunClosedLoop's observer of that plant's run: the
// same calls in the same order with the same bits, each rk4 step's first-stage margin
// included (the run-health rows of a robust problem are built from them). Plants with
// lagging servos of different time constants (so that the lanes' tilt angles, and with them
// their decoupling margins, differ) and the failing set of SampledPlants, through
// RunSampledPlants (batches of kPlantLanes) and RunBatchedRk4<4>.
TEST(Batched, EachLanesObserverSeesWhatItWouldInItsOwnRun) {
  const Config c = LineConfig("cat_trot_continuous", "modified");
  std::vector<PlantConfig> servo_plants(5);
  for (size_t i = 0; i < servo_plants.size(); ++i) {
    servo_plants[i].servo.time_constant = 0.01 + 0.01 * static_cast<double>(i);
    servo_plants[i].mass = c.vehicle.mass * (1.0 + 0.02 * static_cast<double>(i));
  }
  int margins = 0;
  for (const std::vector<PlantConfig>& plants : {servo_plants, SampledPlants(c)}) {
    std::vector<Recorder> by_lanes(plants.size()), by4(plants.size());
    const std::vector<RunResult<double>> runs = RunSampledPlants(c, plants, &by_lanes);
    RunBatchedRk4<4>(c, plants, RunOptions::FromConfig(c.sim), &by4);
    for (size_t i = 0; i < plants.size(); ++i) {
      SCOPED_TRACE("plant " + std::to_string(i));
      Config ci = c;
      ci.plant = plants[i];
      const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(ci);
      Recorder alone;
      ExpectSameResult(runs[i], RunClosedLoop(model, model.InitialState(ci.initial),
                                              RunOptions::FromConfig(ci.sim), alone));
      ExpectSameCalls(by_lanes[i], alone);
      ExpectSameCalls(by4[i], alone);
      for (const auto& call : alone.calls) margins += call.first == 'm';
    }
  }
  EXPECT_GT(margins, 10000);  // a step start's margin for each of the runs' steps
}

TEST(Batched, RejectsWhatItCannotBatch) {
  Config c = LineConfig("fixed", "modified");
  std::vector<PlantConfig> plants(2);
  plants[1].servo.time_constant = 0.02;
  EXPECT_THROW(RunBatchedRk4<2>(c, plants, RunOptions::FromConfig(c.sim)), std::invalid_argument);
  c.sim.integrator = "dopri5";
  plants[1] = PlantConfig();
  EXPECT_THROW(RunBatchedRk4<2>(c, plants, RunOptions::FromConfig(c.sim)), std::invalid_argument);
}

// Which runs of sampled plants may go in lockstep (plant_batch.h).
TEST(PlantBatch, OnlyPlantKeysWithRk4MayBatch) {
  const Config rk4 = LineConfig("fixed", "modified");
  Config dopri5 = rk4;
  dopri5.sim.integrator = "dopri5";
  EXPECT_TRUE(CanBatchPlants(rk4, {"plant.mass", "plant.inertia[1]", "plant.servo.rate_limit"}));
  EXPECT_TRUE(CanBatchPlants(rk4, {}));
  EXPECT_FALSE(CanBatchPlants(rk4, {"plant.mass", "vehicle.mass"}));
  EXPECT_FALSE(CanBatchPlants(rk4, {"controller.attitude.k1[0]"}));
  EXPECT_FALSE(CanBatchPlants(dopri5, {"plant.mass"}));
}

// RunSampledPlants: 11 plants (batches of kPlantLanes, the last one short), some of them failing at
// different instants while the others fly on, each its own unbatched run; then the same with a
// lagging servo in one plant, which a batch cannot hold next to ideal ones, and with dopri5, which
// a batch cannot take: those run one by one, with the same results.
TEST(PlantBatch, EachPlantGetsItsOwnRunBatchedOrNot) {
  Config c = LineConfig("cat_trot_continuous", "modified");
  std::vector<PlantConfig> plants = SampledPlants(c);
  plants.resize(11);
  plants[9].mass = c.vehicle.mass * 0.95;
  plants[10].inertia = c.vehicle.inertia * 1.05;
  int failed_mid_run = 0;
  for (const std::string how : {"batched", "one servo", "dopri5"}) {
    if (how == "one servo") plants[4].servo.time_constant = 0.02;
    if (how == "dopri5") c.sim.integrator = "dopri5";
    const std::vector<RunResult<double>> runs = RunSampledPlants(c, plants);
    ASSERT_EQ(runs.size(), plants.size());
    for (size_t i = 0; i < plants.size(); ++i) {
      SCOPED_TRACE("plant " + std::to_string(i) + ", " + how);
      const RunResult<double> alone = Unbatched(c, plants[i]);
      ExpectSameResult(runs[i], alone);
      if (alone.status != RunStatus::kOk && alone.t_end > 0.0) ++failed_mid_run;
    }
  }
  EXPECT_EQ(failed_mid_run, 3);  // plant 4 (rotor limits that engage), each time
}

}  // namespace
}  // namespace tiltopt
