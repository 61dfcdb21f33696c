// The loaders against hostile input: non-finite numbers on any key, files that are not
// regular or too large, invalid UTF-8, YAML aliases under --set, duplicate keys next to a
// --set, huge echoed values and indices, and a problem's `base:` that is not a file. Every
// rejection names the file, the line and the key.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "support/test_util.h"
#include "tiltopt/io/config_io.h"
#include "tiltopt/io/problem_io.h"
#include "tiltopt/io/results.h"

namespace tiltopt::io {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using tiltopt::testing::TempDir;
using tiltopt::testing::WriteFile;

const SolverCatalog& Catalog() {
  static const SolverCatalog catalog = {{"nlopt", {"cobyla", "bobyqa"}}};
  return catalog;
}

constexpr char kProblem[] =
    "parameters:\n"                          // 1
    "  - path: controller.attitude.k1[0]\n"  // 2
    "    lower: 10\n"                        // 3
    "    upper: 200\n"                       // 4
    "objective:\n"                           // 5
    "  - {metric: ise}\n";                   // 6

ConfigError ConfigReject(const std::string& yaml, const std::vector<std::string>& overrides) {
  Config c;
  ConfigError e;
  EXPECT_FALSE(LoadConfigFromString(yaml, "cfg.yaml", overrides, &c, &e)) << yaml;
  return e;
}

ConfigError ProblemReject(const std::string& yaml, const std::vector<std::string>& overrides = {},
                          const std::string& dir = "") {
  OptimizationProblem p;
  ConfigError e;
  EXPECT_FALSE(LoadProblemFromString(yaml, "p.yaml", dir, overrides, Catalog(), &p, &e)) << yaml;
  return e;
}

TEST(Hardening, NonFiniteRejectedOnEveryNumericKey) {
  // Generic over the key list: every key whose default is a number or a list of numbers
  // rejects .nan, .inf and -.inf (in one entry of a list), naming that key; no key is
  // exempt, including ones added after this test.
  const YAML::Node defaults = YAML::Load(ConfigToYaml(Config{}));
  int numeric = 0;
  for (const std::string& key : ConfigKeys()) {
    YAML::Node node = defaults;
    for (size_t begin = 0, end; begin <= key.size(); begin = end + 1) {
      end = key.find('.', begin);
      if (end == std::string::npos) end = key.size();
      const YAML::Node& parent = node;  // const operator[]: no insertion
      const YAML::Node child = parent[key.substr(begin, end - begin)];
      node.reset(child);
    }
    const bool list = node.IsSequence() || key == "gait.angles";  // angles: null by default
    double unused = 0;
    const bool scalar = node.IsScalar() && YAML::convert<double>::decode(node, unused) &&
                        key != "sim.max_steps" &&
                        key != "output.max_rows";  // integers: .nan is a type error there
    if (!list && !scalar) continue;
    ++numeric;
    const size_t n = key == "gait.angles" ? 4 : node.size();
    // A limit whose default is +infinity ("no limit", e.g. plant.rotor.max_speed) takes
    // .inf by design; NaN and -infinity stay rejected there too.
    const bool unlimited_by_default = scalar && std::isinf(unused) && unused > 0;
    for (const char* bad : {".nan", ".inf", "-.inf"}) {
      if (unlimited_by_default && std::string(bad) == ".inf") continue;
      std::string value = bad;
      if (list) {
        value = "[";
        for (size_t i = 0; i + 1 < n; ++i) value += "0.1, ";
        value += std::string(bad) + "]";
      }
      SCOPED_TRACE(key + "=" + value);
      const ConfigError e = ConfigReject("", {key + "=" + value});
      EXPECT_EQ(e.key, key) << e.ToString();
      EXPECT_THAT(e.message, HasSubstr("finite")) << e.ToString();
    }
  }
  EXPECT_GE(numeric, 40);  // 40 numeric keys in config.h today; the walk must find them
}

TEST(Hardening, NonFiniteInAFileNamesItsLine) {
  const ConfigError e =
      ConfigReject("initial:\n  position: [0, 0, 0]\n  rotor_speed: [-300, .inf, -300, 300]\n", {});
  EXPECT_EQ(e.file, "cfg.yaml");
  EXPECT_EQ(e.line, 3);
  EXPECT_EQ(e.key, "initial.rotor_speed");
}

TEST(Hardening, MaxAttitudeAtOrBeyondHalfPiRejected) {
  const ConfigError e = ConfigReject("", {"sim.max_attitude=2"});
  EXPECT_EQ(e.file, "--set");
  EXPECT_EQ(e.key, "sim.max_attitude");
}

TEST(Hardening, StepCountIssueBlamesTheKeyThatWasSet) {
  // 100 s at 5 ms is fine; a duration of 1e7 s at the default step needs 2e9 steps. The
  // issue is about sim.step over sim.duration: blame the one that was set, with its line.
  ConfigError e = ConfigReject("sim:\n  duration: 1.0e7\n", {});
  EXPECT_EQ(e.line, 2);
  EXPECT_EQ(e.key, "sim.duration");
  EXPECT_THAT(e.message, HasSubstr("sim.max_steps"));
  e = ConfigReject("", {"sim.integrator=rk4", "sim.step=1e-19"});
  EXPECT_EQ(e.file, "--set");
  EXPECT_EQ(e.key, "sim.step");
}

TEST(Hardening, OnlyRegularFilesBelowTheSizeLimitAreRead) {
  TempDir tmp;
  Config c;
  ConfigError e;
  // A character device would be read until memory runs out.
  EXPECT_FALSE(LoadConfig("/dev/zero", {}, &c, &e));
  EXPECT_EQ(e.file, "/dev/zero");
  EXPECT_THAT(e.message, HasSubstr("character device"));
  EXPECT_FALSE(LoadConfig(tmp.path(), {}, &c, &e));
  EXPECT_THAT(e.message, HasSubstr("directory"));
  // 1 MiB + 1 byte of comments: valid YAML, refused for its size; 1 MiB exactly is read.
  const std::string big = tmp.Path("big.yaml");
  std::string text(1 << 20, '#');
  text[(1 << 20) - 1] = '\n';
  ASSERT_TRUE(WriteFile(big, text));
  EXPECT_TRUE(LoadConfig(big, {}, &c, &e)) << e.ToString();
  ASSERT_TRUE(WriteFile(big, text + "#"));
  EXPECT_FALSE(LoadConfig(big, {}, &c, &e));
  EXPECT_THAT(e.message, HasSubstr("1048576 bytes"));
  OptimizationProblem p;
  EXPECT_FALSE(LoadProblem("/dev/zero", {}, Catalog(), &p, &e));
  EXPECT_THAT(e.message, HasSubstr("character device"));
}

TEST(Hardening, ProblemBaseThatIsNotAFileNamesTheProblemLineAndKey) {
  TempDir tmp;
  for (const std::string& base : {tmp.path(), std::string("/dev/zero")}) {
    SCOPED_TRACE(base);
    const ConfigError e = ProblemReject(std::string(kProblem) + "base: " + base + "\n");
    EXPECT_EQ(e.file, "p.yaml");
    EXPECT_EQ(e.line, 7);
    EXPECT_EQ(e.key, "base");
    EXPECT_THAT(e.message, HasSubstr("not a regular file"));
  }
}

// A problem whose `base:` names the problem file itself is told so at its `base:` line
// (the config loader said "unknown key 'base'" of the problem's own first line).
TEST(Hardening, ProblemBaseThatIsTheProblemFileItselfIsNamed) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("p.yaml"), std::string(kProblem) + "base: p.yaml\n"));
  OptimizationProblem p;
  ConfigError e;
  EXPECT_FALSE(LoadProblem(tmp.Path("p.yaml"), {}, Catalog(), &p, &e));
  EXPECT_EQ(e.line, 7);
  EXPECT_EQ(e.key, "base");
  EXPECT_THAT(e.message, HasSubstr("is this problem file"));
}

TEST(Hardening, InvalidUtf8IsRejectedWithItsLine) {
  // A parameter name in Latin-1: nothing downstream (JSON, CSV) may ever see it.
  const ConfigError e = ProblemReject(std::string(kProblem) + "  # ok\n" +
                                      "\n"
                                      "# caf\xe9\n");
  EXPECT_EQ(e.file, "p.yaml");
  EXPECT_EQ(e.line, 9);
  EXPECT_THAT(e.message, HasSubstr("UTF-8"));
  const ConfigError named = ProblemReject(
      "parameters:\n  - path: gait.period\n    name: \"p\xff\"\n    lower: 1\n    upper: 3\n"
      "objective:\n  - {metric: ise}\n");
  EXPECT_EQ(named.line, 3);
  EXPECT_THAT(ConfigReject("", {"gait.type=\xc3\x28"}).message, HasSubstr("UTF-8"));
  // Valid multi-byte UTF-8 passes (a comment in Greek).
  Config c;
  ConfigError ok;
  EXPECT_TRUE(
      LoadConfigFromString("# \xce\xb1\xce\xb2\nvehicle: {mass: 0.5}\n", "cfg.yaml", {}, &c, &ok))
      << ok.ToString();
}

TEST(Hardening, SetThroughAnAliasChangesOnlyTheNamedKey) {
  // `initial` aliases `reference.setpoint` (both have `position`); --set on one must not
  // write through the shared node into the other.
  const std::string yaml =
      "reference:\n"
      "  setpoint: &s {position: [0.5, 0.5, 0.5]}\n"
      "initial: *s\n";
  Config c;
  ConfigError e;
  ASSERT_TRUE(
      LoadConfigFromString(yaml, "cfg.yaml", {"reference.setpoint.position=[1,2,3]"}, &c, &e))
      << e.ToString();
  EXPECT_EQ(c.reference.setpoint.position, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(c.initial.position, Eigen::Vector3d(0.5, 0.5, 0.5));
  // The same through an indexed element.
  ASSERT_TRUE(LoadConfigFromString(yaml, "cfg.yaml", {"initial.position[2]=7"}, &c, &e))
      << e.ToString();
  EXPECT_EQ(c.initial.position, Eigen::Vector3d(0.5, 0.5, 7));
  EXPECT_EQ(c.reference.setpoint.position, Eigen::Vector3d(0.5, 0.5, 0.5));
}

TEST(Hardening, ProblemSetThroughAnAliasChangesOnlyTheNamedKey) {
  // Two scenarios share one `set` mapping by an alias; --set on the first leaves the second.
  const std::string yaml = std::string(kProblem) +
                           "scenarios:\n"                                         // 7
                           "  - name: a\n"                                        // 8
                           "    set: &common {gait.type: cat_trot_continuous}\n"  // 9
                           "  - name: b\n"                                        // 10
                           "    set: *common\n";                                  // 11
  OptimizationProblem p;
  ConfigError e;
  ASSERT_TRUE(LoadProblemFromString(yaml, "p.yaml", "", {"scenarios[0].set.gait.type=fixed"},
                                    Catalog(), &p, &e))
      << e.ToString();
  ASSERT_EQ(p.spec.scenarios.size(), 2u);
  EXPECT_EQ(p.spec.scenarios[0].config.gait.type, "fixed");
  EXPECT_EQ(p.spec.scenarios[1].config.gait.type, "cat_trot_continuous");

  // `solver: *c` aliasing the constraints mapping: the --set must not write
  // max_evaluations into `constraints` (an error there had no line), and the error about
  // the aliased mapping under `solver` names the line of its key.
  const ConfigError a = ProblemReject(std::string(kProblem) +
                                          "constraints: &c {routh: true}\n"  // 7
                                          "solver: *c\n",                    // 8
                                      {"solver.max_evaluations=2"});
  EXPECT_EQ(a.file, "p.yaml");
  EXPECT_EQ(a.line, 7);
  EXPECT_EQ(a.key, "solver.routh");
}

TEST(Hardening, DuplicateKeyIsTheFilesEvenWithASet) {
  const std::string yaml = "vehicle:\n  mass: 1\n  mass: 2\n";
  for (const std::vector<std::string>& overrides :
       {std::vector<std::string>{}, std::vector<std::string>{"vehicle.mass=3"}}) {
    const ConfigError e = ConfigReject(yaml, overrides);
    EXPECT_EQ(e.file, "cfg.yaml");
    EXPECT_EQ(e.line, 3);
    EXPECT_EQ(e.key, "vehicle.mass");
    EXPECT_THAT(e.message, HasSubstr("duplicate"));
  }
  const ConfigError p = ProblemReject(std::string(kProblem) + "gradient: ad\ngradient: ad\n",
                                      {"gradient=finite_difference"});
  EXPECT_EQ(p.file, "p.yaml");
  EXPECT_EQ(p.line, 8);
  EXPECT_EQ(p.key, "gradient");
}

TEST(Hardening, EchoedValuesAreShortened) {
  const std::string huge(100000, 'x');
  for (const ConfigError& e :
       {ConfigReject("", {"gait.type=" + huge}), ConfigReject("gait:\n  type: " + huge + "\n", {}),
        ConfigReject("", {huge}), ConfigReject("", {"gait.type=[" + huge})}) {
    EXPECT_LT(e.ToString().size(), 600u) << e.ToString().substr(0, 600);
    EXPECT_THAT(e.ToString(), HasSubstr("..."));
  }
}

TEST(Hardening, HugeIndexInAParameterPathHasAMessage) {
  std::string yaml = kProblem;
  yaml.replace(yaml.find("k1[0]"), 5, "k1[99999999999]");
  const ConfigError e = ProblemReject(yaml);
  EXPECT_EQ(e.line, 2);
  EXPECT_EQ(e.key, "parameters[0].path");
  EXPECT_THAT(e.message, Not(HasSubstr("stoi")));
  EXPECT_THAT(e.message, HasSubstr("index"));
  yaml = kProblem;
  yaml.replace(yaml.find("k1[0]"), 5, "k1[3]");
  EXPECT_THAT(ProblemReject(yaml).message, HasSubstr("has 3 entries"));
}

// A run's lock file goes as the run ends, and so do the directories made for it while they
// hold nothing; a directory with a file in it stays, and so do those above it.
TEST(OutputLock, TidyRemovesTheLockFileAndTheEmptyDirectoriesMadeForTheRun) {
  namespace fs = std::filesystem;
  TempDir tmp;
  const std::string a = tmp.Path("a"), ab = tmp.Path("a/b"), abc = tmp.Path("a/b/c");
  std::string error;
  ASSERT_EQ(PrepareOutputDir(abc, false, &error), OutputDirStatus::kReady) << error;
  OutputDirLock lock;
  ASSERT_EQ(lock.Acquire(abc, &error), OutputDirStatus::kReady) << error;
  ASSERT_TRUE(fs::exists(abc + "/" + kLockFile));
  lock.ReleaseAndTidy({abc, ab, a});
  EXPECT_FALSE(fs::exists(a));

  ASSERT_EQ(PrepareOutputDir(abc, false, &error), OutputDirStatus::kReady) << error;
  ASSERT_TRUE(WriteFile(ab + "/notes.txt", "mine"));
  ASSERT_EQ(lock.Acquire(abc, &error), OutputDirStatus::kReady) << error;
  lock.ReleaseAndTidy({abc, ab, a});
  EXPECT_FALSE(fs::exists(abc));
  EXPECT_TRUE(fs::exists(ab + "/notes.txt"));
  // The lock is free again: another holder gets it.
  OutputDirLock other;
  EXPECT_EQ(other.Acquire(ab, &error), OutputDirStatus::kReady) << error;
}

}  // namespace
}  // namespace tiltopt::io
