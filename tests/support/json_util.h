// Reading a command's JSON output in tests.
#pragma once

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "support/test_util.h"

namespace tiltopt::testing {

// The JSON document in `path`; a test failure, and a null value, if the file is missing,
// empty or not JSON (so that a test reads on to its own expectations instead of throwing).
inline nlohmann::json ReadJson(const std::string& path) {
  const std::string text = ReadFile(path);
  EXPECT_FALSE(text.empty()) << path << " is missing or empty";
  if (text.empty()) return nlohmann::json();
  nlohmann::json json = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(json.is_discarded()) << path << " is not JSON";
  return json.is_discarded() ? nlohmann::json() : json;
}

}  // namespace tiltopt::testing
