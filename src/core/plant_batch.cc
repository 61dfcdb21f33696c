#include "tiltopt/core/plant_batch.h"

#include "tiltopt/core/batched.h"

namespace tiltopt {

bool CanBatchPlants(const Config& config, const std::vector<std::string>& keys) {
  for (const std::string& key : keys) {
    if (key.rfind("plant.", 0) != 0) return false;
  }
  return ParseIntegratorType(config.sim.integrator) == IntegratorType::kRk4;
}

std::vector<RunResult<double>> RunSampledPlants(const Config& config,
                                                const std::vector<PlantConfig>& plants,
                                                const std::atomic<bool>* stop) {
  RunOptions options = RunOptions::FromConfig(config.sim);
  options.stop = stop;
  auto ideal = [&](const PlantConfig& p) {
    return Plant<double>::FromConfig(p, config.vehicle).ideal_servo;
  };
  bool same_servos = true;
  for (const PlantConfig& p : plants) same_servos = same_servos && ideal(p) == ideal(plants[0]);
  if (same_servos && options.integrator == IntegratorType::kRk4) {
    return RunBatchedRk4<kPlantLanes>(config, plants, options);
  }
  std::vector<RunResult<double>> results;
  for (const PlantConfig& p : plants) {
    Config c = config;
    c.plant = p;
    const ClosedLoop<double> model = ClosedLoop<double>::FromConfig(c);
    results.push_back(RunClosedLoop(model, model.InitialState(c.initial), options,
                                    [](double, const ClosedLoopState<double>&) {}));
  }
  return results;
}

}  // namespace tiltopt
