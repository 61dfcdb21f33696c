// Tests of parameter sweeps (tiltopt/study/sweep.h): SPEC parsing, grid expansion, parallel
// runs and sweep.csv.
//
// Range values are compared as text, exactly: the sweep hands them to the loader as text,
// so "6" and "6.0000000000000009" would be different configs. The parallel-vs-serial check
// is byte for byte (no tolerance), which is what sweep.csv promises.
#include "tiltopt/study/sweep.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "support/test_util.h"

namespace tiltopt::study {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using tiltopt::testing::Lines;
using tiltopt::testing::TempDir;
using tiltopt::testing::WriteFile;

SweepParameter Param(const std::string& text) {
  SweepParameter p;
  std::string error;
  EXPECT_TRUE(ParseSweepParameter(text, &p, &error)) << text << ": " << error;
  return p;
}

// The error of a SPEC that must be rejected.
std::string SpecError(const std::string& text) {
  SweepParameter p;
  std::string error;
  EXPECT_FALSE(ParseSweepParameter(text, &p, &error)) << text << " was accepted";
  return error;
}

// Short runs: 2 s each, metrics over [1, 2] s.
const std::vector<std::string> kShort = {"sim.duration=2", "sim.settle_time=1"};

TEST(SweepSpec, ListsKeepTheTextAsTyped) {
  const SweepParameter p = Param("gait.period=0.5,1,2");
  EXPECT_EQ(p.key, "gait.period");
  EXPECT_THAT(p.values, ElementsAre("0.5", "1", "2"));
  EXPECT_THAT(Param("controller.decoupler=conventional, modified").values,
              ElementsAre("conventional", "modified"));
  EXPECT_THAT(Param("gait.period=1.50").values, ElementsAre("1.50"));
}

TEST(SweepSpec, ListsSplitOutsideBrackets) {
  EXPECT_THAT(Param("controller.attitude.k1=[60,60,60],[30,30,30]").values,
              ElementsAre("[60,60,60]", "[30,30,30]"));
  EXPECT_THAT(Param("controller.attitude.k1=[60,60,60]").values, ElementsAre("[60,60,60]"));
  EXPECT_THAT(Param("reference.setpoint={x: 1},'a,b'").values, ElementsAre("{x: 1}", "'a,b'"));
}

TEST(SweepSpec, RangeIncludesItsStop) {
  const std::vector<std::string> v = Param("gait.period=0.5:0.5:6").values;
  ASSERT_EQ(v.size(), 12u);
  EXPECT_EQ(v.front(), "0.5");
  EXPECT_EQ(v[1], "1");
  EXPECT_EQ(v.back(), "6");
  // 0.1 is not exact in binary: 0.1 + 2 * 0.1 != 0.3, yet the stop is reached and the
  // values are the decimals meant.
  EXPECT_THAT(Param("k=0.1:0.1:0.3").values, ElementsAre("0.1", "0.2", "0.3"));
  // A stop between two steps is not included.
  EXPECT_THAT(Param("k=0:2:5").values, ElementsAre("0", "2", "4"));
  EXPECT_THAT(Param("k=1:1:1").values, ElementsAre("1"));
}

TEST(SweepSpec, NegativeStepsCountDown) {
  EXPECT_THAT(Param("gait.rho=0.65:-0.325:-0.65").values,
              ElementsAre("0.65", "0.325", "0", "-0.325", "-0.65"));
}

TEST(SweepSpec, BadSpecsAreExplained) {
  EXPECT_THAT(SpecError("gait.period=0.5:0:6"), HasSubstr("must not be zero"));
  EXPECT_THAT(SpecError("gait.period=6:0.5:0.5"), HasSubstr("negative step"));
  EXPECT_THAT(SpecError("gait.period=0.5:-0.5:6"), HasSubstr("positive step"));
  EXPECT_THAT(SpecError("gait.period=a:1:2"), HasSubstr("START 'a' is not a finite number"));
  EXPECT_THAT(SpecError("gait.period=1:2"), HasSubstr("expected START:STEP:STOP"));
  EXPECT_THAT(SpecError("gait.period=0:1e-6:1"), HasSubstr("more than 100000 values"));
  EXPECT_THAT(SpecError("gait.period="), HasSubstr("empty SPEC"));
  EXPECT_THAT(SpecError("=1,2"), HasSubstr("empty key"));
  EXPECT_THAT(SpecError("gait.period"), HasSubstr("expected KEY=SPEC"));
  EXPECT_THAT(SpecError("gait.period=1,,2"), HasSubstr("empty value"));
  EXPECT_THAT(SpecError("controller.attitude.k1=[1,2"), HasSubstr("missing ']'"));
  EXPECT_THAT(SpecError("gait.period=1,0:1:2"), HasSubstr("cannot hold a range"));
  // Every message names the key it is about.
  EXPECT_THAT(SpecError("gait.period=0.5:0:6"), HasSubstr("key 'gait.period'"));
}

TEST(SweepGrid, RowMajorFirstParameterSlowest) {
  std::vector<SweepPoint> points;
  io::ConfigError error;
  ASSERT_TRUE(ExpandSweep(
      "", {}, {Param("gait.period=1,2,3"), Param("controller.decoupler=conventional,modified")},
      &points, &error))
      << error.ToString();
  ASSERT_EQ(points.size(), 6u);
  EXPECT_THAT(points[0].values, ElementsAre("1", "conventional"));
  EXPECT_THAT(points[1].values, ElementsAre("1", "modified"));
  EXPECT_THAT(points[5].values, ElementsAre("3", "modified"));
  // The values reach the configs through the loader.
  EXPECT_EQ(points[2].config.gait.period, 2.0);
  EXPECT_EQ(points[2].config.controller.decoupler, "conventional");
  EXPECT_EQ(points[3].config.controller.decoupler, "modified");
}

TEST(SweepGrid, SizeIsTheProduct) {
  std::vector<SweepPoint> points;
  io::ConfigError error;
  ASSERT_TRUE(ExpandSweep("", {},
                          {Param("gait.period=0.5:0.5:6"), Param("gait.amplitude=0.1,0.2"),
                           Param("gait.rho=0,0.1,0.2")},
                          &points, &error))
      << error.ToString();
  EXPECT_EQ(points.size(), 12u * 2u * 3u);
  EXPECT_EQ(points.back().config.gait.period, 6.0);
}

TEST(SweepGrid, BaseFileAndOverridesComeFirst) {
  TempDir tmp;
  const std::string file = tmp.Path("base.yaml");
  ASSERT_TRUE(WriteFile(file, "gait:\n  amplitude: 0.3\nsim:\n  duration: 7\n  settle_time: 1\n"));
  std::vector<SweepPoint> points;
  io::ConfigError error;
  ASSERT_TRUE(ExpandSweep(file, {"sim.duration=9", "gait.period=4"}, {Param("gait.period=1,2")},
                          &points, &error))
      << error.ToString();
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points[0].config.gait.amplitude, 0.3);
  EXPECT_EQ(points[0].config.sim.duration, 9.0);
  EXPECT_EQ(points[0].config.gait.period, 1.0);  // the swept value wins over --set
  EXPECT_EQ(points[1].config.gait.period, 2.0);
}

TEST(SweepGrid, UnknownKeyIsNamedWithSuggestion) {
  std::vector<SweepPoint> points;
  io::ConfigError error;
  EXPECT_FALSE(ExpandSweep("", {}, {Param("gait.perod=1,2")}, &points, &error));
  EXPECT_EQ(error.key, "gait.perod");
  EXPECT_THAT(error.message, HasSubstr("did you mean 'gait.period'"));
  EXPECT_TRUE(points.empty());
}

TEST(SweepGrid, BadValueNamesKeyAndPoint) {
  std::vector<SweepPoint> points;
  io::ConfigError error;
  EXPECT_FALSE(ExpandSweep("", {}, {Param("gait.period=1,-1")}, &points, &error));
  EXPECT_EQ(error.key, "gait.period");
  EXPECT_THAT(error.message, HasSubstr("sweep point gait.period=-1"));
  EXPECT_FALSE(
      ExpandSweep("", {}, {Param("controller.decoupler=modified,weird")}, &points, &error));
  EXPECT_EQ(error.key, "controller.decoupler");
}

TEST(SweepGrid, ConfigFileErrorsNameTheFile) {
  TempDir tmp;
  const std::string file = tmp.Path("bad.yaml");
  ASSERT_TRUE(WriteFile(file, "gait:\n  perod: 1\n"));
  std::vector<SweepPoint> points;
  io::ConfigError error;
  EXPECT_FALSE(ExpandSweep(file, {}, {Param("gait.period=1")}, &points, &error));
  EXPECT_EQ(error.file, file);
  EXPECT_EQ(error.line, 2);
  EXPECT_FALSE(
      ExpandSweep(tmp.Path("missing.yaml"), {}, {Param("gait.period=1")}, &points, &error));
  EXPECT_EQ(error.file, tmp.Path("missing.yaml"));
}

TEST(SweepGrid, KeySweptTwiceIsRejected) {
  std::vector<SweepPoint> points;
  io::ConfigError error;
  EXPECT_FALSE(
      ExpandSweep("", {}, {Param("gait.period=1"), Param("gait.period=2")}, &points, &error));
  EXPECT_EQ(error.key, "gait.period");
  EXPECT_THAT(error.message, HasSubstr("swept twice"));
}

TEST(SweepCsv, QuotesValuesWithCommas) {
  SweepPoint point;
  point.values = {"[60,60,60]", "say \"hi\"", "modified"};
  point.summary.status = RunStatus::kSingular;
  point.summary.sup_error = 0.1;
  const std::string csv =
      SweepCsv({Param("a=1"), Param("b=1"), Param("c=1")}, {point}, {"sup_error", "final_error"});
  EXPECT_EQ(csv,
            "a,b,c,status,sup_error,final_error_x,final_error_y,final_error_z\n"
            "\"[60,60,60]\",\"say \"\"hi\"\"\",modified,singular,nan,nan,nan,nan\n");
}

// A run that did not end ok has no tracking metrics (its window is cut short: a sweep sorted
// by sup_error must not put a crash first); its t_end and margins still say how it failed.
TEST(SweepCsv, FailedRowsHaveNoTrackingMetrics) {
  SweepPoint ok, failed;
  ok.values = failed.values = {"1"};
  ok.summary.sup_error = failed.summary.sup_error = 0.25;
  ok.summary.ise = failed.summary.ise = 0.5;
  ok.summary.t_end = 10.0;
  failed.summary.status = RunStatus::kDiverged;
  failed.summary.t_end = 0.75;
  failed.summary.min_decoupling_margin = 0.125;
  const std::string csv = SweepCsv({Param("a=1")}, {ok, failed},
                                   {"sup_error", "ise", "t_end", "min_decoupling_margin"});
  const std::vector<std::string> rows = Lines(csv);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0], "a,status,sup_error,ise,t_end,min_decoupling_margin");
  EXPECT_THAT(rows[1], ::testing::StartsWith("1,ok,0.25,0.5,10,"));
  EXPECT_EQ(rows[2], "1,diverged,nan,nan,0.75,0.125");
}

TEST(SweepCsv, MetricColumnsAndValues) {
  EXPECT_THAT(SweepMetricColumns({"t_end", "final_error"}),
              ElementsAre("t_end", "final_error_x", "final_error_y", "final_error_z"));
  const std::vector<std::string> defaults = DefaultSweepMetrics();
  EXPECT_EQ(std::count(defaults.begin(), defaults.end(), "wall_time_s"), 0);
  EXPECT_EQ(defaults.size() + 1, SweepMetricNames().size());
  RunSummary s;
  s.final_error = Eigen::Vector3d(1, 2, 3);
  s.steps = 7;
  double v = 0;
  ASSERT_TRUE(SweepMetricValue(s, "final_error_y", &v));
  EXPECT_EQ(v, 2.0);
  ASSERT_TRUE(SweepMetricValue(s, "steps", &v));
  EXPECT_EQ(v, 7.0);
  EXPECT_FALSE(SweepMetricValue(s, "final_error", &v));  // a name, not a column
  EXPECT_FALSE(SweepMetricValue(s, "sup_err", &v));
  EXPECT_TRUE(IsSweepMetric("final_error"));
  EXPECT_TRUE(IsSweepMetric("final_error_z"));
  EXPECT_FALSE(IsSweepMetric("sup_err"));
}

TEST(SweepRun, ParallelCsvEqualsSerialByteForByte) {
  const std::vector<SweepParameter> params = {
      Param("gait.type=cat_trot_continuous,cat_trot_instant"), Param("gait.period=0.5:0.5:2"),
      Param("controller.decoupler=conventional,modified")};
  std::vector<SweepPoint> serial, parallel;
  io::ConfigError error;
  ASSERT_TRUE(ExpandSweep("", kShort, params, &serial, &error)) << error.ToString();
  parallel = serial;
  int calls = 0, last_done = 0;
  RunSweep(&serial, 1);
  RunSweep(&parallel, 2, [&](int done, int failed) {
    ++calls;
    EXPECT_GT(done, last_done);  // serialized and increasing
    EXPECT_LE(failed, done);
    last_done = done;
  });
  EXPECT_EQ(calls, 16);
  EXPECT_EQ(last_done, 16);
  const std::string a = SweepCsv(params, serial, DefaultSweepMetrics());
  const std::string b = SweepCsv(params, parallel, DefaultSweepMetrics());
  EXPECT_EQ(a, b);
  EXPECT_EQ(Lines(a).size(), 17u);
  // The runs did happen, and differ between points (so equality is not vacuous).
  EXPECT_EQ(serial[0].summary.t_end, 2.0);
  EXPECT_NE(serial[0].summary.sup_error, serial[1].summary.sup_error);
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Every deterministic field of two summaries, bit for bit (all but wall_time_s).
void ExpectSameSummary(const RunSummary& a, const RunSummary& b) {
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.cause, b.cause);
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.rhs_evaluations, b.rhs_evaluations);
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(SameBits(a.final_error[k], b.final_error[k])) << k;
  const double RunSummary::*fields[] = {&RunSummary::t_end,
                                        &RunSummary::sup_error,
                                        &RunSummary::soft_sup_error,
                                        &RunSummary::ise,
                                        &RunSummary::iae,
                                        &RunSummary::effort,
                                        &RunSummary::min_decoupling_margin,
                                        &RunSummary::max_rotor_speed,
                                        &RunSummary::max_attitude,
                                        &RunSummary::max_tilt_rate,
                                        &RunSummary::rotor_saturation_time,
                                        &RunSummary::max_rotor_acceleration};
  for (const auto f : fields) EXPECT_TRUE(SameBits(a.*f, b.*f)) << a.*f << " vs " << b.*f;
}

// A sweep of plant.* keys under rk4 flies its points in lockstep batches (their wall_time_s
// is zero: a lane has no time of its own), each point's summary that of its own run bit for
// bit (tolerance zero, as core.Batched.*): against the same sweep run point by point
// (Simulate), 1 and 2 threads, an odd count of points (a half-empty batch) and a plant that
// fails mid-run next to one that flies on. A sweep of another key, or with lockstep off,
// runs point by point.
TEST(SweepRun, PlantSweepsInLockstepAreEachPointsOwnRun) {
  // Rotor acceleration limits that engage; at 700 rad/s^2 the run diverges at 0.66 s.
  const std::vector<SweepParameter> params = {
      Param("plant.rotor.max_acceleration=2000,1000,700,1500,3000")};
  std::vector<std::string> overrides = kShort;
  overrides.push_back("sim.integrator=rk4");
  overrides.push_back("reference.type=line");
  overrides.push_back("gait.type=cat_trot_continuous");
  overrides.push_back("plant.mass=0.45");
  std::vector<SweepPoint> by_point;
  io::ConfigError error;
  ASSERT_TRUE(ExpandSweep("", overrides, params, &by_point, &error)) << error.ToString();
  ASSERT_EQ(by_point.size(), 5u);
  RunSweep(&by_point, 1, nullptr, nullptr, /*lockstep=*/false);
  int failed_mid_run = 0;
  for (const SweepPoint& p : by_point) {
    EXPECT_GT(p.summary.wall_time_s, 0.0);
    failed_mid_run += p.summary.status != RunStatus::kOk && p.summary.t_end > 0.0;
  }
  EXPECT_EQ(failed_mid_run, 1);
  for (int jobs : {1, 2}) {
    std::vector<SweepPoint> lockstep = by_point;
    RunSweep(&lockstep, jobs);
    for (size_t i = 0; i < lockstep.size(); ++i) {
      SCOPED_TRACE("point " + std::to_string(i) + ", jobs " + std::to_string(jobs));
      EXPECT_EQ(lockstep[i].summary.wall_time_s, 0.0);
      ExpectSameSummary(lockstep[i].summary, by_point[i].summary);
    }
  }
  std::vector<SweepPoint> periods;
  ASSERT_TRUE(ExpandSweep("", overrides, {Param("gait.period=1,2")}, &periods, &error));
  RunSweep(&periods, 1);
  for (const SweepPoint& p : periods) EXPECT_GT(p.summary.wall_time_s, 0.0);
}

TEST(SweepRun, FailedPointsAreRows) {
  // The paper's printed K_P2 with its K_P1 and K_P3 violates (38) and diverges at 0.44 s;
  // the default K_P2 = 1200 with the same K_P1, K_P3 satisfies it.
  const std::vector<SweepParameter> params = {
      Param("controller.attitude.k2=[1200,1200,1200],[10,10,1]")};
  std::vector<std::string> overrides = kShort;
  overrides.push_back("controller.attitude.k1=[1,1,1]");
  overrides.push_back("controller.attitude.k3=[50,50,1]");
  std::vector<SweepPoint> points;
  io::ConfigError error;
  ASSERT_TRUE(ExpandSweep("", overrides, params, &points, &error)) << error.ToString();
  int last_failed = -1;
  RunSweep(&points, 2, [&](int, int failed) { last_failed = failed; });
  EXPECT_EQ(last_failed, 1);
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points[0].summary.status, RunStatus::kOk);
  EXPECT_EQ(points[1].summary.status, RunStatus::kDiverged);
  const std::vector<std::string> lines = Lines(SweepCsv(params, points, {"t_end"}));
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0], "controller.attitude.k2,status,t_end");
  EXPECT_EQ(lines[1], "\"[1200,1200,1200]\",ok,2");
  EXPECT_THAT(lines[2], ::testing::StartsWith("\"[10,10,1]\",diverged,0.4"));
}

TEST(SweepPlot, DrawsOkPointsAndCleansUp) {
  if (io::FindGnuplot().empty()) GTEST_SKIP() << "gnuplot not installed";
  TempDir tmp;
  const std::vector<SweepParameter> params = {Param("controller.decoupler=conventional,modified"),
                                              Param("gait.rho=0,0.5")};
  std::vector<SweepPoint> points(4);
  for (int i = 0; i < 4; ++i) {
    points[i].values = {params[0].values[i / 2], params[1].values[i % 2]};
    points[i].summary.sup_error = 0.1 * i;
  }
  points[3].summary.status = RunStatus::kDiverged;
  std::string note;
  EXPECT_EQ(WriteSweepPlot(tmp.path(), params, points, "sup_error", &note),
            io::PlotStatus::kWritten)
      << note;
  EXPECT_EQ(tiltopt::testing::ReadFile(tmp.Path("sup_error.png")).substr(1, 3), "PNG");
  int entries = 0;
  for (const auto& e : std::filesystem::directory_iterator(tmp.path())) {
    ++entries;
    EXPECT_EQ(e.path().filename(), "sup_error.png");  // data and script removed
  }
  EXPECT_EQ(entries, 1);
  // Nothing to draw when no point is ok: a failure (a warning for the command), no file.
  for (SweepPoint& p : points) p.summary.status = RunStatus::kSingular;
  EXPECT_EQ(WriteSweepPlot(tmp.path(), params, points, "ise", &note), io::PlotStatus::kFailed);
  EXPECT_THAT(note, HasSubstr("no ok point"));
  EXPECT_FALSE(std::filesystem::exists(tmp.Path("ise.png")));
}

}  // namespace
}  // namespace tiltopt::study
