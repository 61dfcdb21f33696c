// The shipped configs: configs/default.yaml is the built-in default, and every paper config
// loads and passes or fails `check` as its comments say.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "support/test_util.h"
#include "tiltopt/core/conditions.h"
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

}  // namespace
}  // namespace tiltopt
