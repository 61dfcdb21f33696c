// libFuzzer target: the strict problem loader (promises in tests/support/loader_fuzz.h), with
// a relative base: resolved against problems/, as the shipped problems expect.
#include <cstdio>
#include <cstdlib>

#include "support/loader_fuzz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string broken = tiltopt::testing::CheckProblemLoader(
      std::string(reinterpret_cast<const char*>(data), size), TILTOPT_SOURCE_DIR "/problems");
  if (!broken.empty()) {
    std::fprintf(stderr, "problem loader: %s\n", broken.c_str());
    std::abort();
  }
  return 0;
}
