// The shipped configs: configs/default.yaml is the built-in default, and every paper config
// loads and passes or fails `check` as its comments say.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "support/test_util.h"
#include "tiltopt/core/conditions.h"
#include "tiltopt/core/simulate.h"
#include "tiltopt/io/config_io.h"

namespace tiltopt {
namespace {

namespace fs = std::filesystem;

TEST(ShippedConfigs, DefaultYamlIsTheEmbeddedDefault) {
  Config loaded;
  io::ConfigError error;
  ASSERT_TRUE(io::LoadConfig(std::string(TILTOPT_SOURCE_DIR) + "/configs/default.yaml", {}, &loaded,
                             &error))
      << error.ToString();
  EXPECT_EQ(io::ConfigToYaml(loaded), io::ConfigToYaml(Config{}));
}

TEST(ShippedConfigs, PaperConfigsLoadAndOnlyThePrintedGainsFailCheck) {
  const fs::path dir = fs::path(TILTOPT_SOURCE_DIR) / "configs" / "paper";
  int count = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".yaml") continue;
    ++count;
    Config c;
    io::ConfigError error;
    ASSERT_TRUE(io::LoadConfig(entry.path().string(), {}, &c, &error)) << error.ToString();
    const bool printed = entry.path().filename() == "printed_gains.yaml";
    EXPECT_EQ(CheckConditions(c).all_hold, !printed) << entry.path();
  }
  // 10 setpoint + 6 line + 6 circle experiments, and the printed gains.
  EXPECT_EQ(count, 23);
}

// Every paper experiment (the Fig. 4-14 configs): an empty plant: block, and a plant block
// that repeats the vehicle (which runs the plant's own dynamics), give exactly the numbers of
// the config without one.
TEST(ShippedConfigs, PaperConfigsGiveTheSameNumbersWithAPlantEqualToTheVehicle) {
  const fs::path dir = fs::path(TILTOPT_SOURCE_DIR) / "configs" / "paper";
  int count = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".yaml") continue;
    SCOPED_TRACE(entry.path().string());
    Config c, empty_block, explicit_plant;
    io::ConfigError error;
    ASSERT_TRUE(io::LoadConfig(entry.path().string(), {}, &c, &error)) << error.ToString();
    ASSERT_TRUE(io::LoadConfig(entry.path().string(), {"plant={}"}, &empty_block, &error))
        << error.ToString();
    explicit_plant = c;
    explicit_plant.plant.FillUnset(c.vehicle);
    ASSERT_TRUE(explicit_plant.plant.OverridesVehicle());
    const RunSummary a = Simulate(c), b = Simulate(empty_block), d = Simulate(explicit_plant);
    for (const RunSummary* s : {&b, &d}) {
      EXPECT_EQ(a.status, s->status);
      EXPECT_EQ(a.t_end, s->t_end);
      EXPECT_EQ(a.final_error, s->final_error);
      EXPECT_EQ(a.sup_error, s->sup_error);
      EXPECT_EQ(a.ise, s->ise);
      EXPECT_EQ(a.effort, s->effort);
      EXPECT_EQ(a.min_decoupling_margin, s->min_decoupling_margin);
      EXPECT_EQ(a.max_rotor_speed, s->max_rotor_speed);
    }
    ++count;
  }
  EXPECT_EQ(count, 23);
}

}  // namespace
}  // namespace tiltopt
