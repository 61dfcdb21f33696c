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
  EXPECT_EQ(FormatPolynomial(Eigen::Vector4d(1, 60, 1200, 8000)), "s^3 + 60 s^2 + 1200 s + 8000");
  EXPECT_EQ(FormatPolynomial(Eigen::Vector3d(1, -1, 0.5)), "s^2 - 1 s + 0.5");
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
