// Batched runs (issue 11): runs that share gait, controller, reference and the integrator's
// grid, and differ in the simulated plant only (Monte Carlo and robust-optimization samples
// of plant.*), integrated in lockstep, N plants per ClosedLoop<Lanes<N>> (lanes.h).
//
// The batch takes fixed-step rk4 steps: every lane has the same t and h, so the step grid,
// the gait's pieces and the tilt schedule are decided once for all lanes. What differs per
// lane (the plant's parameters, its state, Clamp and the rotor limits, the monitors' minima
// and maxima) is computed lane by lane. After each step every lane goes through the checks
// and bookkeeping of an unbatched run (ClosedLoopRun::TakeStep, simulation.h), with that
// run's own model: a lane that fails (rotor speed, attitude, non-finite state, singular
// decoupling matrix) stops there with the status, cause, t_end and metrics of its unbatched
// run, and the others go on. Each lane performs the double run's IEEE operations in the
// same order, so its results are those of RunClosedLoop bit for bit (batched_test.cc).
#pragma once

#include <memory>
#include <stdexcept>
#include <utility>
#include <vector>

#include "tiltopt/core/closed_loop.h"
#include "tiltopt/core/config.h"
#include "tiltopt/core/lanes.h"
#include "tiltopt/core/simulation.h"

namespace tiltopt {

// Lane i of a batch's value (a count shared by all lanes is itself).
inline long LaneOf(long x, int) { return x; }
template <int N>
double LaneOf(const Lanes<N>& x, int i) {
  return x[i];
}
template <int N, int R, int C>
Eigen::Matrix<double, R, C> LaneOf(const Eigen::Matrix<Lanes<N>, R, C>& m, int i) {
  return m.unaryExpr([i](const Lanes<N>& x) { return x[i]; });
}

template <int N>
void SetLane(Lanes<N>* x, int i, double v) {
  (*x)[i] = v;
}
template <int N, int R, int C>
void SetLane(Eigen::Matrix<Lanes<N>, R, C>* m, int i, const Eigen::Matrix<double, R, C>& v) {
  for (int k = 0; k < R * C; ++k) (*m)(k)[i] = v(k);
}

// The plant of a batch whose lane i is plants[i]. Lanes may differ in whether the plant
// has a body of its own or rotor limits (a lane without gets the model's body, unlimited
// rotors: the same numbers), not in whether its servos are ideal (their states differ).
template <int N>
Plant<Lanes<N>> GatherPlants(const std::vector<Plant<double>>& plants) {
  Plant<Lanes<N>> b;
  b.separate_body = b.rotor_limits = false;
  b.ideal_servo = plants[0].ideal_servo;
  for (int i = 0; i < N; ++i) {
    const Plant<double>& p = plants[i];
    if (p.ideal_servo != b.ideal_servo) {
      throw std::invalid_argument("a batch's plants must all have ideal servos or none");
    }
    b.separate_body = b.separate_body || p.separate_body;
    b.rotor_limits = b.rotor_limits || p.rotor_limits;
    SetLane(&b.body.mass, i, p.body.mass);
    SetLane(&b.body.arm_length, i, p.body.arm_length);
    SetLane(&b.body.gravity, i, p.body.gravity);
    SetLane(&b.body.thrust_coefficient, i, p.body.thrust_coefficient);
    SetLane(&b.body.drag_coefficient, i, p.body.drag_coefficient);
    SetLane(&b.body.inertia, i, p.body.inertia);
    SetLane(&b.center_of_mass, i, p.center_of_mass);
    SetLane(&b.servo_time_constant, i, p.servo_time_constant);
    SetLane(&b.servo_rate_limit, i, p.servo_rate_limit);
    SetLane(&b.rotor_max_speed, i, p.rotor_max_speed);
    SetLane(&b.rotor_max_acceleration, i, p.rotor_max_acceleration);
    SetLane(&b.rotor_min_speed, i, p.rotor_min_speed);
  }
  return b;
}

// The observer of a run that observes nothing.
struct NoRunObserver {
  void operator()(double, const ClosedLoopState<double>&) const {}
};

namespace internal {

// One batch of up to N plants in lockstep (RunBatchedRk4 below). Build it, call Run() once.
template <int N, class Observer>
class LockstepBatch {
 public:
  using Batch = Lanes<N>;
  using LaneRun = ClosedLoopRun<double, Observer>;

  // Lanes past plants.size() repeat its last plant (their results are dropped); observers[i]
  // is plant i's.
  LockstepBatch(const Config& config, const std::vector<PlantConfig>& plants,
                const RunOptions& options, Observer* observers)
      : options_(options), lanes_(static_cast<int>(plants.size())) {
    std::vector<Plant<double>> lane_plants;
    for (int i = 0; i < N; ++i) {
      Config c = config;
      c.plant = plants[std::min(i, lanes_ - 1)];
      models_.push_back(std::make_unique<ClosedLoop<double>>(ClosedLoop<double>::FromConfig(c)));
      lane_plants.push_back(models_.back()->plant());
      SetLane(&x_, i, models_.back()->InitialState(c.initial));
    }
    for (int i = 0; i < lanes_; ++i) {
      runs_.push_back(
          std::make_unique<LaneRun>(*models_[i], LaneOf(x_, i), options_, observers[i]));
    }
    model_ = std::make_unique<ClosedLoop<Batch>>(
        Vehicle<Batch>::FromConfig(config.vehicle), Gait<Batch>::FromConfig(config.gait),
        ControllerParams<Batch>::FromConfig(config.controller, config.reference),
        Reference<Batch>::FromConfig(config.reference), config.sim.settle_time,
        GatherPlants<N>(lane_plants));
  }

  std::vector<RunResult<double>> Run() {
    for (auto& run : runs_) run->Start();
    double t = 0.0;
    while (AnyRunning() && t < options_.duration) {
      double unused;
      const Rk4Grid grid = Rk4Grid::Of(t, runs_[0]->NextStop(t, &unused), options_.step);
      for (long i = 1; i <= grid.n && AnyRunning(); ++i) {
        Step(t, grid.At(i));
        t = grid.At(i);
      }
    }
    std::vector<RunResult<double>> results;
    for (auto& run : runs_) results.push_back(run->Result());
    return results;
  }

 private:
  bool AnyRunning() const {
    for (const auto& run : runs_) {
      if (run->running()) return true;
    }
    return false;
  }

  // One rk4 step of every lane from t (the unbatched run's call), each lane then handed to
  // its run, its first stage's margin before the step (Rk4Piece's hook). A stopped lane goes
  // on from its last state (finite numbers, never read).
  void Step(double t, double t_next) {
    const auto step_start = [&](const ClosedLoopWorkspace<Batch>& ws) {
      if constexpr (ObservesStepStart<double, Observer>::value) {
        for (int j = 0; j < lanes_; ++j) {
          if (runs_[j]->running()) runs_[j]->StepStart(LaneOf(ws.decoupling_margin, j));
        }
      }
    };
    Rk4Step(*model_, t, t_next - t, x_, &x_new_, &ws_, &stages_, step_start);
    model_->Project(&x_new_);
    for (int j = 0; j < lanes_; ++j) {
      LaneRun& run = *runs_[j];
      if (run.running()) {
        VisitMonitors(ws_, lane_ws_, [j](const auto& from, auto& to) { to = LaneOf(from, j); });
        run.TakeStep(t_next, LaneOf(x_new_, j), lane_ws_);
      }
      if (!run.running()) SetLane(&x_new_, j, run.state());
    }
    std::swap(x_, x_new_);
  }

  const RunOptions& options_;
  const int lanes_;
  std::vector<std::unique_ptr<ClosedLoop<double>>> models_;  // each lane's unbatched model
  std::vector<std::unique_ptr<LaneRun>> runs_;
  std::unique_ptr<ClosedLoop<Batch>> model_;
  ClosedLoopState<Batch> x_, x_new_;
  Rk4Stages<ClosedLoopState<Batch>> stages_;
  ClosedLoopWorkspace<Batch> ws_;
  ClosedLoopWorkspace<double> lane_ws_;
};

}  // namespace internal

// RunClosedLoop(model_i, x0_i, options, (*observers)[i]) for each plant i, where model_i and
// x0_i are those of `config` with config.plant = plants[i], in lockstep batches of N lanes:
// results[i] is that run's result (the same numbers bit for bit), and observer i sees what it
// would in that run (the same calls with the same values, StepStart's included). Fixed-step
// rk4 only (an adaptive step would differ per lane); throws std::invalid_argument for another
// integrator, plants of one batch with and without ideal servos, or another number of
// observers than of plants.
template <int N, class Observer>
std::vector<RunResult<double>> RunBatchedRk4(const Config& config,
                                             const std::vector<PlantConfig>& plants,
                                             const RunOptions& options,
                                             std::vector<Observer>* observers) {
  if (options.integrator != IntegratorType::kRk4) {
    throw std::invalid_argument("batched runs take fixed-step rk4 steps (sim.integrator: rk4)");
  }
  if (observers->size() != plants.size()) {
    throw std::invalid_argument("a batch needs one observer per plant");
  }
  std::vector<RunResult<double>> results;
  for (size_t first = 0; first < plants.size(); first += N) {
    const size_t last = std::min(plants.size(), first + N);
    const std::vector<PlantConfig> batch(plants.begin() + first, plants.begin() + last);
    for (auto& r :
         internal::LockstepBatch<N, Observer>(config, batch, options, observers->data() + first)
             .Run()) {
      results.push_back(std::move(r));
    }
  }
  return results;
}

// The same without observers.
template <int N>
std::vector<RunResult<double>> RunBatchedRk4(const Config& config,
                                             const std::vector<PlantConfig>& plants,
                                             const RunOptions& options) {
  std::vector<NoRunObserver> none(plants.size());
  return RunBatchedRk4<N>(config, plants, options, &none);
}

}  // namespace tiltopt
