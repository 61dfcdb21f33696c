// `tiltopt reproduce` from the command line: files, refusal, bad input.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "support/test_util.h"

namespace tiltopt {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using tiltopt::testing::CommandResult;
using tiltopt::testing::Describe;
using tiltopt::testing::ReadFile;
using tiltopt::testing::TempDir;
using tiltopt::testing::Tiltopt;

// A short reproduction: the line experiments with two periods.
std::string Args(const std::string& extra = "") {
  return "reproduce --configs " + std::string(TILTOPT_SOURCE_DIR) +
         "/configs/paper --reference line --periods 1,2 --out out " + extra;
}

TEST(ReproduceCommand, WritesReportCsvsAndPlots) {
  TempDir tmp;
  const CommandResult r = Tiltopt(Args(), tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  for (const char* f :
       {"REPORT.md", "fig4.csv", "fig5.csv", "fig6.csv", "fig7.csv", "fig8.csv", "fig9.csv"}) {
    EXPECT_TRUE(fs::exists(tmp.Path(std::string("out/") + f))) << f;
  }
  EXPECT_FALSE(fs::exists(tmp.Path("out/fig10.csv")));  // no circle asked for
  const std::string report = ReadFile(tmp.Path("out/REPORT.md"));
  EXPECT_THAT(report, HasSubstr("## Claims"));
  EXPECT_THAT(report, HasSubstr("| 1 | The modified decoupler reduces the setpoint"));
  EXPECT_THAT(report, HasSubstr("## Settings"));
  EXPECT_THAT(r.out, HasSubstr("claims hold under these settings"));
  EXPECT_THAT(r.err, Not(HasSubstr("max_rows")));
  // Fig. 4: fifteen rows after the header (A1-A5, B1-B5, and C1-C5 of the exact decoupler).
  const std::string fig4 = ReadFile(tmp.Path("out/fig4.csv"));
  EXPECT_EQ(std::count(fig4.begin(), fig4.end(), '\n'), 16);
}

TEST(ReproduceCommand, RefusesAnEarlierReportWithoutForce) {
  TempDir tmp;
  ASSERT_EQ(Tiltopt(Args(), tmp.path()).exit_code, 0);
  const std::string before = ReadFile(tmp.Path("out/REPORT.md"));
  const CommandResult again = Tiltopt(Args(), tmp.path());
  EXPECT_EQ(again.exit_code, 2) << Describe(again);
  EXPECT_THAT(again.err, HasSubstr("--force"));
  EXPECT_EQ(ReadFile(tmp.Path("out/REPORT.md")), before);
  EXPECT_EQ(Tiltopt(Args("--force"), tmp.path()).exit_code, 0);
}

// A figure's curve cut at output.max_rows is named: the line flights are 100 s with a row
// every 0.05 s (ReproduceOptions::series_interval), 2001 rows (0, 0.05, ..., 100).
TEST(ReproduceCommand, ACurveCutAtMaxRowsIsNamed) {
  TempDir tmp;
  const CommandResult r = Tiltopt(Args("--set output.max_rows=2000"), tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_THAT(r.err,
              HasSubstr("fig5: the conventional decoupler's curve stops at output.max_rows"));
  const CommandResult whole = Tiltopt(Args("--set output.max_rows=2001 --force"), tmp.path());
  ASSERT_EQ(whole.exit_code, 0) << Describe(whole);
  EXPECT_THAT(whole.err, Not(HasSubstr("max_rows")));
}

TEST(ReproduceCommand, BadOverrideExits2AndWritesNothing) {
  TempDir tmp;
  const CommandResult r = Tiltopt(Args("--set vehicle.mas=1"), tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("did you mean 'vehicle.mass'"));
  EXPECT_FALSE(fs::exists(tmp.Path("out")));
  const CommandResult p = Tiltopt(Args("--periods 0,1"), tmp.path());
  EXPECT_EQ(p.exit_code, 2) << Describe(p);
  EXPECT_FALSE(fs::exists(tmp.Path("out")));
}

}  // namespace
}  // namespace tiltopt
