// End-to-end tests of `tiltopt simulate` and the global options: each runs the real binary
// in a fresh temporary directory and checks exit code, messages and files.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "support/test_util.h"

namespace tiltopt {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using tiltopt::testing::CommandResult;
using tiltopt::testing::Describe;
using tiltopt::testing::GnuplotInstalled;
using tiltopt::testing::kPaperGains;
using tiltopt::testing::Lines;
using tiltopt::testing::ReadFile;
using tiltopt::testing::RunCommand;
using tiltopt::testing::ShellQuote;
using tiltopt::testing::TempDir;
using tiltopt::testing::TempFiles;
using tiltopt::testing::Tiltopt;
using tiltopt::testing::WriteFile;

// Overrides for a run of `duration` seconds (sim.settle_time must not exceed it).
std::string Short(const std::string& duration, const std::string& settle = "0") {
  return "--set sim.duration=" + duration + " --set sim.settle_time=" + settle;
}

TEST(Global, HelpDocumentsSubcommandsAndExitCodes) {
  TempDir tmp;
  const CommandResult r = Tiltopt("--help", tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_THAT(r.out, HasSubstr("simulate"));
  EXPECT_THAT(r.out, HasSubstr("check"));
  EXPECT_THAT(r.out, HasSubstr("Exit codes"));
  EXPECT_THAT(r.out, HasSubstr("I/O error"));
}

TEST(Global, Version) {
  TempDir tmp;
  const CommandResult r = Tiltopt("--version", tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_THAT(r.out, HasSubstr("tiltopt 0."));
}

TEST(Global, SubcommandIsRequired) {
  TempDir tmp;
  const CommandResult r = Tiltopt("", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("subcommand"));
}

TEST(Global, UsageErrorsExit2) {
  TempDir tmp;
  for (const char* args : {"simulate --bogus", "simulate --set", "frobnicate",
                           "simulate a.yaml b.yaml", "check --out"}) {
    const CommandResult r = Tiltopt(args, tmp.path());
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << Describe(r);
    EXPECT_FALSE(r.err.empty()) << args;
  }
  EXPECT_FALSE(fs::exists(tmp.Path("results"))) << "a usage error must write nothing";
}

TEST(SimulateInput, UnknownKeyNamesFileLineKeyAndSuggestion) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("bad.yaml"), "# a typo\nvehicle:\n  mas: 0.5\n"));
  const CommandResult r = Tiltopt("simulate bad.yaml --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("tiltopt: error: "));
  EXPECT_THAT(r.err, HasSubstr("bad.yaml:3"));
  EXPECT_THAT(r.err, HasSubstr("vehicle.mas"));
  EXPECT_THAT(r.err, HasSubstr("vehicle.mass")) << "the suggestion";
  EXPECT_FALSE(fs::exists(tmp.Path("out"))) << "a bad config must not create the output dir";
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST(SimulateInput, WrongTypeExits2) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("bad.yaml"), "vehicle:\n  mass: heavy\n"));
  const CommandResult r = Tiltopt("simulate bad.yaml", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("bad.yaml:2"));
  EXPECT_THAT(r.err, HasSubstr("vehicle.mass"));
  EXPECT_FALSE(fs::exists(tmp.Path("results")));
}

TEST(SimulateInput, MissingConfigFileExits2) {
  TempDir tmp;
  const CommandResult r = Tiltopt("simulate no-such.yaml", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("no-such.yaml"));
  EXPECT_FALSE(fs::exists(tmp.Path("results")));
}

TEST(SimulateInput, ImpossibleValuesExit2NamingFileLineAndKey) {
  struct Case {
    const char* yaml;  // after a leading comment line
    const char* key;
    int line;  // of the key, counting the comment line
  };
  const Case cases[] = {
      {"vehicle:\n  mass: -1\n", "vehicle.mass", 3},
      {"vehicle:\n  inertia: [2.24e-3, 0, 4.8e-3]\n", "vehicle.inertia", 3},
      {"gait:\n  type: cat_trot_instant\n  period: 0\n", "gait.period", 4},
      {"sim:\n  duration: 0\n", "sim.duration", 3},
      {"gait:\n  amplitude: 1.6\n", "gait.amplitude", 3},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.key);
    TempDir tmp;
    ASSERT_TRUE(WriteFile(tmp.Path("cfg.yaml"), std::string("# impossible\n") + c.yaml));
    const CommandResult r = Tiltopt("simulate cfg.yaml --out out", tmp.path());
    EXPECT_EQ(r.exit_code, 2) << Describe(r);
    EXPECT_THAT(r.err, HasSubstr("cfg.yaml:" + std::to_string(c.line)));
    EXPECT_THAT(r.err, HasSubstr(c.key));
    EXPECT_FALSE(fs::exists(tmp.Path("out"))) << "nothing may be written";
  }
}

TEST(SimulateInput, BadSetExits2) {
  TempDir tmp;
  const CommandResult r = Tiltopt("simulate --set vehicle.mas=1 --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("--set"));
  EXPECT_THAT(r.err, HasSubstr("vehicle.mas"));
  EXPECT_FALSE(fs::exists(tmp.Path("out")));
}

TEST(SimulateInput, ImpossibleSetExits2) {
  TempDir tmp;
  const CommandResult r = Tiltopt("simulate --set sim.duration=-3 --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("sim.duration"));
  EXPECT_FALSE(fs::exists(tmp.Path("out")));
}

TEST(SimulateOutput, ExistingResultsRefusedWithoutForce) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("out/summary.json"), "old summary"));
  ASSERT_TRUE(WriteFile(tmp.Path("out/plot.png"), "old plot"));
  const CommandResult r = Tiltopt("simulate " + Short("0.5") + " --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("results exist in out"));
  EXPECT_THAT(r.err, HasSubstr("--force"));
  EXPECT_EQ(ReadFile(tmp.Path("out/summary.json")), "old summary");
  EXPECT_EQ(ReadFile(tmp.Path("out/plot.png")), "old plot");
  EXPECT_FALSE(fs::exists(tmp.Path("out/trajectory.csv")));
  EXPECT_FALSE(fs::exists(tmp.Path("out/config.yaml")));
}

TEST(SimulateOutput, ForceReplacesExistingResults) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("out/summary.json"), "old summary"));
  ASSERT_TRUE(WriteFile(tmp.Path("out/plot.png"), "old plot"));
  ASSERT_TRUE(WriteFile(tmp.Path("out/notes.txt"), "not ours"));
  const CommandResult r = Tiltopt("simulate " + Short("0.5") + " --out out --force", tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  const nlohmann::json summary =
      nlohmann::json::parse(ReadFile(tmp.Path("out/summary.json")), nullptr, false);
  ASSERT_FALSE(summary.is_discarded());
  EXPECT_EQ(summary["status"], "ok");
  EXPECT_NE(ReadFile(tmp.Path("out/plot.png")), "old plot");
  EXPECT_EQ(ReadFile(tmp.Path("out/notes.txt")), "not ours") << "only our files are touched";
}

TEST(SimulateOutput, ForceRemovesAnEarlierRunsFilesThisRunDoesNotWrite) {
  // An earlier run's trajectory.csv and plot.png next to this run's summary.json would
  // pass for this run's: a run without them removes them.
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("out/trajectory.csv"), "old trajectory"));
  ASSERT_TRUE(WriteFile(tmp.Path("out/plot.png"), "old plot"));
  const CommandResult r = Tiltopt("simulate " + Short("0.5") +
                                      " --set output.trajectory=false --set output.plot=false "
                                      "--out out --force",
                                  tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_TRUE(fs::exists(tmp.Path("out/summary.json")));
  EXPECT_FALSE(fs::exists(tmp.Path("out/trajectory.csv")));
  EXPECT_FALSE(fs::exists(tmp.Path("out/plot.png")));
  EXPECT_THAT(r.out, Not(HasSubstr("trajectory.csv"))) << "the summary lists what was written";
}

TEST(SimulateOutput, EmptyDirectoryWithoutResultsIsAccepted) {
  TempDir tmp;
  fs::create_directories(tmp.Path("out"));
  ASSERT_TRUE(WriteFile(tmp.Path("out/README"), "mine"));
  const CommandResult r = Tiltopt("simulate " + Short("0.2") + " --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_TRUE(fs::exists(tmp.Path("out/summary.json")));
}

// sysfs refuses a new directory even to root (EPERM, or EROFS where it is mounted
// read-only): the directory cannot be made, an I/O error.
TEST(SimulateOutput, UnwritableOutputExits3) {
  TempDir tmp;
  const CommandResult r =
      Tiltopt("simulate " + Short("0.2") + " --out /sys/tiltopt-test-unwritable", tmp.path());
  EXPECT_EQ(r.exit_code, 3) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("cannot create output directory /sys/tiltopt-test-unwritable"));
}

// A path under a file is a usage error, as a file at the path itself is (it was exit 3,
// "cannot inspect"), and names the file.
TEST(SimulateOutput, OutputPathUnderAFileExits2) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("blocker"), "a file, not a directory"));
  const CommandResult r = Tiltopt("simulate " + Short("0.2") + " --out blocker/sub/x", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("output path blocker/sub/x lies under blocker, which is not a "
                               "directory"));
  EXPECT_EQ(ReadFile(tmp.Path("blocker")), "a file, not a directory");
}

TEST(SimulateOutput, OutputPathThatIsAFileExits2) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("afile"), "x"));
  const CommandResult r = Tiltopt("simulate " + Short("0.2") + " --out afile", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("not a directory"));
  EXPECT_EQ(ReadFile(tmp.Path("afile")), "x");
}

TEST(SimulateRun, ShortRunWritesEveryResult) {
  TempDir tmp;
  const CommandResult r = Tiltopt("simulate " + Short("2", "1"), tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const std::string dir = tmp.Path("results/simulate");  // the default --out
  EXPECT_THAT(r.out, HasSubstr("status                 ok"));
  EXPECT_THAT(r.out, HasSubstr("results/simulate"));
  EXPECT_THAT(TempFiles(dir), ::testing::IsEmpty());

  const nlohmann::json s = nlohmann::json::parse(ReadFile(dir + "/summary.json"), nullptr, false);
  ASSERT_FALSE(s.is_discarded()) << ReadFile(dir + "/summary.json");
  const std::vector<std::string> numeric = {"t_end",
                                            "sup_error",
                                            "ise",
                                            "iae",
                                            "effort",
                                            "min_decoupling_margin",
                                            "max_rotor_speed",
                                            "max_attitude",
                                            "max_tilt_rate",
                                            "rotor_saturation_time",
                                            "max_rotor_acceleration",
                                            "wall_time_s",
                                            "rhs_evaluations",
                                            "steps",
                                            "rejected_steps"};
  for (const std::string& key : numeric) {
    ASSERT_TRUE(s.contains(key)) << key;
    EXPECT_TRUE(s[key].is_number()) << key << ": " << s[key];
    EXPECT_TRUE(s["units"].contains(key)) << "unit of " << key;
  }
  EXPECT_EQ(s["status"], "ok");
  EXPECT_TRUE(s["cause"].is_string());
  ASSERT_TRUE(s["final_error"].is_array());
  EXPECT_EQ(s["final_error"].size(), 3u);
  EXPECT_TRUE(s["units"].contains("final_error"));
  EXPECT_TRUE(s["tiltopt_version"].is_string());
  EXPECT_NEAR(s["t_end"].get<double>(), 2.0, 1e-9);
  EXPECT_GT(s["steps"].get<long>(), 0);

  const std::vector<std::string> rows = Lines(ReadFile(dir + "/trajectory.csv"));
  ASSERT_GT(rows.size(), 100u);  // output.interval 0.01 s over 2 s
  EXPECT_EQ(rows[0],
            "t[s],X[m],Y[m],Z[m],VX[m/s],VY[m/s],VZ[m/s],roll[rad],pitch[rad],yaw[rad],"
            "p[rad/s],q[rad/s],r[rad/s],varpi1[rad/s],varpi2[rad/s],varpi3[rad/s],"
            "varpi4[rad/s],alpha1[rad],alpha2[rad],alpha3[rad],alpha4[rad],X_r[m],Y_r[m],"
            "Z_r[m],e_X[m],e_Y[m],e_Z[m],roll_r[rad],pitch_r[rad],decoupling_margin[-],"
            "alpha_cmd1[rad],alpha_cmd2[rad],alpha_cmd3[rad],alpha_cmd4[rad]");
  for (size_t i = 1; i < rows.size(); ++i) {
    ASSERT_EQ(std::count(rows[i].begin(), rows[i].end(), ','), 33) << "row " << i;
  }
  EXPECT_EQ(rows[1].substr(0, 2), "0,");
  EXPECT_NEAR(std::stod(rows.back().substr(0, rows.back().find(','))), 2.0, 1e-9);

  // config.yaml is the resolved config, loadable again.
  EXPECT_THAT(ReadFile(dir + "/config.yaml"), HasSubstr("duration"));
  const CommandResult again =
      Tiltopt("simulate results/simulate/config.yaml " + Short("0.1") + " --out again", tmp.path());
  EXPECT_EQ(again.exit_code, 0) << Describe(again);

  if (GnuplotInstalled()) {
    EXPECT_EQ(ReadFile(dir + "/plot.png").substr(0, 4), "\x89PNG");
  }
}

TEST(SimulateRun, WithoutGnuplotSkipsPlotQuietly) {
  TempDir tmp;
  // An absolute binary path still runs with a PATH that holds no gnuplot.
  const CommandResult bare = RunCommand("env PATH=/nonexistent " + ShellQuote(TILTOPT_BINARY) +
                                            " simulate " + Short("0.2") + " --out bare",
                                        tmp.path());
  EXPECT_EQ(bare.exit_code, 0) << Describe(bare);
  EXPECT_FALSE(fs::exists(tmp.Path("bare/plot.png")));
  EXPECT_TRUE(fs::exists(tmp.Path("bare/summary.json")));
  EXPECT_THAT(bare.err, Not(HasSubstr("warning")));
  EXPECT_THAT(bare.out, HasSubstr("gnuplot"));
}

TEST(SimulateRun, FailingGnuplotOnlyWarns) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("bin/gnuplot"), "#!/bin/sh\necho 'gnuplot: boom' >&2\nexit 1\n"));
  fs::permissions(tmp.Path("bin/gnuplot"), fs::perms::owner_all);
  const CommandResult r = RunCommand("env PATH=" + ShellQuote(tmp.Path("bin")) + ":/usr/bin:/bin " +
                                         ShellQuote(TILTOPT_BINARY) + " simulate " + Short("0.2"),
                                     tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("warning"));
  EXPECT_THAT(r.err, HasSubstr("boom"));
  const std::string dir = tmp.Path("results/simulate");
  EXPECT_FALSE(fs::exists(dir + "/plot.png"));
  EXPECT_TRUE(fs::exists(dir + "/trajectory.csv"));
  EXPECT_THAT(TempFiles(dir), ::testing::IsEmpty());
}

TEST(SimulateRun, TrajectoryOffStillPlots) {
  TempDir tmp;
  const CommandResult r =
      Tiltopt("simulate " + Short("0.5") + " --set output.trajectory=false", tmp.path());
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const std::string dir = tmp.Path("results/simulate");
  EXPECT_FALSE(fs::exists(dir + "/trajectory.csv"));
  EXPECT_TRUE(fs::exists(dir + "/summary.json"));
  EXPECT_EQ(fs::exists(dir + "/plot.png"), GnuplotInstalled());
  EXPECT_THAT(TempFiles(dir), ::testing::IsEmpty());
}

// A flight that reaches output.max_rows writes no more rows but its last, says so on the
// console and in summary.json.
TEST(SimulateRun, TrajectoryRowsStopAtMaxRows) {
  TempDir tmp;
  const CommandResult cut = Tiltopt("simulate " + Short("2") +
                                        " --set output.interval=0 --set output.max_rows=10"
                                        " --set output.plot=false --out cut",
                                    tmp.path());
  ASSERT_EQ(cut.exit_code, 0) << Describe(cut);
  EXPECT_THAT(cut.err, HasSubstr("output.max_rows (10 rows)"));
  const nlohmann::json s = nlohmann::json::parse(ReadFile(tmp.Path("cut/summary.json")));
  EXPECT_EQ(s["trajectory_truncated"], true);
  const std::vector<std::string> lines = Lines(ReadFile(tmp.Path("cut/trajectory.csv")));
  ASSERT_EQ(lines.size(), 11u);                // the header and 10 rows
  EXPECT_EQ(lines.back().substr(0, 2), "2,");  // the last at t_end = 2 s

  const CommandResult whole = Tiltopt("simulate " + Short("2") + " --out whole", tmp.path());
  ASSERT_EQ(whole.exit_code, 0) << Describe(whole);
  EXPECT_THAT(whole.err, Not(HasSubstr("max_rows")));
  EXPECT_EQ(nlohmann::json::parse(ReadFile(tmp.Path("whole/summary.json")))["trajectory_truncated"],
            false);
}

TEST(SimulateRun, PaperGainsDivergeEarlyExit1) {
  TempDir tmp;
  const CommandResult r = Tiltopt("simulate " + Short("5", "2.5") + " " + kPaperGains, tmp.path());
  ASSERT_EQ(r.exit_code, 1) << Describe(r);
  const std::string dir = tmp.Path("results/simulate");
  const nlohmann::json s = nlohmann::json::parse(ReadFile(dir + "/summary.json"), nullptr, false);
  ASSERT_FALSE(s.is_discarded());
  EXPECT_NE(s["status"], "ok");
  EXPECT_FALSE(s["cause"].get<std::string>().empty());
  ASSERT_TRUE(s["t_end"].is_number());
  EXPECT_LT(s["t_end"].get<double>(), 5.0) << "the run must stop at the fault";
  EXPECT_THAT(r.err, HasSubstr(s["cause"].get<std::string>()));
  EXPECT_TRUE(fs::exists(dir + "/trajectory.csv"));
  EXPECT_TRUE(fs::exists(dir + "/config.yaml"));
  EXPECT_THAT(TempFiles(dir), ::testing::IsEmpty());
}

}  // namespace
}  // namespace tiltopt
