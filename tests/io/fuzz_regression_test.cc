// The loader promises of tests/support/loader_fuzz.h on every input checked in under
// tests/fuzz/ (inputs the fuzzers once broke a promise with, and hand-written ones for the
// corners issue 8 found: aliases under --set, duplicate keys with --set, huge indices), so a
// fixed loader bug stays fixed in the ordinary suite and under the sanitizers.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "support/loader_fuzz.h"
#include "support/test_util.h"

namespace tiltopt::testing {
namespace {

namespace fs = std::filesystem;

std::vector<fs::path> Inputs(const char* kind) {
  std::vector<fs::path> out;
  for (const auto& entry :
       fs::directory_iterator(fs::path(TILTOPT_SOURCE_DIR) / "tests/fuzz" / kind)) {
    if (entry.is_regular_file()) out.push_back(entry.path());
  }
  return out;
}

TEST(FuzzRegression, ConfigLoaderKeepsItsPromisesOnEveryCheckedInInput) {
  const std::vector<fs::path> inputs = Inputs("config");
  ASSERT_FALSE(inputs.empty());
  for (const fs::path& p : inputs) EXPECT_EQ(CheckConfigLoader(ReadFile(p.string())), "") << p;
}

TEST(FuzzRegression, ProblemLoaderKeepsItsPromisesOnEveryCheckedInInput) {
  const std::vector<fs::path> inputs = Inputs("problem");
  ASSERT_FALSE(inputs.empty());
  const std::string problems = std::string(TILTOPT_SOURCE_DIR) + "/problems";
  for (const fs::path& p : inputs) {
    EXPECT_EQ(CheckProblemLoader(ReadFile(p.string()), problems), "") << p;
  }
}

}  // namespace
}  // namespace tiltopt::testing
