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
  # The one file that instantiates the ceres::Jet simulation, without use-after-scope
  # poisoning: GCC leaves the Jet operators out of line under ASan, and marking every Jet
  # temporary of their frames in and out of scope made a 3-evaluation optimize 3.9 times
  # slower (84.9 s against 21.6 s CPU, same best.yaml). Redzones, heap and every other check
  # stay; the rest of the code keeps use-after-scope detection.
  set_source_files_properties(src/opt/tiltrotor_problem.cc PROPERTIES
                              COMPILE_OPTIONS -fno-sanitize-address-use-after-scope)
endif()

# libFuzzer targets (fuzz/, clang only): every library is instrumented for coverage so the
# fuzzer sees the loaders' branches; fuzz/CMakeLists.txt links the fuzzer's main.
option(TILTOPT_BUILD_FUZZERS "Build the libFuzzer targets of the loaders (clang)" OFF)
if(TILTOPT_BUILD_FUZZERS)
  string(APPEND CMAKE_CXX_FLAGS " -fsanitize=fuzzer-no-link")
endif()
