// Runs of one config on many sampled plants (the Monte Carlo of `tiltopt sensitivity`, a
// problem's sampled and held-out plants of plant.* keys): in lockstep batches (batched.h)
// where they can be, else one by one, with the same results bit for bit either way.
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include "tiltopt/core/batched.h"
#include "tiltopt/core/config.h"
#include "tiltopt/core/simulation.h"

namespace tiltopt {

// The lanes of one lockstep batch, and so the consecutive samples one job of a batch of
// sampled plants runs together. 2 (each value one SSE2 register): with plant_batch.cc compiled
// under the raised inlining limits (CMakeLists.txt), the portable build's fastest width on
// the Monte Carlo's plants and on 16 line plants (README, "Batched runs of sampled plants").
inline constexpr int kPlantLanes = 2;

// True when runs of `config` that differ only in the values of `keys` may run in lockstep:
// every key is a plant.* key (so only config.plant differs between the runs) and
// sim.integrator is rk4 (a batch takes the same fixed steps in every lane).
bool CanBatchPlants(const Config& config, const std::vector<std::string>& keys);

// Whether the plants' servos are all ideal or all not (a batch's servo states are the same
// for every lane), with config's vehicle.
bool SameServos(const Config& config, const std::vector<PlantConfig>& plants);

// For each i, RunClosedLoop of `config` with config.plant = plants[i] (that config's model,
// initial state and RunOptions::FromConfig(config.sim)) and the observer (*observers)[i]. In
// lockstep batches of kPlantLanes (RunBatchedRk4) when the integrator is rk4 and SameServos,
// else one by one; either way each observer sees what it would in its own run. `stop`, when
// raised, ends every run at its next step (RunOptions::stop).
template <class Observer>
std::vector<RunResult<double>> RunSampledPlants(const Config& config,
                                                const std::vector<PlantConfig>& plants,
                                                std::vector<Observer>* observers,
                                                const std::atomic<bool>* stop = nullptr) {
  RunOptions options = RunOptions::FromConfig(config.sim);
  options.stop = stop;
  if (options.integrator == IntegratorType::kRk4 && SameServos(config, plants)) {
    return RunBatchedRk4<kPlantLanes>(config, plants, options, observers);
  }
  std::vector<RunResult<double>> results;
  for (size_t i = 0; i < plants.size(); ++i) {
    Config c = config;
    c.plant = plants[i];
    const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
    results.push_back(
        RunClosedLoop(model, model.InitialState(c.initial), options, (*observers)[i]));
  }
  return results;
}

// The same without observers (instantiated in plant_batch.cc, under the raised limits).
std::vector<RunResult<double>> RunSampledPlants(const Config& config,
                                                const std::vector<PlantConfig>& plants,
                                                const std::atomic<bool>* stop = nullptr);

}  // namespace tiltopt
