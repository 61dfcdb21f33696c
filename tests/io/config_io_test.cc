// Tests of the strict YAML config loader, the --set overrides and the writer.
//
// Numbers are compared exactly (EXPECT_EQ, no tolerance): a decimal literal in a YAML file
// and the same literal in C++ both round to the nearest double, and the writer promises an
// exact round trip. Error texts are checked on the parts the loader promises (file, line,
// key, the "expected ..." phrase, the suggestion), not on incidental wording.
#include "tiltopt/io/config_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace tiltopt::io {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

namespace fs = std::filesystem;

// A fresh directory, removed with everything in it at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "tiltopt_config_io_XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) ADD_FAILURE() << "mkdtemp failed";
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string Write(const std::string& name, const std::string& text) const {
    const fs::path file = path_ / name;
    std::ofstream(file) << text;
    return file.string();
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

constexpr char kFile[] = "cfg.yaml";

// Loads `yaml` as if read from kFile, into a fresh default Config.
bool Load(const std::string& yaml, Config* config, ConfigError* error,
          const std::vector<std::string>& overrides = {}) {
  return LoadConfigFromString(yaml, kFile, overrides, config, error);
}

// Expects `yaml` (with `overrides`) to be rejected and returns the error.
ConfigError Reject(const std::string& yaml, const std::vector<std::string>& overrides = {}) {
  Config config;
  ConfigError error;
  EXPECT_FALSE(Load(yaml, &config, &error, overrides)) << yaml;
  return error;
}

TEST(ConfigIo, EmptyTextGivesDefaults) {
  for (const std::string text : {"", "\n", "# only a comment\n", "vehicle:\n"}) {
    Config config;
    config.vehicle.mass = 123.0;  // must be replaced by the default, not kept
    config.gait.type = "cat_trot_instant";
    ConfigError error;
    ASSERT_TRUE(Load(text, &config, &error)) << error.ToString();
    EXPECT_EQ(config.vehicle.mass, 0.429);
    EXPECT_EQ(config.vehicle.thrust_coefficient, 8.048e-6);
    EXPECT_EQ(config.vehicle.inertia, Eigen::Vector3d(2.24e-3, 2.99e-3, 4.80e-3));
    EXPECT_EQ(config.gait.type, "fixed");
    EXPECT_FALSE(config.gait.angles.has_value());
    EXPECT_EQ(config.controller.attitude.k1, Eigen::Vector3d(60, 60, 60));
    EXPECT_EQ(config.sim.duration, 100.0);
    EXPECT_TRUE(config.output.plot);
  }
}

TEST(ConfigIo, NoPathGivesDefaultsWithOverrides) {
  Config config;
  ConfigError error;
  ASSERT_TRUE(LoadConfig("", {"sim.duration=70"}, &config, &error)) << error.ToString();
  EXPECT_EQ(config.sim.duration, 70.0);
  EXPECT_EQ(config.vehicle.mass, 0.429);
}

TEST(ConfigIo, FullFileSetsValues) {
  const std::string text = R"(vehicle:
  mass: 0.5
  arm_length: 0.2
  gravity: 9.81
  thrust_coefficient: 1.5e-5
  drag_coefficient: 3e-7
  inertia: [1e-3, 2e-3, 3e-3]
gait:
  type: cat_trot_continuous
  rho: 0.5
  angles: [0.1, -0.2, 0.3, -0.4]
  amplitude: 0.6
  period: 4
controller:
  decoupler: conventional
  yaw_reference: 0.25
  attitude:
    k1: [1, 2, 3]
    k2:
      - 4
      - 5
      - 6
    k3: [7, 8, 9]
  altitude: {k1: 11, k2: 12, k3: 13}
  position:
    k1: [14, 15]
    k2: [16, 17]
reference:
  type: circle
  acceleration_feedforward: true
  setpoint: {position: [1, 2, 3]}
  line: {start: [4, 5, 6], velocity: [7, 8, 9]}
  circle: {center: [1, 1, 1], radius: 3, angular_rate: 0.2}
initial:
  position: [1, 2, 3]
  velocity: [0.1, 0.2, 0.3]
  attitude: [0.01, 0.02, 0.03]
  body_rates: [0.4, 0.5, 0.6]
  rotor_speed: [-100, 200, -300, 400]
sim:
  duration: 20
  settle_time: 10
  integrator: dopri5
  step: 0.001
  rtol: 1e-8
  atol: 1e-10
  max_step: 0.02
  max_attitude: 1.0
  max_position_error: 50
  min_decoupling_margin: 0.01
output:
  trajectory: false
  interval: 0
  plot: false
)";
  Config c;
  ConfigError error;
  ASSERT_TRUE(Load(text, &c, &error)) << error.ToString();
  EXPECT_EQ(c.vehicle.mass, 0.5);
  EXPECT_EQ(c.vehicle.arm_length, 0.2);
  EXPECT_EQ(c.vehicle.gravity, 9.81);
  EXPECT_EQ(c.vehicle.thrust_coefficient, 1.5e-5);
  EXPECT_EQ(c.vehicle.drag_coefficient, 3e-7);
  EXPECT_EQ(c.vehicle.inertia, Eigen::Vector3d(1e-3, 2e-3, 3e-3));
  EXPECT_EQ(c.gait.type, "cat_trot_continuous");
  EXPECT_EQ(c.gait.rho, 0.5);
  ASSERT_TRUE(c.gait.angles.has_value());
  EXPECT_EQ(*c.gait.angles, Eigen::Vector4d(0.1, -0.2, 0.3, -0.4));
  EXPECT_EQ(c.gait.amplitude, 0.6);
  EXPECT_EQ(c.gait.period, 4.0);  // an integer where a double is expected
  EXPECT_EQ(c.controller.decoupler, "conventional");
  EXPECT_EQ(c.controller.yaw_reference, 0.25);
  EXPECT_EQ(c.controller.attitude.k1, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(c.controller.attitude.k2, Eigen::Vector3d(4, 5, 6));  // block sequence
  EXPECT_EQ(c.controller.attitude.k3, Eigen::Vector3d(7, 8, 9));
  EXPECT_EQ(c.controller.altitude.k1, 11.0);
  EXPECT_EQ(c.controller.altitude.k2, 12.0);
  EXPECT_EQ(c.controller.altitude.k3, 13.0);
  EXPECT_EQ(c.controller.position.k1, Eigen::Vector2d(14, 15));
  EXPECT_EQ(c.controller.position.k2, Eigen::Vector2d(16, 17));
  EXPECT_EQ(c.reference.type, "circle");
  EXPECT_TRUE(c.reference.acceleration_feedforward);
  EXPECT_EQ(c.reference.setpoint.position, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(c.reference.line.start, Eigen::Vector3d(4, 5, 6));
  EXPECT_EQ(c.reference.line.velocity, Eigen::Vector3d(7, 8, 9));
  EXPECT_EQ(c.reference.circle.center, Eigen::Vector3d(1, 1, 1));
  EXPECT_EQ(c.reference.circle.radius, 3.0);
  EXPECT_EQ(c.reference.circle.angular_rate, 0.2);
  EXPECT_EQ(c.initial.position, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(c.initial.velocity, Eigen::Vector3d(0.1, 0.2, 0.3));
  EXPECT_EQ(c.initial.attitude, Eigen::Vector3d(0.01, 0.02, 0.03));
  EXPECT_EQ(c.initial.body_rates, Eigen::Vector3d(0.4, 0.5, 0.6));
  EXPECT_EQ(c.initial.rotor_speed, Eigen::Vector4d(-100, 200, -300, 400));
  EXPECT_EQ(c.sim.duration, 20.0);
  EXPECT_EQ(c.sim.settle_time, 10.0);
  EXPECT_EQ(c.sim.integrator, "dopri5");
  EXPECT_EQ(c.sim.step, 0.001);
  EXPECT_EQ(c.sim.rtol, 1e-8);
  EXPECT_EQ(c.sim.atol, 1e-10);
  EXPECT_EQ(c.sim.max_step, 0.02);
  EXPECT_EQ(c.sim.max_attitude, 1.0);
  EXPECT_EQ(c.sim.max_position_error, 50.0);
  EXPECT_EQ(c.sim.min_decoupling_margin, 0.01);
  EXPECT_FALSE(c.output.trajectory);
  EXPECT_EQ(c.output.interval, 0.0);
  EXPECT_FALSE(c.output.plot);
}

TEST(ConfigIo, PartialFileKeepsOtherDefaults) {
  Config c;
  ConfigError error;
  ASSERT_TRUE(Load("vehicle:\n  mass: 1\n", &c, &error)) << error.ToString();
  EXPECT_EQ(c.vehicle.mass, 1.0);
  EXPECT_EQ(c.vehicle.arm_length, 0.1785);
  EXPECT_EQ(c.gait.rho, 0.65);
}

TEST(ConfigIo, LoadsFromFileOnDisk) {
  TempDir dir;
  const std::string path = dir.Write("c.yaml", "gait:\n  type: cat_trot_instant\n");
  Config c;
  ConfigError error;
  ASSERT_TRUE(LoadConfig(path, {}, &c, &error)) << error.ToString();
  EXPECT_EQ(c.gait.type, "cat_trot_instant");
}

TEST(ConfigIo, UnknownTopLevelKey) {
  const ConfigError e = Reject("vehicle:\n  mass: 1\nvehical:\n  mass: 2\n");
  EXPECT_EQ(e.file, kFile);
  EXPECT_EQ(e.line, 3);
  EXPECT_EQ(e.key, "vehical");
  EXPECT_EQ(e.message, "unknown key 'vehical'; did you mean 'vehicle'?");
}

TEST(ConfigIo, UnknownNestedKeyWithSuggestion) {
  const ConfigError e = Reject("# tilt-rotor\nvehicle:\n  mas: 0.5\n");
  EXPECT_EQ(e.file, kFile);
  EXPECT_EQ(e.line, 3);
  EXPECT_EQ(e.key, "vehicle.mas");
  EXPECT_EQ(e.message, "unknown key 'vehicle.mas'; did you mean 'vehicle.mass'?");
  EXPECT_EQ(e.ToString(),
            "cfg.yaml:3: key 'vehicle.mas': unknown key 'vehicle.mas'; did you mean "
            "'vehicle.mass'?");
}

TEST(ConfigIo, UnknownDeeplyNestedKey) {
  const ConfigError e = Reject("controller:\n  attitude:\n    k1: [1, 2, 3]\n    k4: [1, 2, 3]\n");
  EXPECT_EQ(e.line, 4);
  EXPECT_EQ(e.key, "controller.attitude.k4");
  EXPECT_THAT(e.message, HasSubstr("did you mean 'controller.attitude.k1'?"));
}

TEST(ConfigIo, UnknownKeyFarFromAnyListsValidKeys) {
  const ConfigError e = Reject("vehicle:\n  wingspan: 2\n");
  EXPECT_EQ(e.line, 2);
  EXPECT_EQ(e.key, "vehicle.wingspan");
  EXPECT_THAT(e.message, Not(HasSubstr("did you mean")));
  EXPECT_THAT(e.message, HasSubstr("mass, arm_length, gravity"));
}

TEST(ConfigIo, DuplicateKeyRejected) {
  const ConfigError e = Reject("vehicle:\n  mass: 1\n  mass: 2\n");
  EXPECT_EQ(e.line, 3);
  EXPECT_EQ(e.key, "vehicle.mass");
  EXPECT_THAT(e.message, HasSubstr("duplicate"));
}

TEST(ConfigIo, WrongTypes) {
  struct Case {
    std::string yaml;
    int line;
    std::string key;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"vehicle:\n  mass: heavy\n", 2, "vehicle.mass", "expected a number"},
      {"vehicle:\n  mass: [1]\n", 2, "vehicle.mass", "expected a number"},
      {"vehicle:\n  mass: {a: 1}\n", 2, "vehicle.mass", "expected a number"},
      {"vehicle:\n  mass:\n", 2, "vehicle.mass", "expected a number"},
      {"vehicle:\n  mass: \"0.5\"\n", 2, "vehicle.mass", "expected a number"},
      {"vehicle:\n  mass: 0x10\n", 2, "vehicle.mass", "expected a number"},
      {"vehicle:\n  mass: 1e999\n", 2, "vehicle.mass", "expected a number"},
      {"output:\n  plot: yes\n", 2, "output.plot", "expected true or false"},
      {"output:\n  plot: 1\n", 2, "output.plot", "expected true or false"},
      {"gait:\n  type: [fixed]\n", 2, "gait.type", "expected a string"},
      {"vehicle: 3\n", 1, "vehicle", "expected a mapping"},
      {"sim:\n  - duration\n", 1, "sim", "expected a mapping"},
      {"vehicle:\n  inertia: 1\n", 2, "vehicle.inertia", "expected a list of 3 numbers"},
      {"vehicle:\n  inertia: {x: 1}\n", 2, "vehicle.inertia", "expected a list of 3 numbers"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.yaml);
    const ConfigError e = Reject(c.yaml);
    EXPECT_EQ(e.file, kFile);
    EXPECT_EQ(e.line, c.line);
    EXPECT_EQ(e.key, c.key);
    EXPECT_THAT(e.message, HasSubstr(c.expected));
  }
}

TEST(ConfigIo, RootMustBeAMapping) {
  const ConfigError e = Reject("- 1\n- 2\n");
  EXPECT_EQ(e.file, kFile);
  EXPECT_EQ(e.line, 1);
  EXPECT_THAT(e.message, HasSubstr("expected a mapping"));
}

TEST(ConfigIo, WrongVectorLength) {
  ConfigError e = Reject("vehicle:\n  mass: 1\n  inertia: [1, 2]\n");
  EXPECT_EQ(e.line, 3);
  EXPECT_EQ(e.key, "vehicle.inertia");
  EXPECT_THAT(e.message, HasSubstr("expected a list of 3 numbers, got 2"));

  e = Reject("gait:\n  angles: [0.1, 0.2, 0.3]\n");
  EXPECT_EQ(e.key, "gait.angles");
  EXPECT_THAT(e.message, HasSubstr("a list of 4 numbers, got 3"));
}

TEST(ConfigIo, NonNumericVectorElementNamesItsLine) {
  const ConfigError e =
      Reject("controller:\n  attitude:\n    k2:\n      - 1\n      - x\n      - 3\n");
  EXPECT_EQ(e.line, 5);
  EXPECT_EQ(e.key, "controller.attitude.k2");
  EXPECT_THAT(e.message, HasSubstr("element [1]"));
}

TEST(ConfigIo, BadChoiceSuggestsClosest) {
  const ConfigError e = Reject("gait:\n  type: cat_trot_continous\n");
  EXPECT_EQ(e.line, 2);
  EXPECT_EQ(e.key, "gait.type");
  EXPECT_THAT(e.message, HasSubstr("expected one of fixed, cat_trot_instant, cat_trot_continuous"));
  EXPECT_THAT(e.message, HasSubstr("did you mean 'cat_trot_continuous'?"));
}

TEST(ConfigIo, NonFiniteParsesButValidateRejects) {
  // .inf is a valid YAML float, so the strict load accepts it; Validate() must catch it.
  ConfigError e = Reject("vehicle:\n  arm_length: .inf\n");
  EXPECT_EQ(e.file, kFile);
  EXPECT_EQ(e.line, 2);
  EXPECT_EQ(e.key, "vehicle.arm_length");
  EXPECT_THAT(e.message, HasSubstr("finite"));

  e = Reject("controller:\n  attitude:\n    k3: [1, .nan, 1]\n");
  EXPECT_EQ(e.line, 3);
  EXPECT_EQ(e.key, "controller.attitude.k3");
}

TEST(ConfigIo, MissingFile) {
  TempDir dir;
  const std::string path = (dir.path() / "absent.yaml").string();
  Config c;
  ConfigError e;
  EXPECT_FALSE(LoadConfig(path, {}, &c, &e));
  EXPECT_EQ(e.file, path);
  EXPECT_EQ(e.line, 0);
  EXPECT_EQ(e.key, "");
  EXPECT_THAT(e.message, HasSubstr("No such file"));
  EXPECT_THAT(e.ToString(), StartsWith(path + ": "));
}

TEST(ConfigIo, DirectoryIsNotAConfig) {
  TempDir dir;
  Config c;
  ConfigError e;
  EXPECT_FALSE(LoadConfig(dir.path().string(), {}, &c, &e));
  EXPECT_EQ(e.file, dir.path().string());
  EXPECT_EQ(e.line, 0);
}

TEST(ConfigIo, YamlSyntaxErrorHasLine) {
  ConfigError e = Reject("vehicle:\n  mass: 1\n  arm_length: : 2\n");
  EXPECT_EQ(e.file, kFile);
  EXPECT_EQ(e.line, 3);
  EXPECT_THAT(e.message, HasSubstr("syntax"));

  // The same through a file on disk names the path.
  TempDir dir;
  const std::string path = dir.Write("bad.yaml", "sim:\n  duration: 1\n  step: [1, 2]]\n");
  Config c;
  EXPECT_FALSE(LoadConfig(path, {}, &c, &e));
  EXPECT_EQ(e.file, path);
  EXPECT_EQ(e.line, 3);
}

// A ',' outside a flow collection: yaml-cpp 0.7's LoadAll never returned on it (found by
// fuzz_config: tests/fuzz/config/stray_comma.yaml). A syntax error on its line instead, also
// after a first document.
TEST(ConfigIo, StrayCommaIsASyntaxErrorNotAHang) {
  ConfigError e = Reject(",");
  EXPECT_EQ(e.line, 1);
  EXPECT_EQ(e.message, "YAML syntax error: unexpected ','");
  e = Reject("vehicle: {mass: 1}\n---\n,\n");
  EXPECT_EQ(e.line, 3);
  EXPECT_THAT(e.message, HasSubstr("unexpected ','"));
}

TEST(ConfigIo, SecondDocumentIsRejectedAtItsLine) {
  const ConfigError e = Reject("vehicle: {mass: 1}\n---\nsim: {duration: 2}\n");
  EXPECT_EQ(e.line, 2);  // the second document's "---"
  EXPECT_EQ(e.message, "expected one YAML document, found 2");
}

TEST(ConfigIo, ErrorInFileOnDiskNamesPath) {
  TempDir dir;
  const std::string path = dir.Write("c.yaml", "sim:\n  duration: 10\n  stpe: 0.1\n");
  Config c;
  ConfigError e;
  EXPECT_FALSE(LoadConfig(path, {}, &c, &e));
  EXPECT_EQ(e.ToString(), path +
                              ":3: key 'sim.stpe': unknown key 'sim.stpe'; did you mean "
                              "'sim.step'?");
}

TEST(ConfigIo, OverrideScalar) {
  Config c;
  ConfigError error;
  ASSERT_TRUE(Load("vehicle:\n  mass: 1\n", &c, &error, {"vehicle.mass=0.5"})) << error.ToString();
  EXPECT_EQ(c.vehicle.mass, 0.5);
}

TEST(ConfigIo, OverridesApplyInOrder) {
  Config c;
  ConfigError error;
  ASSERT_TRUE(Load("", &c, &error, {"vehicle.mass=0.5", "vehicle.mass=0.7", " sim.step = 0.01"}))
      << error.ToString();
  EXPECT_EQ(c.vehicle.mass, 0.7);
  EXPECT_EQ(c.sim.step, 0.01);
}

TEST(ConfigIo, OverrideVector) {
  Config c;
  ConfigError error;
  ASSERT_TRUE(Load("", &c, &error, {"controller.attitude.k1=[1,2,3]"})) << error.ToString();
  EXPECT_EQ(c.controller.attitude.k1, Eigen::Vector3d(1, 2, 3));
}

TEST(ConfigIo, OverrideIndexedElementStartsFromDefault) {
  Config c;
  ConfigError error;
  ASSERT_TRUE(Load("", &c, &error, {"controller.attitude.k1[1]=7"})) << error.ToString();
  EXPECT_EQ(c.controller.attitude.k1, Eigen::Vector3d(60, 7, 60));
}

TEST(ConfigIo, OverrideIndexedElementOfFileValue) {
  Config c;
  ConfigError error;
  ASSERT_TRUE(Load("controller:\n  attitude:\n    k1: [1, 2, 3]\n", &c, &error,
                   {"controller.attitude.k1[2]=9", "controller.attitude.k1[0]=-1"}))
      << error.ToString();
  EXPECT_EQ(c.controller.attitude.k1, Eigen::Vector3d(-1, 2, 9));
}

TEST(ConfigIo, OverrideChoiceAndOptional) {
  Config c;
  ConfigError error;
  ASSERT_TRUE(Load("gait:\n  angles: [0.1, 0.2, 0.3, 0.4]\n", &c, &error,
                   {"gait.type=cat_trot_continuous", "gait.angles=null"}))
      << error.ToString();
  EXPECT_EQ(c.gait.type, "cat_trot_continuous");
  EXPECT_FALSE(c.gait.angles.has_value());

  ASSERT_TRUE(Load("", &c, &error, {"gait.angles=[0.1, -0.1, 0.2, -0.2]"})) << error.ToString();
  ASSERT_TRUE(c.gait.angles.has_value());
  EXPECT_EQ(*c.gait.angles, Eigen::Vector4d(0.1, -0.1, 0.2, -0.2));
}

TEST(ConfigIo, OverrideOfWholeSection) {
  Config c;
  ConfigError error;
  ASSERT_TRUE(Load("vehicle:\n  mass: 1\n", &c, &error, {"vehicle={arm_length: 0.3}"}))
      << error.ToString();
  EXPECT_EQ(c.vehicle.arm_length, 0.3);
  EXPECT_EQ(c.vehicle.mass, 0.429);  // the section was replaced, so mass is the default
}

TEST(ConfigIo, OverrideUnknownKeySuggests) {
  ConfigError e = Reject("vehicle:\n  mass: 1\n", {"vehicle.mas=1"});
  EXPECT_EQ(e.file, "--set");
  EXPECT_EQ(e.line, 0);
  EXPECT_EQ(e.key, "vehicle.mas");
  EXPECT_THAT(e.message, HasSubstr("did you mean 'vehicle.mass'?"));
  EXPECT_THAT(e.ToString(), StartsWith("--set: key 'vehicle.mas': "));

  // A new top-level section made by an override is still the override's fault.
  e = Reject("", {"vehicl.mass=1"});
  EXPECT_EQ(e.file, "--set");
  EXPECT_EQ(e.key, "vehicl");
  EXPECT_THAT(e.message, HasSubstr("did you mean 'vehicle'?"));

  e = Reject("", {"controller.attitude.k4[0]=1"});
  EXPECT_EQ(e.file, "--set");
  EXPECT_THAT(e.message, HasSubstr("did you mean 'controller.attitude.k1'?"));
}

TEST(ConfigIo, OverrideWrongType) {
  ConfigError e = Reject("", {"vehicle.mass=abc"});
  EXPECT_EQ(e.file, "--set");
  EXPECT_EQ(e.key, "vehicle.mass");
  EXPECT_THAT(e.message, HasSubstr("expected a number"));

  e = Reject("", {"gait.type=trot"});
  EXPECT_EQ(e.file, "--set");
  EXPECT_EQ(e.key, "gait.type");
  EXPECT_THAT(e.message, HasSubstr("expected one of"));

  e = Reject("", {"controller.attitude.k1=[1,2]"});
  EXPECT_THAT(e.message, HasSubstr("expected a list of 3 numbers, got 2"));
}

TEST(ConfigIo, OverrideMalformed) {
  for (const std::string bad : {"vehicle.mass", "=3", "  =3", "vehicle..mass=1", "vehicle.mass.=1",
                                "k1[x]=1", "a[0].b=1", "vehicle.mass=[1,"}) {
    SCOPED_TRACE(bad);
    const ConfigError e = Reject("", {bad});
    EXPECT_EQ(e.file, "--set");
    EXPECT_EQ(e.line, 0);
    EXPECT_FALSE(e.message.empty());
  }
  EXPECT_THAT(Reject("", {"vehicle.mass"}).message, HasSubstr("KEY=VALUE"));
}

TEST(ConfigIo, OverrideIndexOutOfRange) {
  ConfigError e = Reject("", {"controller.attitude.k1[3]=1"});
  EXPECT_EQ(e.file, "--set");
  EXPECT_EQ(e.key, "controller.attitude.k1[3]");
  EXPECT_THAT(e.message, HasSubstr("out of range"));

  // Not a list: a scalar, and the unset optional.
  e = Reject("", {"vehicle.mass[0]=1"});
  EXPECT_EQ(e.file, "--set");
  EXPECT_THAT(e.message, HasSubstr("not a list"));
  e = Reject("", {"gait.angles[0]=0.1"});
  EXPECT_THAT(e.message, HasSubstr("not a list"));
}

TEST(ConfigIo, ValidateErrorNamesFileLine) {
  const ConfigError e = Reject("# a comment\nvehicle:\n  mass: -1\n");
  EXPECT_EQ(e.file, kFile);
  EXPECT_EQ(e.line, 3);
  EXPECT_EQ(e.key, "vehicle.mass");
  EXPECT_THAT(e.message, HasSubstr("positive"));
}

// A gain past kMaxGainMagnitude (1e12) is refused at its key and line: at 1e308 the
// Routh-Hurwitz products overflowed and `check` printed poles 0, 0, -1e308 with (38) passing.
// Negative gains and gains up to the bound still load (the paper prints unstable ones).
TEST(ConfigIo, GainsPastTheirBoundAreRejectedAtTheirLine) {
  const ConfigError e = Reject("controller:\n  altitude:\n    k1: 10\n    k2: 1.0e13\n");
  EXPECT_EQ(e.line, 4);
  EXPECT_EQ(e.key, "controller.altitude.k2");
  EXPECT_THAT(e.message, HasSubstr("at most 1e+12"));
  EXPECT_EQ(Reject("", {"controller.attitude.k1[1]=-2e12"}).key, "controller.attitude.k1");
  EXPECT_EQ(Reject("", {"controller.position.k2=[1,1e300]"}).key, "controller.position.k2");
  Config c;
  ConfigError error;
  EXPECT_TRUE(Load("controller:\n  attitude:\n    k3: [1e12, -1e12, 5]\n", &c, &error))
      << error.ToString();
}

TEST(ConfigIo, ValidateErrorFromOverrideNamesSet) {
  ConfigError e = Reject("vehicle:\n  mass: 1\n", {"vehicle.mass=-2"});
  EXPECT_EQ(e.file, "--set");
  EXPECT_EQ(e.line, 0);
  EXPECT_EQ(e.key, "vehicle.mass");

  e = Reject("", {"vehicle.inertia[2]=0"});
  EXPECT_EQ(e.file, "--set");
  EXPECT_EQ(e.key, "vehicle.inertia");
}

TEST(ConfigIo, ValidateErrorOnDefaultValueNamesDefaults) {
  // settle_time keeps its default 50 but now exceeds the duration set in the file.
  const ConfigError e = Reject("sim:\n  duration: 10\n");
  EXPECT_EQ(e.file, "<defaults>");
  EXPECT_EQ(e.line, 0);
  EXPECT_EQ(e.key, "sim.settle_time");
}

TEST(ConfigIo, NonFiniteGainNamesItsOwnKeyAndLine) {
  // Validate() checks every number for finiteness by its own key (not per section).
  const ConfigError e = Reject("controller:\n  altitude:\n    k1: 1\n    k2: .inf\n");
  EXPECT_EQ(e.key, "controller.altitude.k2");
  EXPECT_EQ(e.file, kFile);
  EXPECT_EQ(e.line, 4);
}

TEST(ConfigIo, ConfigUnchangedOnError) {
  Config original;
  original.vehicle.mass = 1.234;
  original.gait.type = "cat_trot_instant";
  original.gait.angles = Eigen::Vector4d(0.1, 0.2, 0.3, 0.4);
  const std::vector<std::pair<std::string, std::vector<std::string>>> failures = {
      {"vehicle:\n  mass: 0.5\n  mas: 1\n", {}},              // unknown key after a valid one
      {"vehicle:\n  mass: 0.5\nsim:\n  duration: -1\n", {}},  // Validate()
      {"vehicle:\n  mass: 0.5\n", {"gait.type=nope"}},        // override
      {"vehicle:\n  mass: [0.5\n", {}},                       // syntax
  };
  for (const auto& [yaml, overrides] : failures) {
    SCOPED_TRACE(yaml);
    Config c = original;
    ConfigError error;
    EXPECT_FALSE(Load(yaml, &c, &error, overrides));
    EXPECT_EQ(c.vehicle.mass, 1.234);
    EXPECT_EQ(c.gait.type, "cat_trot_instant");
    ASSERT_TRUE(c.gait.angles.has_value());
    EXPECT_EQ(*c.gait.angles, Eigen::Vector4d(0.1, 0.2, 0.3, 0.4));
  }
}

TEST(ConfigIo, RoundTripIsExact) {
  Config c;
  c.vehicle.mass = 0.1 + 0.2;  // 0.30000000000000004
  c.vehicle.thrust_coefficient = 8.048e-6;
  c.vehicle.drag_coefficient = 1.0 / 3.0;
  c.vehicle.inertia = Eigen::Vector3d(1.0 / 7.0, 2.99e-3, 5e-324);
  c.gait.type = "cat_trot_continuous";
  c.gait.angles = Eigen::Vector4d(-0.65, -0.1 - 0.2, 1e-17, 0.5);
  c.gait.period = std::nextafter(2.0, 3.0);
  c.controller.decoupler = "conventional";
  c.controller.position.k2 = Eigen::Vector2d(-0.0, 123456789.123456789);
  c.reference.acceleration_feedforward = true;
  c.sim.integrator = "dopri5";
  c.sim.rtol = 1e-300;
  c.output.plot = false;

  const std::string text = ConfigToYaml(c);
  Config back;
  ConfigError error;
  ASSERT_TRUE(LoadConfigFromString(text, "saved", {}, &back, &error)) << error.ToString() << "\n"
                                                                      << text;
  EXPECT_EQ(ConfigToYaml(back), text);
  // And the values themselves, bit for bit (EXPECT_EQ on doubles is exact).
  EXPECT_EQ(back.vehicle.mass, 0.1 + 0.2);
  EXPECT_EQ(back.vehicle.thrust_coefficient, 8.048e-6);
  EXPECT_EQ(back.vehicle.drag_coefficient, 1.0 / 3.0);
  EXPECT_EQ(back.vehicle.inertia, c.vehicle.inertia);
  ASSERT_TRUE(back.gait.angles.has_value());
  EXPECT_EQ(*back.gait.angles, *c.gait.angles);
  EXPECT_EQ(back.gait.period, std::nextafter(2.0, 3.0));
  EXPECT_EQ(back.gait.type, "cat_trot_continuous");
  EXPECT_EQ(back.controller.decoupler, "conventional");
  EXPECT_EQ(back.controller.position.k2, c.controller.position.k2);
  EXPECT_TRUE(std::signbit(back.controller.position.k2[0]));
  EXPECT_TRUE(back.reference.acceleration_feedforward);
  EXPECT_EQ(back.sim.integrator, "dopri5");
  EXPECT_EQ(back.sim.rtol, 1e-300);
  EXPECT_FALSE(back.output.plot);
}

TEST(ConfigIo, WrittenYamlShape) {
  const std::string text = ConfigToYaml(Config{});
  // Block mappings, vectors in flow style, the unset optional as null.
  EXPECT_THAT(text, HasSubstr("vehicle:\n  mass: 0.429\n"));
  EXPECT_THAT(text, HasSubstr("  thrust_coefficient: 8.048e-06\n"));
  EXPECT_THAT(text, HasSubstr("  inertia: [0.00224, 0.00299, 0.0048]\n"));
  EXPECT_THAT(text, HasSubstr("  angles: null\n"));
  EXPECT_THAT(text, HasSubstr("controller:\n  decoupler: modified\n"));
  EXPECT_THAT(text, HasSubstr("  attitude:\n    k1: [60, 60, 60]\n"));
  // Every key is written.
  for (const std::string& key : ConfigKeys()) {
    const std::string leaf = key.substr(key.rfind('.') + 1);
    EXPECT_THAT(text, HasSubstr(" " + leaf + ": ")) << key;
  }
}

TEST(ConfigIo, ConfigKeysListsLeavesOnly) {
  const std::vector<std::string> keys = ConfigKeys();
  const auto has = [&](const std::string& k) {
    return std::find(keys.begin(), keys.end(), k) != keys.end();
  };
  EXPECT_TRUE(has("vehicle.mass"));
  EXPECT_TRUE(has("controller.attitude.k1"));
  EXPECT_TRUE(has("gait.angles"));
  EXPECT_TRUE(has("sim.duration"));
  EXPECT_TRUE(has("output.plot"));
  EXPECT_FALSE(has("vehicle"));
  EXPECT_FALSE(has("controller.attitude"));
  EXPECT_EQ(keys.front(), "vehicle.mass");  // Serialize order
  std::vector<std::string> sorted = keys;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end()) << "duplicate key";
  // 6 vehicle + 6 + 1 + 2 + 3 plant + 12 gait (type, rho, angles, waveform, pattern,
  // amplitude, period, switch_fraction, harmonics, bias, amplitudes, phases) + 2 + 3 + 3 + 2
  // controller + 2 + 1 + 2 + 3 reference + 5 initial + 12 sim + 4 output, counted from config.h.
  EXPECT_EQ(keys.size(), 69u);
}

TEST(ConfigIo, EveryKeyIsSettableBySet) {
  // Each listed key must be known to the strict loader.
  for (const std::string& key : ConfigKeys()) {
    SCOPED_TRACE(key);
    Config c;
    ConfigError error;
    // An unknown key would fail with "unknown key"; a known one with a wrong-type value
    // fails with "expected ...", which proves the key exists.
    EXPECT_FALSE(Load("", &c, &error, {key + "={not: a value}"}));
    EXPECT_THAT(error.message, HasSubstr("expected")) << error.ToString();
    EXPECT_THAT(error.message, Not(HasSubstr("unknown key")));
  }
}

// plant: an unset key is null (the vehicle's value); set keys, the servo and the rotor
// limits (with YAML's .inf) survive the writer exactly.
TEST(ConfigIo, PlantBlockRoundTrips) {
  Config c;
  ConfigError error;
  ASSERT_TRUE(
      Load("plant:\n  mass: 0.45\n  servo:\n    time_constant: 0.02\n"
           "    rate_limit: 3\n  rotor:\n    max_speed: 600\n",
           &c, &error))
      << error.ToString();
  EXPECT_EQ(c.plant.mass, std::optional<double>(0.45));
  EXPECT_FALSE(c.plant.arm_length.has_value());
  EXPECT_FALSE(c.plant.inertia.has_value());
  EXPECT_EQ(c.plant.rotor.max_acceleration, std::numeric_limits<double>::infinity());
  const std::string text = ConfigToYaml(c);
  EXPECT_THAT(text, HasSubstr("plant:\n  mass: 0.45\n  arm_length: null\n"));
  EXPECT_THAT(text, HasSubstr("    max_acceleration: .inf\n"));
  Config back;
  ASSERT_TRUE(Load(text, &back, &error)) << error.ToString();
  EXPECT_EQ(ConfigToYaml(back), text);
  EXPECT_EQ(back.plant.mass, c.plant.mass);
  EXPECT_FALSE(back.plant.arm_length.has_value());
  EXPECT_EQ(back.plant.Resolve(back.vehicle).arm_length, back.vehicle.arm_length);
  // An empty block is no block.
  Config empty;
  ASSERT_TRUE(Load("plant:\n", &empty, &error));
  EXPECT_TRUE(empty.plant.IsIdeal());
}

TEST(ConfigIo, PlantKeysBySet) {
  Config c;
  ConfigError error;
  ASSERT_TRUE(Load("", &c, &error, {"plant.mass=0.45"})) << error.ToString();
  EXPECT_EQ(c.plant.mass, std::optional<double>(0.45));
  EXPECT_EQ(c.vehicle.mass, 0.429);  // the controller's model is untouched
  // One element of an unset plant vector starts from the vehicle's (the file's, else the
  // default).
  ASSERT_TRUE(Load("vehicle:\n  inertia: [1, 2, 3]\n", &c, &error, {"plant.inertia[0]=5"}))
      << error.ToString();
  EXPECT_EQ(*c.plant.inertia, Eigen::Vector3d(5, 2, 3));
  ASSERT_TRUE(Load("", &c, &error, {"plant.inertia[2]=0.005"})) << error.ToString();
  EXPECT_EQ(*c.plant.inertia, Eigen::Vector3d(2.24e-3, 2.99e-3, 0.005));
}

TEST(ConfigIo, PlantValuesAreValidatedStrictly) {
  ConfigError e = Reject("plant:\n  servo:\n    time_constant: -0.1\n");
  EXPECT_EQ(e.file, kFile);
  EXPECT_EQ(e.line, 3);
  EXPECT_EQ(e.key, "plant.servo.time_constant");
  e = Reject("plant:\n  rotor:\n    min_speed: 100\n    max_speed: 50\n");
  EXPECT_EQ(e.key, "plant.rotor.max_speed");
  EXPECT_EQ(e.line, 4);
  e = Reject("plant:\n  mas: 0.5\n");
  EXPECT_EQ(e.key, "plant.mas");
  EXPECT_EQ(e.line, 2);
  EXPECT_THAT(e.message, HasSubstr("did you mean 'plant.mass'?"));
  e = Reject("plant:\n  mass: -0.5\n");
  EXPECT_EQ(e.key, "plant.mass");
  e = Reject("plant:\n  inertia: [1, 0, 1]\n");
  EXPECT_EQ(e.key, "plant.inertia");
  e = Reject("plant:\n  mass: \"heavy\"\n");
  EXPECT_THAT(e.message, HasSubstr("expected null or a number"));
  // A rate limit without a lag would chatter; a lag RK4 cannot resolve is unstable.
  e = Reject("", {"plant.servo.rate_limit=3"});
  EXPECT_EQ(e.key, "plant.servo.rate_limit");
  e = Reject("", {"sim.integrator=rk4", "plant.servo.time_constant=0.001"});
  EXPECT_EQ(e.key, "plant.servo.time_constant");
  EXPECT_THAT(e.message, HasSubstr("dopri5"));
  // The rotors must start inside their limits.
  e = Reject("", {"plant.rotor.min_speed=300"});
  EXPECT_EQ(e.key, "plant.rotor.min_speed");
  e = Reject("", {"plant.rotor.max_speed=299"});
  EXPECT_EQ(e.key, "plant.rotor.max_speed");
}

TEST(ConfigIo, ErrorToString) {
  EXPECT_EQ((ConfigError{"a.yaml", 3, "vehicle.mass", "bad"}).ToString(),
            "a.yaml:3: key 'vehicle.mass': bad");
  EXPECT_EQ((ConfigError{"a.yaml", 0, "vehicle.mass", "bad"}).ToString(),
            "a.yaml: key 'vehicle.mass': bad");
  EXPECT_EQ((ConfigError{"a.yaml", 3, "", "bad"}).ToString(), "a.yaml:3: bad");
  EXPECT_EQ((ConfigError{"--set", 0, "", "bad"}).ToString(), "--set: bad");
}

}  // namespace
}  // namespace tiltopt::io
