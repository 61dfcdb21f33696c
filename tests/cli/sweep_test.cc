// End-to-end tests of `tiltopt sweep`: each runs the real binary in a fresh temporary
// directory and checks exit code, messages and files. Runs are 2 s long (metrics over
// [1, 2] s) to keep the suite fast.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "support/test_util.h"

namespace tiltopt {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::StartsWith;
using tiltopt::testing::CommandResult;
using tiltopt::testing::Describe;
using tiltopt::testing::GnuplotInstalled;
using tiltopt::testing::Lines;
using tiltopt::testing::ReadFile;
using tiltopt::testing::TempDir;
using tiltopt::testing::Tiltopt;
using tiltopt::testing::WriteFile;

constexpr char kShort[] = "--set sim.duration=2 --set sim.settle_time=1";

CommandResult Sweep(const std::string& args, const std::string& cwd) {
  return Tiltopt(std::string("sweep ") + kShort + " " + args, cwd);
}

TEST(SweepCommand, WritesCsvConfigAndPlots) {
  TempDir tmp;
  const CommandResult r = Sweep(
      "--param gait.type=cat_trot_continuous,cat_trot_instant --param gait.period=1,2 "
      "--metric ise --metric final_error",
      tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_THAT(r.out, HasSubstr("4 points"));
  EXPECT_THAT(r.out, HasSubstr("4 ok, 0 diverged, 0 singular"));
  EXPECT_THAT(r.out, HasSubstr("results/sweep"));
  EXPECT_EQ(r.err, "");  // not a terminal: no progress line

  const std::vector<std::string> csv = Lines(ReadFile(tmp.Path("results/sweep/sweep.csv")));
  ASSERT_EQ(csv.size(), 5u);
  EXPECT_THAT(csv[0], StartsWith("gait.type,gait.period,status,t_end,final_error_x,"));
  EXPECT_THAT(csv[0], HasSubstr(",sup_error,soft_sup_error,ise,"));
  EXPECT_THAT(csv[1], StartsWith("cat_trot_continuous,1,ok,2,"));
  EXPECT_THAT(csv[4], StartsWith("cat_trot_instant,2,ok,2,"));

  // config.yaml is the base config (the swept keys as in the base), loadable as such.
  const std::string config = ReadFile(tmp.Path("results/sweep/config.yaml"));
  EXPECT_THAT(config, HasSubstr("# --param gait.period=1,2 (2 values)"));
  EXPECT_THAT(config, HasSubstr("duration: 2"));
  const CommandResult check = Tiltopt("check results/sweep/config.yaml", tmp.path());
  EXPECT_NE(check.exit_code, 2) << Describe(check);

  if (GnuplotInstalled()) {
    for (const char* png :
         {"ise.png", "final_error_x.png", "final_error_y.png", "final_error_z.png"}) {
      EXPECT_EQ(ReadFile(tmp.Path(std::string("results/sweep/") + png)).substr(1, 3), "PNG") << png;
    }
    EXPECT_FALSE(fs::exists(tmp.Path("results/sweep/sup_error.png")));  // not requested
  }
  for (const auto& e : fs::directory_iterator(tmp.Path("results/sweep"))) {
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
  }
}

TEST(SweepCommand, JobsDoNotChangeTheCsv) {
  TempDir tmp;
  const std::string params =
      "--param gait.type=cat_trot_continuous,cat_trot_instant --param gait.period=0.5:0.5:2 "
      "--param controller.decoupler=conventional,modified";
  const CommandResult one = Sweep(params + " --jobs 1 --out one", tmp.path());
  const CommandResult two = Sweep(params + " --jobs 2 --out two", tmp.path());
  ASSERT_EQ(one.exit_code, 0) << Describe(one);
  ASSERT_EQ(two.exit_code, 0) << Describe(two);
  const std::string a = ReadFile(tmp.Path("one/sweep.csv"));
  EXPECT_EQ(Lines(a).size(), 17u);
  EXPECT_EQ(a, ReadFile(tmp.Path("two/sweep.csv")));
}

TEST(SweepCommand, FailedPointIsARow) {
  TempDir tmp;
  const CommandResult r = Sweep(
      "--set controller.attitude.k1=[1,1,1] --set controller.attitude.k3=[50,50,1] "
      "--param controller.attitude.k2=[1200,1200,1200],[10,10,1]",
      tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_THAT(r.out, HasSubstr("1 ok, 1 diverged, 0 singular"));
  const std::vector<std::string> csv = Lines(ReadFile(tmp.Path("results/sweep/sweep.csv")));
  ASSERT_EQ(csv.size(), 3u);
  EXPECT_THAT(csv[1], StartsWith("\"[1200,1200,1200]\",ok,2,"));
  EXPECT_THAT(csv[2], StartsWith("\"[10,10,1]\",diverged,0.4"));
}

// A sweep of a plant.* key under rk4 flies its points in lockstep, whose lanes have no wall
// time of their own; asked for wall_time_s, the sweep flies each point by itself and reports
// every point's (nonzero) time, with the same deterministic columns.
TEST(SweepCommand, WallTimeOfAPlantSweepIsEachPointsOwn) {
  TempDir tmp;
  const std::string args =
      "--set sim.integrator=rk4 --param plant.mass=0.4,0.45,0.5 --jobs 1 --out ";
  const CommandResult plain = Sweep(args + "plain", tmp.path());
  ASSERT_EQ(plain.exit_code, 0) << Describe(plain);
  const CommandResult timed = Sweep(args + "timed --metric wall_time_s", tmp.path());
  ASSERT_EQ(timed.exit_code, 0) << Describe(timed);
  const std::vector<std::string> a = Lines(ReadFile(tmp.Path("plain/sweep.csv")));
  const std::vector<std::string> b = Lines(ReadFile(tmp.Path("timed/sweep.csv")));
  ASSERT_EQ(a.size(), 4u);
  ASSERT_EQ(b.size(), 4u);
  EXPECT_EQ(b[0], a[0] + ",wall_time_s");
  for (size_t i = 1; i < b.size(); ++i) {
    const size_t comma = b[i].rfind(',');
    EXPECT_EQ(b[i].substr(0, comma), a[i]);  // the same runs
    EXPECT_GT(std::stod(b[i].substr(comma + 1)), 0.0) << b[i];
  }
}

TEST(SweepCommand, BadSpecExits2AndWritesNothing) {
  TempDir tmp;
  for (const char* param : {"gait.period=0.5:0:6", "gait.period=1:2",
                            "gait.period=", "'controller.attitude.k1=[1,2'", "gait.period=1,-1"}) {
    const CommandResult r = Sweep(std::string("--param ") + param + " --out out", tmp.path());
    EXPECT_EQ(r.exit_code, 2) << param << "\n" << Describe(r);
    EXPECT_THAT(r.err, StartsWith("tiltopt: error: --param: key '")) << param;
    EXPECT_FALSE(fs::exists(tmp.Path("out"))) << param;
  }
  const CommandResult r = Sweep("--param gait.period=1,-1 --out out", tmp.path());
  EXPECT_THAT(r.err, HasSubstr("key 'gait.period'"));
  EXPECT_THAT(r.err, HasSubstr("sweep point gait.period=-1"));
}

TEST(SweepCommand, UnknownKeyOrMetricExits2WithSuggestion) {
  TempDir tmp;
  CommandResult r = Sweep("--param gait.perod=1,2 --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("key 'gait.perod'"));
  EXPECT_THAT(r.err, HasSubstr("did you mean 'gait.period'?"));
  r = Sweep("--param gait.period=1,2 --metric sup_err --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("unknown metric 'sup_err'"));
  r = Tiltopt("sweep --out out", tmp.path());  // --param is required
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_FALSE(fs::exists(tmp.Path("out")));
  // A bad base config is reported as for simulate, with its file and line.
  ASSERT_TRUE(WriteFile(tmp.Path("bad.yaml"), "gait:\n  perod: 1\n"));
  r = Sweep("bad.yaml --param gait.period=1 --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("bad.yaml:2"));
  EXPECT_FALSE(fs::exists(tmp.Path("out")));
}

TEST(SweepCommand, RefusesExistingResultsWithoutForce) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("out/sweep.csv"), "old"));
  CommandResult r = Sweep("--param gait.period=1 --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("--force"));
  EXPECT_EQ(ReadFile(tmp.Path("out/sweep.csv")), "old");

  // With --force, the old files are replaced and a stale plot of another metric removed.
  ASSERT_TRUE(WriteFile(tmp.Path("out/ise.png"), "stale"));
  ASSERT_TRUE(WriteFile(tmp.Path("out/notes.txt"), "mine"));
  r = Sweep("--param gait.period=1 --out out --force", tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_THAT(ReadFile(tmp.Path("out/sweep.csv")), StartsWith("gait.period,status,"));
  EXPECT_FALSE(fs::exists(tmp.Path("out/ise.png")));
  EXPECT_EQ(ReadFile(tmp.Path("out/notes.txt")), "mine");  // not ours: kept
}

}  // namespace
}  // namespace tiltopt
