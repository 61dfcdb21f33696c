// End-to-end tests of `tiltopt check`.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "support/test_util.h"

namespace tiltopt {
namespace {

using ::testing::HasSubstr;
using tiltopt::testing::CommandResult;
using tiltopt::testing::Describe;
using tiltopt::testing::kPaperGains;
using tiltopt::testing::RunCommand;
using tiltopt::testing::ShellQuote;
using tiltopt::testing::TempDir;
using tiltopt::testing::Tiltopt;
using tiltopt::testing::WriteFile;

// The last non-empty line of `text`.
std::string LastLine(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  const size_t nl = t.rfind('\n');
  return nl == std::string::npos ? t : t.substr(nl + 1);
}

TEST(Check, DefaultConfigHolds) {
  TempDir tmp;
  const CommandResult r = Tiltopt("check", tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_EQ(LastLine(r.out), "all conditions hold");
  EXPECT_THAT(r.out, HasSubstr("(20)"));
  for (const char* axis : {"roll", "pitch", "yaw", "altitude", "x", "y"}) {
    EXPECT_THAT(r.out, HasSubstr(std::string("\n") + axis + " ")) << axis;
  }
  EXPECT_THAT(r.out, HasSubstr("s^3 + 60 s^2 + 1200 s + 8000"));
  EXPECT_THAT(r.out, HasSubstr("PASS"));
  EXPECT_FALSE(std::filesystem::exists(tmp.Path("results"))) << "check writes nothing";
}

// The conditions are the controller's model's: a plant that differs (here a heavier vehicle
// and slow servos) changes nothing in them, and the output says it is not judged.
TEST(Check, JudgesTheControllersModelNotThePlant) {
  TempDir tmp;
  const CommandResult plain = Tiltopt("check --json", tmp.path());
  const CommandResult mismatched =
      Tiltopt("check --json --set plant.mass=0.6 --set plant.servo.time_constant=0.05", tmp.path());
  ASSERT_EQ(mismatched.exit_code, 0) << Describe(mismatched);
  const nlohmann::json a = nlohmann::json::parse(plain.out, nullptr, false);
  const nlohmann::json b = nlohmann::json::parse(mismatched.out, nullptr, false);
  ASSERT_FALSE(a.is_discarded() || b.is_discarded());
  EXPECT_EQ(a["axes"], b["axes"]);
  EXPECT_EQ(a["invertibility"], b["invertibility"]);
  EXPECT_EQ(b["model"], "controller (vehicle.*)");
  EXPECT_FALSE(a["plant_differs"].get<bool>());
  EXPECT_TRUE(b["plant_differs"].get<bool>());
  const CommandResult text = Tiltopt("check --set plant.mass=0.6", tmp.path());
  EXPECT_THAT(text.out, HasSubstr("judged on the controller's model (vehicle.*); the plant:"));
}

TEST(Check, PaperGainsFailCondition38OnRoll) {
  TempDir tmp;
  const CommandResult r = Tiltopt(std::string("check ") + kPaperGains, tmp.path());
  EXPECT_EQ(r.exit_code, 1) << Describe(r);
  const std::string last = LastLine(r.out);
  EXPECT_THAT(last, HasSubstr("FAILED: "));
  EXPECT_THAT(last, HasSubstr("(38)"));
  EXPECT_THAT(last, HasSubstr("on roll"));
  EXPECT_THAT(r.out, HasSubstr("FAIL\n"));
}

TEST(Check, JsonParses) {
  TempDir tmp;
  const CommandResult r = Tiltopt("check --json", tmp.path());
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  const nlohmann::json j = nlohmann::json::parse(r.out, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << r.out;
  EXPECT_EQ(j["all_hold"], true);
  EXPECT_TRUE(j["invertibility"]["holds"].get<bool>());
  EXPECT_TRUE(j["invertibility"]["min_abs_value"].is_number());
  ASSERT_EQ(j["axes"].size(), 6u);
  EXPECT_EQ(j["axes"][0]["axis"], "roll");
  EXPECT_EQ(j["axes"][0]["poles"].size(), 3u);
  EXPECT_TRUE(j["failed"].empty());
}

TEST(Check, JsonReportsFailures) {
  TempDir tmp;
  const CommandResult r = Tiltopt(std::string("check --json ") + kPaperGains, tmp.path());
  EXPECT_EQ(r.exit_code, 1) << Describe(r);
  const nlohmann::json j = nlohmann::json::parse(r.out, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << r.out;
  EXPECT_EQ(j["all_hold"], false);
  ASSERT_FALSE(j["failed"].empty());
  bool roll38 = false;
  for (const auto& f : j["failed"]) {
    const std::string s = f.get<std::string>();
    roll38 =
        roll38 || (s.find("(38)") != std::string::npos && s.find("on roll") != std::string::npos);
  }
  EXPECT_TRUE(roll38) << j["failed"];
}

TEST(Check, BadConfigExits2) {
  TempDir tmp;
  ASSERT_TRUE(WriteFile(tmp.Path("bad.yaml"), "controller:\n  atitude: {}\n"));
  const CommandResult r = Tiltopt("check bad.yaml", tmp.path());
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_THAT(r.err, HasSubstr("bad.yaml:2"));
  EXPECT_TRUE(r.out.empty());
  const CommandResult s = Tiltopt("check --set sim.durration=1", tmp.path());
  EXPECT_EQ(s.exit_code, 2) << Describe(s);
}

}  // namespace
}  // namespace tiltopt
