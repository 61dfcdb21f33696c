// End-to-end tests of robust optimization: a problem with sampled plants gives the same
// history whatever --jobs, and `optimize` verifies the initial and the best point on
// held-out plants, warning when the best one is less robust.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cctype>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "support/json_util.h"
#include "support/test_util.h"

namespace tiltopt {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using tiltopt::testing::CommandResult;
using tiltopt::testing::Describe;
using tiltopt::testing::ReadFile;
using tiltopt::testing::ReadJson;
using tiltopt::testing::TempDir;
using tiltopt::testing::Tiltopt;
using tiltopt::testing::WriteFile;
using Json = nlohmann::json;

// Whether `out` has `label`, one or more spaces, one or more digits and then `rest` (the
// console's "initial   7/10 ok"; written out, as GCC 12 warns inside <regex> in the ASan build).
bool HasOkCount(const std::string& out, const std::string& label, const std::string& rest) {
  for (size_t at = out.find(label); at != std::string::npos; at = out.find(label, at + 1)) {
    size_t i = at + label.size();
    const size_t spaces = i;
    while (i < out.size() && out[i] == ' ') ++i;
    const size_t digits = i;
    while (i < out.size() && std::isdigit(static_cast<unsigned char>(out[i]))) ++i;
    if (digits > spaces && i > digits && out.compare(i, rest.size(), rest) == 0) return true;
  }
  return false;
}

// A 4 s line flight, two tied attitude gains, four sampled plants, 12 evaluations.
constexpr char kSmallRobust[] = R"yaml(
config:
  gait: {type: cat_trot_continuous}
  reference: {type: line}
  sim: {duration: 4, settle_time: 1}
parameters:
  - {name: k2, paths: ["controller.attitude.k2[0]", "controller.attitude.k2[1]"], lower: 300, upper: 5000, log: true}
  - {name: k3, paths: ["controller.attitude.k3[0]", "controller.attitude.k3[1]"], lower: 2000, upper: 40000, log: true}
objective: [{metric: ise}]
uncertainty:
  samples: 4
  seed: 3
  aggregate: cvar:0.5
  distributions:
    vehicle.mass: normal_rel:0.05
    vehicle.inertia[0]: normal_rel:0.05
verify: {samples: 10, seed: 11}
solver: {backend: nlopt, algorithm: cobyla, max_evaluations: 12}
)yaml";

TEST(RobustOptimize, SameHistoryAndVerificationForAnyJobs) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("p.yaml"), kSmallRobust));
  const CommandResult one = Tiltopt("optimize p.yaml --jobs 1 --out one", tmp.path());
  const CommandResult two = Tiltopt("optimize p.yaml --jobs 3 --out two", tmp.path());
  ASSERT_EQ(one.exit_code, 0) << Describe(one);
  ASSERT_EQ(two.exit_code, 0) << Describe(two);
  EXPECT_EQ(ReadFile(tmp.Path("one/history.csv")), ReadFile(tmp.Path("two/history.csv")));
  const Json a = ReadJson(tmp.Path("one/summary.json"));
  const Json b = ReadJson(tmp.Path("two/summary.json"));
  EXPECT_EQ(a["verification"], b["verification"]);
  EXPECT_EQ(a["best_objective"], b["best_objective"]);
  EXPECT_EQ(a["uncertainty"]["samples"], 4);
  EXPECT_EQ(a["uncertainty"]["aggregate"], "cvar:0.5");
  const Json& v = a["verification"];
  EXPECT_EQ(v["samples"], 10);
  EXPECT_EQ(v["seed"], 11);
  for (const char* point : {"initial", "best"}) {
    ASSERT_TRUE(v[point].is_object()) << point;
    const double f = v[point]["ok_fraction"].get<double>();
    EXPECT_DOUBLE_EQ(f, v[point]["ok"].get<int>() / 10.0) << point;
    if (v[point]["ok"].get<int>() > 0) {
      EXPECT_LE(v[point]["ise"]["mean"].get<double>(), v[point]["ise"]["max"].get<double>());
      EXPECT_LE(v[point]["ise"]["p95"].get<double>(), v[point]["ise"]["max"].get<double>());
    }
  }
  EXPECT_THAT(one.out, HasSubstr("held-out     10 plants (seed 11)"));
  EXPECT_TRUE(HasOkCount(one.out, "initial", "/10 ok")) << one.out;
  EXPECT_TRUE(HasOkCount(one.out, "best", "/10 ok")) << one.out;
}

// The nominal problem's optimum without the damping bound sits on the run-health bounds of
// the nominal plant and loses a rotor on many plants 5 % away (the finding that motivated
// robust problems); the default gains fly them all. The command says so. (With the default
// problem's damping bound, poles.min_damping 0.2, this nominal optimum flies all 40.)
TEST(RobustOptimize, WarnsWhenTheBestPointIsLessRobustThanTheInitialOne) {
  TempDir tmp;
  const CommandResult r = Tiltopt(
      "optimize --set uncertainty.samples=0 --set constraints.poles=null --set "
      "solver.backend=nlopt --set "
      "solver.algorithm=cobyla --set solver.max_evaluations=80 --set solver.multistart=1 --set "
      "verify.samples=40 --out out",
      tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const Json s = ReadJson(tmp.Path("out/summary.json"));
  const Json& v = s["verification"];
  ASSERT_LT(v["best"]["ok"].get<int>(), v["initial"]["ok"].get<int>()) << v.dump(1);
  EXPECT_TRUE(v["warning"].is_string());
  EXPECT_THAT(r.out, HasSubstr("WARNING"));
  EXPECT_THAT(r.out, HasSubstr("less robust than the design it replaces"));
}

TEST(RobustOptimize, VerifyZeroSamplesTurnsItOff) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("p.yaml"), kSmallRobust));
  const CommandResult r =
      Tiltopt("optimize p.yaml --set verify.samples=0 --set solver.max_evaluations=3 --out out",
              tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_FALSE(ReadJson(tmp.Path("out/summary.json")).contains("verification"));
  EXPECT_THAT(r.out, HasSubstr("held-out     off"));
}

}  // namespace
}  // namespace tiltopt
