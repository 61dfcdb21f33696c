// libFuzzer target: the strict config loader (promises in tests/support/loader_fuzz.h).
#include <cstdio>
#include <cstdlib>

#include "support/loader_fuzz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string broken =
      tiltopt::testing::CheckConfigLoader(std::string(reinterpret_cast<const char*>(data), size));
  if (!broken.empty()) {
    std::fprintf(stderr, "config loader: %s\n", broken.c_str());
    std::abort();
  }
  return 0;
}
