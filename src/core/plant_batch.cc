#include "tiltopt/core/plant_batch.h"

namespace tiltopt {

bool CanBatchPlants(const Config& config, const std::vector<std::string>& keys) {
  for (const std::string& key : keys) {
    if (key.rfind("plant.", 0) != 0) return false;
  }
  return ParseIntegratorType(config.sim.integrator) == IntegratorType::kRk4;
}

bool SameServos(const Config& config, const std::vector<PlantConfig>& plants) {
  auto ideal = [&](const PlantConfig& p) {
    return Plant<double>::FromConfig(p, config.vehicle).ideal_servo;
  };
  for (const PlantConfig& p : plants) {
    if (ideal(p) != ideal(plants[0])) return false;
  }
  return true;
}

std::vector<RunResult<double>> RunSampledPlants(const Config& config,
                                                const std::vector<PlantConfig>& plants,
                                                const std::atomic<bool>* stop) {
  std::vector<NoRunObserver> none(plants.size());
  return RunSampledPlants(config, plants, &none, stop);
}

}  // namespace tiltopt
