# libFuzzer targets for the two strict loaders (YAML text in; an error is fine, a crash, a
# sanitizer finding, a hang or an exception escaping the loader is not). Clang only:
#   cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DTILTOPT_BUILD_FUZZERS=ON \
#         -DTILTOPT_SANITIZE=ON -DTILTOPT_BUILD_TESTS=OFF -DTILTOPT_BUILD_BENCHMARKS=OFF
#   cmake --build build-fuzz --target fuzz_config fuzz_problem
#   build-fuzz/fuzz/fuzz_config -max_total_time=60 corpus-dir configs/
# Every library of the build is instrumented for coverage (fuzzer-no-link, set in the top
# CMakeLists before any target); only the fuzz targets link libFuzzer's main.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "TILTOPT_BUILD_FUZZERS needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()
foreach(name config problem)
  add_executable(fuzz_${name} fuzz_${name}.cc)
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # support/
  target_link_libraries(fuzz_${name} PRIVATE tiltopt_io tiltopt_warnings)
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endforeach()
target_compile_definitions(fuzz_problem PRIVATE TILTOPT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
