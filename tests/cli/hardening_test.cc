// The commands against hostile use: signals, concurrent writers, stale temporaries,
// results that must not be overwritten, unreadable inputs, and the (20) verdict of `check`.
//
// The signal tests wait for an event, never for a time: the command creates its output
// directory's lock file only after it has installed its signal handlers, so the shell waits
// for that file and then signals.
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/file.h>
#include <unistd.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "support/json_util.h"
#include "support/test_util.h"

namespace tiltopt {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using tiltopt::testing::CommandResult;
using tiltopt::testing::Describe;
using tiltopt::testing::Lines;
using tiltopt::testing::ReadFile;
using tiltopt::testing::ReadJson;
using tiltopt::testing::RunCommand;
using tiltopt::testing::ShellQuote;
using tiltopt::testing::TempDir;
using tiltopt::testing::TempFiles;
using tiltopt::testing::Tiltopt;
using tiltopt::testing::WriteFile;
using Json = nlohmann::json;

// Starts `args` in the background in `cwd`, waits until DIR/.tiltopt.lock exists (the
// command's handlers are installed by then), sends `signals` (e.g. "TERM" or "INT INT") and
// prints the exit code.
// With min_cpu_ticks > 0, the signals also wait until the process has used that many clock
// ticks of CPU time (utime + stime in /proc/PID/stat, all its threads): a point in its own
// progress, whatever the load, rather than in wall time.
CommandResult RunAndSignal(const std::string& args, const std::string& out_dir,
                           const std::string& signals, const std::string& cwd,
                           int min_cpu_ticks = 0) {
  std::string kills;
  for (size_t begin = 0; begin < signals.size();) {
    const size_t end = std::min(signals.find(' ', begin), signals.size());
    kills += "kill -" + signals.substr(begin, end - begin) + " $pid; ";
    begin = end + 1;
  }
  const std::string alive = " && kill -0 $pid 2>/dev/null; do sleep 0.01; done; ";
  const std::string cpu_wait =
      min_cpu_ticks > 0 ? "while [ \"$(awk '{print $14 + $15}' /proc/$pid/stat 2>/dev/null || "
                          "echo 0)\" -lt " +
                              std::to_string(min_cpu_ticks) + " ]" + alive
                        : "";
  const std::string command = ShellQuote(TILTOPT_BINARY) + " " + args +
                              " >log.out 2>log.err & pid=$!; "
                              "while [ ! -e " +
                              ShellQuote(out_dir + "/.tiltopt.lock") + " ]" + alive + cpu_wait +
                              kills + "wait $pid; echo $?";
  return RunCommand(command, cwd);
}

// A long flight: 40000 s at the default 5 ms step is 8e6 steps (below sim.max_steps),
// minutes of work; the signal comes long before its end. One trajectory row per second.
constexpr char kLongFlight[] =
    "--set sim.duration=40000 --set sim.settle_time=0 --set output.interval=1 "
    "--set output.plot=false";

TEST(Signals, SimulateStopsOnSigtermWritesTheRunAndLeavesNoTemporary) {
  TempDir tmp;
  const CommandResult r = RunAndSignal(std::string("simulate ") + kLongFlight + " --out out", "out",
                                       "TERM", tmp.path());
  EXPECT_EQ(r.out, "143\n") << Describe(r) << ReadFile(tmp.Path("log.err"));
  EXPECT_EQ(TempFiles(tmp.Path("out")), std::vector<std::string>{});
  const Json s = ReadJson(tmp.Path("out/summary.json"));
  ASSERT_TRUE(s.is_object()) << ReadFile(tmp.Path("log.err"));
  EXPECT_EQ(s["status"], "interrupted");
  EXPECT_LT(s["t_end"].get<double>(), 40000.0);
  EXPECT_TRUE(fs::exists(tmp.Path("out/trajectory.csv")));
  EXPECT_TRUE(fs::exists(tmp.Path("out/config.yaml")));
}

TEST(Signals, SimulateSurvivesASecondCtrlCAndFinishesWriting) {
  TempDir tmp;
  const CommandResult r = RunAndSignal(std::string("simulate ") + kLongFlight + " --out out", "out",
                                       "INT INT INT", tmp.path());
  EXPECT_EQ(r.out, "130\n") << Describe(r) << ReadFile(tmp.Path("log.err"));
  EXPECT_EQ(TempFiles(tmp.Path("out")), std::vector<std::string>{});
  EXPECT_EQ(ReadJson(tmp.Path("out/summary.json"))["status"], "interrupted");
  EXPECT_TRUE(fs::exists(tmp.Path("out/config.yaml")));
}

TEST(Signals, OptimizeTreatsSigtermLikeSigint) {
  TempDir tmp;
  // ftol_rel = xtol_rel = 0: ISRES stops only at its limit (hours), never before the signal.
  const CommandResult r = RunAndSignal(
      "optimize --set solver.algorithm=isres --set solver.max_evaluations=1000000 "
      "--set solver.ftol_rel=0 --set solver.xtol_rel=0 --out out",
      "out", "TERM", tmp.path());
  EXPECT_EQ(r.out, "143\n") << Describe(r) << ReadFile(tmp.Path("log.err"));
  EXPECT_TRUE(fs::exists(tmp.Path("out/best.yaml")));
  EXPECT_EQ(ReadJson(tmp.Path("out/summary.json"))["status"], "interrupted");
  EXPECT_EQ(TempFiles(tmp.Path("out")), std::vector<std::string>{});
}

// A signal during an evaluation ends its simulations at once: the default problem's first
// evaluation flies 17 plants for 40000 s each (with AD: hours), so the command can only
// finish promptly if it stops inside it. That evaluation is dropped (no history row), and the
// best point's report flights end interrupted too. The signal waits for 0.3 s of the
// command's CPU time (the set-up before the first evaluation takes milliseconds): sent as
// soon as the lock file appeared, it once came before the first start under a loaded machine.
TEST(Signals, OptimizeStopsInsideAnEvaluation) {
  TempDir tmp;
  const long ticks = sysconf(_SC_CLK_TCK);
  ASSERT_GT(ticks, 0);
  const CommandResult r = RunAndSignal("optimize --set config.sim.duration=40000 --out out", "out",
                                       "TERM", tmp.path(), static_cast<int>(0.3 * ticks) + 1);
  EXPECT_EQ(r.out, "143\n") << Describe(r) << ReadFile(tmp.Path("log.err"));
  const Json s = ReadJson(tmp.Path("out/summary.json"));
  EXPECT_EQ(s["status"], "interrupted");
  EXPECT_THAT(s["message"].get<std::string>(), HasSubstr("during the start point's evaluation"));
  EXPECT_EQ(s["scenarios"]["line"]["status"], "interrupted");
  // Its metrics are of no flight (it stopped at once): null, not the zeros of an empty run.
  EXPECT_TRUE(s["scenarios"]["line"]["ise"].is_null());
  EXPECT_TRUE(s["scenarios"]["line"]["max_rotor_speed"].is_null());
  EXPECT_EQ(Lines(ReadFile(tmp.Path("out/history.csv"))).size(), 1u);  // the header only
  EXPECT_EQ(TempFiles(tmp.Path("out")), std::vector<std::string>{});
}

// sweep and sensitivity write nothing when interrupted; they stop their runs at once (a
// 40000-point sweep takes about 45 s on one thread, a million Monte Carlo samples many
// minutes: without the stop the test cannot finish within ctest's timeout) and leave no
// trace: no lock file, and no directory when they made it (here out/sub and out).
TEST(Signals, SweepAndSensitivityStopAtOnceAndLeaveNoTrace) {
  TempDir tmp;
  const std::string sweep =
      "sweep --param gait.period=0.5:0.0001:4.499 --set output.plot=false --jobs 1 --out ";
  CommandResult r = RunAndSignal(sweep + "out/sub", "out/sub", "TERM", tmp.path());
  EXPECT_EQ(r.out, "143\n") << Describe(r) << ReadFile(tmp.Path("log.err"));
  EXPECT_FALSE(fs::exists(tmp.Path("out"))) << ReadFile(tmp.Path("log.err"));

  r = RunAndSignal("sensitivity --no-local --no-sweeps --samples 1000000 --out out", "out", "INT",
                   tmp.path());
  EXPECT_EQ(r.out, "130\n") << Describe(r) << ReadFile(tmp.Path("log.err"));
  EXPECT_FALSE(fs::exists(tmp.Path("out"))) << ReadFile(tmp.Path("log.err"));

  // A directory that was there stays, with the user's file and nothing of ours.
  ASSERT_TRUE(WriteFile(tmp.Path("mine/notes.txt"), "mine"));
  r = RunAndSignal(sweep + "mine", "mine", "TERM", tmp.path());
  EXPECT_EQ(r.out, "143\n") << Describe(r) << ReadFile(tmp.Path("log.err"));
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(tmp.Path("mine"))) {
    left.push_back(e.path().filename().string());
  }
  EXPECT_EQ(left, std::vector<std::string>{"notes.txt"});
}

TEST(OutputLock, SecondWriterIsRefused) {
  TempDir tmp;
  // This test holds the lock as a running tiltopt would.
  fs::create_directories(tmp.Path("out"));
  const int fd = ::open(tmp.Path("out/.tiltopt.lock").c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  const std::string args = "--set sim.duration=1 --set sim.settle_time=0 --out out --force";
  const CommandResult refused = Tiltopt("simulate " + args, tmp.path());
  EXPECT_EQ(refused.exit_code, 2) << Describe(refused);
  EXPECT_THAT(refused.err, HasSubstr("another tiltopt"));
  EXPECT_FALSE(fs::exists(tmp.Path("out/summary.json")));
  for (const std::string& command :
       {std::string("sweep --param gait.rho=0.1,0.2 --set sim.duration=1 --set sim.settle_time=0 "
                    "--out out --force"),
        std::string("optimize --set solver.max_evaluations=1 --out out --force"),
        std::string("sensitivity --params vehicle.mass --no-local --no-mc --points 3 "
                    "--set sim.duration=1 --set sim.settle_time=0 --out out --force")}) {
    const CommandResult r = Tiltopt(command, tmp.path());
    EXPECT_EQ(r.exit_code, 2) << command << "\n" << Describe(r);
    EXPECT_THAT(r.err, HasSubstr("another tiltopt")) << command;
  }
  ::close(fd);  // released: the same run now goes through
  const CommandResult ok = Tiltopt("simulate " + args, tmp.path());
  EXPECT_EQ(ok.exit_code, 0) << Describe(ok);
  // and removes its lock file as it ends (it is no result).
  EXPECT_FALSE(fs::exists(tmp.Path("out/.tiltopt.lock")));
}

TEST(OutputLock, ForceRemovesStaleTemporaries) {
  TempDir tmp;
  // What a killed run leaves: a temporary trajectory of some other (dead) pid.
  ASSERT_TRUE(WriteFile(tmp.Path("out/.trajectory.csv.tmp-999999"), "t[s]\n0\n"));
  ASSERT_TRUE(WriteFile(tmp.Path("out/.summary.json.tmp-12"), "{"));
  ASSERT_TRUE(WriteFile(tmp.Path("out/notes.txt"), "mine"));  // not ours: kept
  const CommandResult r = Tiltopt(
      "simulate --set sim.duration=1 --set sim.settle_time=0 --out out --force", tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_EQ(TempFiles(tmp.Path("out")), std::vector<std::string>{});
  EXPECT_EQ(ReadFile(tmp.Path("out/notes.txt")), "mine");
}

// The per-parameter files of an earlier report (for another parameter) are refused without
// --force and removed with it; files of the user's that merely look like ours (sweep_*.csv,
// mc_*.png) are neither listed nor touched: only what the earlier run recorded counts.
TEST(Overwrite, SensitivityReplacesAnEarlierReportsFilesAndNoOtherFile) {
  TempDir tmp;
  const std::string common =
      "sensitivity --no-local --no-mc --points 3 --set sim.duration=1 --set sim.settle_time=0 "
      "--out out --params ";
  ASSERT_EQ(Tiltopt(common + "vehicle.thrust_coefficient", tmp.path()).exit_code, 0);
  const std::string earlier = "out/sweep_vehicle.thrust_coefficient.csv";
  ASSERT_TRUE(fs::exists(tmp.Path(earlier)));
  ASSERT_TRUE(WriteFile(tmp.Path("out/sweep_mydata.csv"), "mine"));
  ASSERT_TRUE(WriteFile(tmp.Path("out/mc_mine.png"), "mine"));

  const CommandResult r = Tiltopt(common + "vehicle.mass", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("sweep_vehicle.thrust_coefficient.csv"));
  EXPECT_THAT(r.err, Not(HasSubstr("mydata")));
  EXPECT_FALSE(fs::exists(tmp.Path("out/sweep_vehicle.mass.csv")));

  const CommandResult forced = Tiltopt(common + "vehicle.mass --force", tmp.path());
  EXPECT_EQ(forced.exit_code, 0) << Describe(forced);
  EXPECT_TRUE(fs::exists(tmp.Path("out/sweep_vehicle.mass.csv")));
  EXPECT_FALSE(fs::exists(tmp.Path(earlier)));  // it would pass for this report's
  EXPECT_EQ(ReadFile(tmp.Path("out/sweep_mydata.csv")), "mine");
  EXPECT_EQ(ReadFile(tmp.Path("out/mc_mine.png")), "mine");
}

// The same for optimize's best_SCENARIO.yaml of another problem's scenarios.
TEST(Overwrite, OptimizeReplacesAnEarlierProblemsScenarioFilesAndNoOtherFile) {
  TempDir tmp;
  const CommandResult earlier =
      Tiltopt("optimize " + std::string(TILTOPT_SOURCE_DIR) +
                  "/problems/all_references.yaml --set solver.max_evaluations=1 "
                  "--set uncertainty.samples=0 --set verify.samples=0 --set config.sim.duration=2 "
                  "--set config.sim.settle_time=1 --out out",
              tmp.path());
  ASSERT_TRUE(fs::exists(tmp.Path("out/best_circle.yaml"))) << Describe(earlier);
  ASSERT_TRUE(WriteFile(tmp.Path("out/best_x.yaml"), "mine"));
  const std::string args =
      "optimize --set solver.max_evaluations=2 --set verify.samples=0 --out out";
  const CommandResult r = Tiltopt(args, tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("best_circle.yaml"));
  EXPECT_THAT(r.err, Not(HasSubstr("best_x.yaml")));

  const CommandResult forced = Tiltopt(args + " --force", tmp.path());
  EXPECT_EQ(forced.exit_code, 0) << Describe(forced);
  EXPECT_FALSE(fs::exists(tmp.Path("out/best_circle.yaml")));
  EXPECT_EQ(ReadFile(tmp.Path("out/best_x.yaml")), "mine");
}

// reproduce --force for the other reference removes the figures it does not draw.
TEST(Overwrite, ReproduceForceRemovesTheEarlierRunsOtherFigures) {
  TempDir tmp;
  const std::string args = "reproduce --configs " + std::string(TILTOPT_SOURCE_DIR) +
                           "/configs/paper --periods 1 --out out --reference ";
  ASSERT_EQ(Tiltopt(args + "line", tmp.path()).exit_code, 0);
  ASSERT_TRUE(fs::exists(tmp.Path("out/fig5.csv")));
  const CommandResult r = Tiltopt(args + "circle", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("fig5.csv"));
  const CommandResult forced = Tiltopt(args + "circle --force", tmp.path());
  EXPECT_EQ(forced.exit_code, 0) << Describe(forced);
  EXPECT_TRUE(fs::exists(tmp.Path("out/fig10.csv")));
  EXPECT_FALSE(fs::exists(tmp.Path("out/fig5.csv")));
}

TEST(BadInput, UnknownCommandAndBadJobsAreNamed) {
  TempDir tmp;
  const CommandResult unknown = Tiltopt("simulat --out out", tmp.path());
  EXPECT_EQ(unknown.exit_code, 2) << Describe(unknown);
  EXPECT_THAT(unknown.err, HasSubstr("unknown command 'simulat'"));
  EXPECT_THAT(unknown.err, HasSubstr("simulate"));
  // Every command that takes --jobs rejects a negative or non-numeric count the same way
  // (reproduce accepted -1), before anything is written.
  for (const std::string command :
       {"sweep --param gait.period=1,2", "reproduce", "optimize", "sensitivity"}) {
    for (const std::string jobs : {"-1", "abc"}) {
      const CommandResult r = Tiltopt(command + " --jobs " + jobs + " --out out", tmp.path());
      EXPECT_EQ(r.exit_code, 2) << command << " " << jobs << "\n" << Describe(r);
      EXPECT_THAT(r.err, HasSubstr("--jobs: expected 0 (one per core) or a number of threads, "
                                   "got '" +
                                   jobs + "'"))
          << command;
    }
  }
  EXPECT_FALSE(fs::exists(tmp.Path("out")));
}

// A comma-separated list option refuses an empty entry ("1,,2" was read as 1, 2), a
// non-number and an unknown name, naming the option and the word; nothing is written. The
// lists of repeated options join.
TEST(BadInput, AnEmptyOrWrongEntryInAListIsNamed) {
  TempDir tmp;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"reproduce --periods 1,,2", "--periods: empty entry in '1,,2'"},
      {"reproduce --periods 1,x", "--periods: 'x' is not a number in '1,x'"},
      {"reproduce --reference line,", "--reference: empty entry in 'line,'"},
      {"reproduce --reference line,cirle", "--reference: 'cirle' is not one of line, circle"},
      {"sensitivity --params ,vehicle.mass", "--params: empty entry in ',vehicle.mass'"},
      {"sensitivity --metrics ise,,iae", "--metrics: empty entry in 'ise,,iae'"}};
  for (const auto& [command, message] : cases) {
    const CommandResult r = Tiltopt(command + " --out out", tmp.path());
    EXPECT_EQ(r.exit_code, 2) << command << "\n" << Describe(r);
    EXPECT_THAT(r.err, HasSubstr(message)) << command;
  }
  EXPECT_FALSE(fs::exists(tmp.Path("out")));
  const CommandResult ok = Tiltopt(
      "sensitivity --params vehicle.mass --params vehicle.thrust_coefficient,gait.rho --metrics "
      "ise --no-mc --no-sweeps --set sim.duration=1 --set sim.settle_time=0 --out out",
      tmp.path());
  ASSERT_EQ(ok.exit_code, 0) << Describe(ok);
  const std::vector<std::string> rows = Lines(ReadFile(tmp.Path("out/gradients.csv")));
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_THAT(rows[1], ::testing::StartsWith("vehicle.mass,"));
  EXPECT_THAT(rows[2], ::testing::StartsWith("vehicle.thrust_coefficient,"));
  EXPECT_THAT(rows[3], ::testing::StartsWith("gait.rho,"));
}

TEST(BadInput, InvalidUtf8InAParameterNameWritesNothing) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("p.yaml"),
                        "parameters:\n  - path: gait.period\n    name: \"T\xe9\"\n    lower: 1\n"
                        "    upper: 3\nobjective:\n  - {metric: ise}\n"));
  const CommandResult r = Tiltopt("optimize p.yaml --out out", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("p.yaml:3"));
  EXPECT_THAT(r.err, HasSubstr("UTF-8"));
  EXPECT_FALSE(fs::exists(tmp.Path("out")));
}

TEST(BadInput, DevicesAndDirectoriesAreNotConfigs) {
  TempDir tmp;
  for (const std::string& command :
       {std::string("check /dev/zero"), std::string("simulate /dev/zero --out out"),
        std::string("check ."), std::string("optimize /dev/zero --out out")}) {
    const CommandResult r = Tiltopt(command, tmp.path());
    EXPECT_EQ(r.exit_code, 2) << command << "\n" << Describe(r);
    EXPECT_THAT(r.err, HasSubstr("not a regular file")) << command;
  }
  EXPECT_FALSE(fs::exists(tmp.Path("out")));
}

TEST(BadInput, HugeIndexInAProblemPath) {
  TempDir tmp;
  const CommandResult r = Tiltopt(
      "gradient-check --set 'parameters[0].paths=[\"controller.attitude.k1[99999999999]\"]'",
      tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, Not(HasSubstr("stoi")));
  EXPECT_THAT(r.err, HasSubstr("index out of range"));
}

TEST(CheckCommand, InvertibilityJudgedByTheRunsMargin) {
  // The fixed angles of issue 8: normalized |det| ~3e-7 < sim.min_decoupling_margin 1e-3,
  // so (20) fails (exit 1) just as `simulate` goes singular; explicit angles have no rho.
  TempDir tmp;
  const std::string angles = "--set 'gait.angles=[1.205548,0.3,-0.4,0.5]'";
  const CommandResult r = Tiltopt("check " + angles, tmp.path());
  EXPECT_EQ(r.exit_code, 1) << Describe(r);
  EXPECT_THAT(r.out, HasSubstr("FAILED: (20) invertibility"));
  EXPECT_THAT(r.out, Not(HasSubstr("nan")));
  EXPECT_THAT(r.out, HasSubstr("normalized"));
  const CommandResult json = Tiltopt("check --json " + angles, tmp.path());
  const Json j = Json::parse(json.out, nullptr, false);
  ASSERT_TRUE(j.is_object()) << Describe(json);
  EXPECT_LT(j["invertibility"]["min_normalized"].get<double>(), 1e-5);
  EXPECT_EQ(j["invertibility"]["margin"].get<double>(), 1e-3);
  const CommandResult sim = Tiltopt("simulate " + angles + " --out out", tmp.path());
  EXPECT_EQ(sim.exit_code, 1) << Describe(sim);
  const Json s = ReadJson(tmp.Path("out/summary.json"));
  EXPECT_EQ(s["status"], "singular");
  // The last accepted state is the start, on the setpoint: zero error, not ~1e27 m.
  EXPECT_EQ(s["final_error"], Json::array({0.0, 0.0, 0.0}));
}

}  // namespace
}  // namespace tiltopt
