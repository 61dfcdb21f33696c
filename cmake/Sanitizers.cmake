# AddressSanitizer and UndefinedBehaviorSanitizer for every target of the build, our code and
# the tests alike (the suite runs under them in CI, .ci/run, in its own build folder):
#   cmake -S . -B build-asan -DTILTOPT_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug \
#         -DCMAKE_CXX_FLAGS_DEBUG="-O2 -g1" -DTILTOPT_BUILD_BENCHMARKS=OFF
# UBSan halts on the first finding (-fno-sanitize-recover=all), so a finding fails the test
# that hit it instead of printing a line nobody reads. Included before any target is defined,
# so the flags reach every target in every folder.
option(TILTOPT_SANITIZE "Build everything with -fsanitize=address,undefined" OFF)
if(TILTOPT_SANITIZE)
  set(TILTOPT_SANITIZE_FLAGS "-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer")
  string(APPEND CMAKE_CXX_FLAGS " ${TILTOPT_SANITIZE_FLAGS}")
  string(APPEND CMAKE_EXE_LINKER_FLAGS " ${TILTOPT_SANITIZE_FLAGS}")
  string(APPEND CMAKE_SHARED_LINKER_FLAGS " ${TILTOPT_SANITIZE_FLAGS}")
endif()

# libFuzzer targets (fuzz/, clang only): every library is instrumented for coverage so the
# fuzzer sees the loaders' branches; fuzz/CMakeLists.txt links the fuzzer's main.
option(TILTOPT_BUILD_FUZZERS "Build the libFuzzer targets of the loaders (clang)" OFF)
if(TILTOPT_BUILD_FUZZERS)
  string(APPEND CMAKE_CXX_FLAGS " -fsanitize=fuzzer-no-link")
endif()
