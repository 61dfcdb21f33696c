// End-to-end tests of `tiltopt sensitivity`: the real binary in a fresh temporary directory,
// on 10 s flights (metrics over [5, 10] s), two parameters, few points and samples.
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

constexpr char kShort[] =
    "sensitivity --set sim.duration=10 --set sim.settle_time=5 --set reference.type=line "
    "--set gait.type=cat_trot_continuous "
    "--params controller.attitude.k2[0],vehicle.mass --metrics ise,sup_error "
    "--points 5 --samples 4 --jobs 2";

TEST(SensitivityCommand, WritesReportAndCsvs) {
  TempDir tmp;
  const CommandResult r = Tiltopt(std::string(kShort) + " --out out", tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_THAT(r.out, HasSubstr("sensitivity of 2 parameters"));
  EXPECT_EQ(r.err, "");  // not a terminal: no progress line
  for (const char* f : {"REPORT.md", "config.yaml", "gradients.csv", "hessian.csv", "eigen.csv",
                        "margins.csv", "montecarlo.csv", "montecarlo_summary.csv",
                        "sweep_controller.attitude.k2_0.csv", "sweep_vehicle.mass.csv"}) {
    EXPECT_TRUE(fs::exists(tmp.Path(std::string("out/") + f))) << f;
  }
  const std::vector<std::string> grad = Lines(ReadFile(tmp.Path("out/gradients.csv")));
  ASSERT_EQ(grad.size(), 1u + 2 * 2);  // header + params x metrics
  EXPECT_THAT(grad[0], StartsWith("param,value,metric,metric_value,d_metric_d_param_ad,"));
  EXPECT_THAT(grad[1], StartsWith("controller.attitude.k2[0],1200,ise,"));
  const std::vector<std::string> sweep =
      Lines(ReadFile(tmp.Path("out/sweep_controller.attitude.k2_0.csv")));
  ASSERT_EQ(sweep.size(), 6u);
  EXPECT_EQ(sweep[0], "value,relative_change,status,invertibility,routh,good,ise,sup_error,cause");
  EXPECT_THAT(sweep[1], StartsWith("600,-0.5,"));
  EXPECT_EQ(Lines(ReadFile(tmp.Path("out/montecarlo.csv"))).size(), 5u);
  EXPECT_EQ(Lines(ReadFile(tmp.Path("out/margins.csv"))).size(), 1u + 2 * 2 * 3);
  const std::string report = ReadFile(tmp.Path("out/REPORT.md"));
  EXPECT_THAT(report, HasSubstr("## Local sensitivity"));
  EXPECT_THAT(report, HasSubstr("## One-at-a-time sweeps and margins"));
  EXPECT_THAT(report, HasSubstr("## Monte Carlo robustness"));
  // The default draws perturb the plant, and the report says so.
  EXPECT_THAT(report, HasSubstr("Drawn: the plant (plant.*"));
  EXPECT_THAT(report, HasSubstr("plant.mass=normal_rel:0.05"));
  const std::vector<std::string> mc = Lines(ReadFile(tmp.Path("out/montecarlo.csv")));
  EXPECT_THAT(mc[0], HasSubstr(",status,cause,"));
  if (GnuplotInstalled()) {
    for (const char* f : {"tornado.png", "sweep_vehicle.mass.png", "mc_ise.png"}) {
      EXPECT_TRUE(fs::exists(tmp.Path(std::string("out/") + f))) << f;
      EXPECT_THAT(report, HasSubstr(f));
    }
  }

  // A second run is refused without --force, and leaves the report as it was.
  const CommandResult again =
      Tiltopt(std::string(kShort) + " --out out --no-local --no-sweeps", tmp.path());
  EXPECT_EQ(again.exit_code, 2) << Describe(again);
  EXPECT_THAT(again.err, HasSubstr("--force"));
  EXPECT_EQ(ReadFile(tmp.Path("out/REPORT.md")), report);
  // With --force it is replaced; skipped analyses leave no stale files behind.
  const CommandResult forced =
      Tiltopt(std::string(kShort) + " --out out --no-local --no-sweeps --force", tmp.path());
  ASSERT_EQ(forced.exit_code, 0) << Describe(forced);
  EXPECT_FALSE(fs::exists(tmp.Path("out/gradients.csv")));
  EXPECT_FALSE(fs::exists(tmp.Path("out/sweep_vehicle.mass.csv")));
  EXPECT_TRUE(fs::exists(tmp.Path("out/montecarlo.csv")));
}

TEST(SensitivityCommand, BadInputExitsTwoAndWritesNothing) {
  TempDir tmp;
  for (const std::string& bad :
       {std::string("--params vehicle.mas"), std::string("--metrics ise,bogus"),
        std::string("--dist vehicle.mass=gamma:1:2"),
        std::string("--dist vehicle.mas=normal_rel:0.1"), std::string("--points 1"),
        // Past the bounds on the run's size (a count of 1e9 once ended in std::bad_alloc).
        std::string("--points 10001"), std::string("--samples 1000001")}) {
    const CommandResult r =
        Tiltopt("sensitivity --set sim.duration=2 --set sim.settle_time=1 " + bad + " --out out",
                tmp.path());
    EXPECT_EQ(r.exit_code, 2) << bad << "\n" << Describe(r);
    EXPECT_THAT(r.err, HasSubstr("tiltopt: error:")) << bad;
    EXPECT_FALSE(fs::exists(tmp.Path("out"))) << bad;
  }
  const CommandResult r = Tiltopt("sensitivity --params vehicle.mas --out out", tmp.path());
  EXPECT_THAT(r.err, HasSubstr("did you mean 'vehicle.mass'?"));
}

}  // namespace
}  // namespace tiltopt
