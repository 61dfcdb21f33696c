// Unit tests of the result writers behind `tiltopt simulate` (tiltopt/io/results.h).
#include "tiltopt/io/results.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <limits>
#include <new>
#include <nlohmann/json.hpp>

#include "support/test_util.h"

namespace tiltopt::io {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using tiltopt::testing::ReadFile;
using tiltopt::testing::TempDir;
using tiltopt::testing::WriteFile;

TEST(Results, NonFiniteSummaryValuesAreNull) {
  RunSummary s;
  s.status = RunStatus::kDiverged;
  s.cause = "attitude bound";
  s.ise = std::numeric_limits<double>::quiet_NaN();
  s.final_error = Eigen::Vector3d(1.0, std::numeric_limits<double>::infinity(), -2.0);
  const nlohmann::json j = nlohmann::json::parse(SummaryToJson(s));
  EXPECT_EQ(j["status"], "diverged");
  EXPECT_TRUE(j["ise"].is_null());
  EXPECT_TRUE(j["final_error"][1].is_null());
  EXPECT_EQ(j["final_error"][2], -2.0);
  EXPECT_EQ(j["units"]["ise"], "m^2 s");
}

// Every field of RunSummary set to its own value: summary.json and SummaryMetricValue (the
// sweep's columns and the sensitivity report's metrics) give each back by its name, the
// counts as integers, final_error as the vector in the file and its norm by name.
TEST(Results, EveryMetricByNameInTheFileAndByValue) {
  RunSummary s;
  s.t_end = 1.5;
  s.final_error = Eigen::Vector3d(3.0, -4.0, 12.0);  // norm 13
  s.sup_error = 2.5, s.soft_sup_error = 2.75, s.ise = 3.5, s.iae = 4.5, s.effort = 5.5;
  s.min_decoupling_margin = 0.25, s.max_rotor_speed = 600.5, s.max_attitude = 0.125;
  s.max_tilt_rate = 1.75, s.rotor_saturation_time = 0.375, s.max_rotor_acceleration = 9.5;
  s.wall_time_s = 0.0625, s.rhs_evaluations = 80001, s.steps = 20000, s.rejected_steps = 7;
  const std::pair<const char*, double> expected[] = {{"t_end", 1.5},
                                                     {"final_error", 13.0},
                                                     {"final_error_x", 3.0},
                                                     {"final_error_y", -4.0},
                                                     {"final_error_z", 12.0},
                                                     {"sup_error", 2.5},
                                                     {"soft_sup_error", 2.75},
                                                     {"ise", 3.5},
                                                     {"iae", 4.5},
                                                     {"effort", 5.5},
                                                     {"min_decoupling_margin", 0.25},
                                                     {"max_rotor_speed", 600.5},
                                                     {"max_attitude", 0.125},
                                                     {"max_tilt_rate", 1.75},
                                                     {"rotor_saturation_time", 0.375},
                                                     {"max_rotor_acceleration", 9.5},
                                                     {"wall_time_s", 0.0625},
                                                     {"rhs_evaluations", 80001},
                                                     {"steps", 20000},
                                                     {"rejected_steps", 7}};
  const nlohmann::json j = nlohmann::json::parse(SummaryToJson(s));
  for (const auto& [name, value] : expected) {
    double got = -1.0;
    EXPECT_TRUE(SummaryMetricValue(s, name, &got)) << name;
    EXPECT_EQ(got, value) << name;
    if (std::string(name).rfind("final_error", 0) != 0) {
      EXPECT_EQ(j[name], value) << name;
    }
  }
  EXPECT_EQ(j["final_error"], nlohmann::json::array({3.0, -4.0, 12.0}));
  for (const char* count : {"rhs_evaluations", "steps", "rejected_steps"}) {
    EXPECT_TRUE(j[count].is_number_integer()) << count;
  }
  EXPECT_EQ(SummaryMetricNames().size(), 17u);  // the 20 names above less final_error's 3
  double unused;
  EXPECT_FALSE(SummaryMetricValue(s, "sup_err", &unused));
  EXPECT_FALSE(SummaryMetricValue(s, "final_error_w", &unused));
}

TEST(Results, PrepareOutputDirPolicy) {
  TempDir tmp;
  std::string error;
  EXPECT_EQ(PrepareOutputDir(tmp.Path("a/b"), false, &error), OutputDirStatus::kReady);
  EXPECT_TRUE(fs::is_directory(tmp.Path("a/b")));
  ASSERT_TRUE(WriteFile(tmp.Path("a/b/config.yaml"), "x"));
  EXPECT_EQ(PrepareOutputDir(tmp.Path("a/b"), false, &error), OutputDirStatus::kRefused);
  EXPECT_THAT(error, HasSubstr("pass --force to overwrite"));
  EXPECT_EQ(PrepareOutputDir(tmp.Path("a/b"), true, &error), OutputDirStatus::kReady);
}

TEST(Results, WriteFileAtomicLeavesNoTemporary) {
  TempDir tmp;
  std::string error;
  ASSERT_TRUE(WriteFileAtomic(tmp.Path("f.txt"), "hello", &error)) << error;
  EXPECT_EQ(ReadFile(tmp.Path("f.txt")), "hello");
  EXPECT_FALSE(fs::exists(TempPathFor(tmp.Path("f.txt"))));
  EXPECT_FALSE(WriteFileAtomic(tmp.Path("missing/f.txt"), "x", &error));
  EXPECT_THAT(error, HasSubstr("missing/f.txt"));
}

TEST(Results, UncommittedTrajectoryIsRemoved) {
  TempDir tmp;
  std::string error;
  std::string temp;
  {
    TrajectoryWriter w;
    ASSERT_TRUE(w.Open(tmp.path(), &error)) << error;
    TrajectorySample sample;
    sample.t = 0.5;
    w.Append(sample);
    temp = w.temp_path();
    EXPECT_TRUE(fs::exists(temp));
    EXPECT_FALSE(fs::exists(tmp.Path("trajectory.csv"))) << "nothing under the final name";
  }
  EXPECT_FALSE(fs::exists(temp));
  EXPECT_FALSE(fs::exists(tmp.Path("trajectory.csv")));

  TrajectoryWriter w;
  ASSERT_TRUE(w.Open(tmp.path(), &error));
  TrajectorySample sample;
  sample.position.setConstant(1.0);
  sample.velocity.setZero();
  sample.attitude.setZero();
  sample.omega_B.setZero();
  sample.rotor_speed.setConstant(300.0);
  sample.tilt.setZero();
  sample.tilt_command.setConstant(0.5);
  sample.reference.setZero();
  sample.error.setConstant(-1.0);
  sample.attitude_reference.setZero();
  sample.t = 0.25;
  w.Append(sample);
  ASSERT_TRUE(w.Commit(&error)) << error;
  EXPECT_EQ(w.rows(), 1);
  EXPECT_EQ(ReadFile(tmp.Path("trajectory.csv")),
            TrajectoryCsvHeader() +
                "\n0.25,1,1,1,0,0,0,0,0,0,0,0,0,300,300,300,300,0,0,0,0,0,0,0,-1,-1,-1,0,0,0,"
                "0.5,0.5,0.5,0.5\n");
}

// A sample filled only in part (as the first block of UncommittedTrajectoryIsRemoved does)
// must write zeros in the columns nobody set, not what the memory held before: Eigen's
// vectors are not initialized by their default constructor, and trajectory rows once showed
// alpha_cmd = 1e-322. The sample is constructed on memory filled with a known byte pattern,
// so a field left uninitialized reads as that pattern (a nonzero double), not as a lucky 0.
TEST(Results, DefaultTrajectorySampleIsZeroInEveryColumn) {
  alignas(TrajectorySample) unsigned char storage[sizeof(TrajectorySample)];
  volatile unsigned char* fill = storage;  // volatile: the fill cannot be optimized away
  for (size_t i = 0; i < sizeof storage; ++i) fill[i] = 0x5A;
  const TrajectorySample* sample = new (storage) TrajectorySample;
  const std::array<double, kTrajectoryColumns> row = TrajectoryRow(*sample);
  for (int i = 0; i < kTrajectoryColumns; ++i) EXPECT_EQ(row[i], 0.0) << "column " << i;
  sample->~TrajectorySample();
}

TEST(Results, Formatting) {
  EXPECT_EQ(FormatPolynomial((Eigen::VectorXd(4) << 1, 60, 1200, 8000).finished()),
            "s^3 + 60 s^2 + 1200 s + 8000");
  EXPECT_EQ(FormatPolynomial((Eigen::VectorXd(3) << 1, -1, 0.5).finished()), "s^2 - 1 s + 0.5");
  EXPECT_EQ(FormatPoles({{-20, 0}, {-0.5, 0.8660254}, {-0.5, -0.8660254}}),
            "-20, -0.5\u00b10.866i");
  EXPECT_EQ(FormatPole({-0.5, -0.8660254}), "-0.5-0.866i");
  // Rounding noise of a triple root and of a pole pair on the imaginary axis.
  EXPECT_EQ(FormatPoles({{-20.00007, 0}, {-19.99996, 6.6e-5}, {-19.99996, -6.6e-5}}),
            "-20, -20, -20");
  EXPECT_EQ(FormatPoles({{-5.5e-16, 1}, {-5.5e-16, -1}, {-1, 0}}), "0\u00b11i, -1");
}

}  // namespace
}  // namespace tiltopt::io
