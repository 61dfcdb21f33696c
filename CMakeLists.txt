cmake_minimum_required(VERSION 3.22)
project(tiltopt VERSION 0.2.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# Opt-in native SIMD (README "Speed", "The native-SIMD build"): -march for tiltopt's own
# targets, e.g. -DTILTOPT_ARCH=x86-64-v3 (AVX2). Empty (the default): plain x86-64 (SSE2),
# as Debian builds libceres and Ipopt. Two consequences, both handled here:
# - Eigen's ABI. With AVX Eigen aligns fixed-size objects (Vector4d, a Jet's derivative
#   vector) to 32 bytes and heap blocks by its own allocator, libceres is built for 16:
#   pinned to 16, every Eigen object has the portable build's layout and allocation, whatever
#   crosses into a library built without AVX (Eigen still uses AVX, by unaligned loads).
# - Bit-for-bit batches (core.Batched.*): a batched lane must round as the double run does.
#   With FMA it did not: with -ffp-contract=off (no contraction by GCC) and lanes.h also
#   fusing where Eigen's pmadd fuses, the modified decoupler's batches still differed from
#   their unbatched runs by a few ulps (cause not located). Without FMA they are exact.
# And with GCC, whole 32-byte loads and stores: its generic tuning splits an unaligned one
# into two 16-byte halves (the Lanes vectors are 16-aligned, as the pin above keeps every
# Eigen object), and a 32-byte load of a value just stored in halves stalls on store
# forwarding (bench_batched on 2026-12-22, docs/speed.md: Lanes<16> 1.12 of one by one with
# the split, 0.79 without, 20 minutes apart at load 3).
set(TILTOPT_ARCH "" CACHE STRING "-march value for tiltopt's targets (empty: the compiler's default)")
if(TILTOPT_ARCH)
  add_compile_options(-march=${TILTOPT_ARCH} -mno-fma)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    add_compile_options(-mno-avx256-split-unaligned-load -mno-avx256-split-unaligned-store)
  endif()
  add_compile_definitions(EIGEN_MAX_ALIGN_BYTES=16)
  message(STATUS "tiltopt: -march=${TILTOPT_ARCH} -mno-fma, EIGEN_MAX_ALIGN_BYTES=16")
endif()

option(TILTOPT_BUILD_TESTS "Build the GoogleTest suite" ON)
option(TILTOPT_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
include(cmake/Sanitizers.cmake)  # TILTOPT_SANITIZE, TILTOPT_BUILD_FUZZERS

# Warnings for our own targets only (never for third-party headers, included as SYSTEM).
add_library(tiltopt_warnings INTERFACE)
target_compile_options(tiltopt_warnings INTERFACE -Wall -Wextra)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp 0.7 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
if(TARGET yaml-cpp::yaml-cpp)
  set(TILTOPT_YAML yaml-cpp::yaml-cpp)
else()
  set(TILTOPT_YAML yaml-cpp)
endif()

# ---- core: Eigen only (model, gaits, controller, references, integrator, metrics, conditions)
file(GLOB TILTOPT_CORE_SRC CONFIGURE_DEPENDS src/core/*.cc)
add_library(tiltopt_core STATIC ${TILTOPT_CORE_SRC})
target_include_directories(tiltopt_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                              $<INSTALL_INTERFACE:include>)
target_link_libraries(tiltopt_core PUBLIC Eigen3::Eigen PRIVATE tiltopt_warnings)

# ---- the hand-written reference loop behind the speed ratios (bench/), also used by tests/bench
add_library(tiltopt_reference_loop STATIC bench/reference_loop.cc)
target_include_directories(tiltopt_reference_loop PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bench)
target_link_libraries(tiltopt_reference_loop PUBLIC tiltopt_core PRIVATE tiltopt_warnings)

find_package(NLopt 2.7 REQUIRED CONFIG HINTS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/nlopt_cxx)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt>=3.11)
find_package(Ceres 2.1 REQUIRED)

# ---- opt: solver-independent problems. Public headers are Eigen only; the tilt-rotor
# problem pushes ceres::Jet through the simulation inside src/opt (Ceres linked PRIVATE).
file(GLOB TILTOPT_OPT_SRC CONFIGURE_DEPENDS src/opt/*.cc)
add_library(tiltopt_opt STATIC ${TILTOPT_OPT_SRC})
target_link_libraries(tiltopt_opt PUBLIC tiltopt_core PRIVATE Ceres::ceres tiltopt_warnings)
# GCC's default inlining limits leave ceres::Jet's arithmetic (Eigen expressions on the
# derivative vector) as out-of-line calls inside the long templated closed loop: a quarter
# of a Jet<double, 4> run was one such call. Raised for the files that instantiate the closed
# loop: on Jets here, on double in core's simulate.cc (callgrind, 100 s line flight,
# continuous cat trot, dopri5: Jet<4> 788M -> 389M instructions, Jet<16> 3262M -> 1375M;
# double 79M -> 75M), and on Lanes in core's plant_batch.cc (the lockstep batches; 16
# plants, 10 s, 4 x Lanes<4>: 191M -> 163M instructions). And no "large function" limit: a
# function past large-function-insns (2700 by default) may grow by large-function-growth
# only, and a Jet run's step loop is past it, so that a little more code in it (the stage
# sums of integrator.h's Advance) left its Jet<16> sums out of line again (rk4, 100 s line
# flight: 1074M -> 1152M instructions; with the limit at 100000, 996M). Not in the
# sanitizer build: with ASan's instrumentation, limits like these had tiltrotor_problem.cc's
# compile past 6 GB and 16 CPU minutes, unfinished.
set(TILTOPT_INLINE_OPTIONS "")
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND NOT TILTOPT_SANITIZE)
  set(TILTOPT_INLINE_OPTIONS --param=max-inline-insns-single=2000
      --param=max-inline-insns-auto=500 --param=inline-unit-growth=500
      --param=large-function-growth=2000 --param=large-function-insns=100000
      --param=large-stack-frame-growth=2000)
  set_source_files_properties(src/opt/tiltrotor_problem.cc src/core/simulate.cc
                              src/core/plant_batch.cc PROPERTIES
                              COMPILE_OPTIONS "${TILTOPT_INLINE_OPTIONS}")
endif()

# ---- io: formats only (YAML config and problem files, result files, CSV, plots); yaml-cpp
# and json kept out of the public headers. Above opt: it reads and writes opt's problems.
file(GLOB TILTOPT_IO_SRC CONFIGURE_DEPENDS src/io/*.cc)
add_library(tiltopt_io STATIC ${TILTOPT_IO_SRC})
target_link_libraries(tiltopt_io PUBLIC tiltopt_core tiltopt_opt
                      PRIVATE ${TILTOPT_YAML} nlohmann_json::nlohmann_json tiltopt_warnings)
target_compile_definitions(tiltopt_io PRIVATE TILTOPT_VERSION="${PROJECT_VERSION}")

# ---- study: the analyses (sweep, reproduce, sensitivity), batches of independent runs
file(GLOB TILTOPT_STUDY_SRC CONFIGURE_DEPENDS src/study/*.cc)
add_library(tiltopt_study STATIC ${TILTOPT_STUDY_SRC})
target_link_libraries(tiltopt_study PUBLIC tiltopt_io tiltopt_opt tiltopt_core
                      PRIVATE tiltopt_warnings)
# MPI (optional): the batch engine's Distributor across processes (src/study/mpi_session.cc).
option(TILTOPT_WITH_MPI "Share batches across MPI ranks when MPI is found" ON)
if(TILTOPT_WITH_MPI)
  find_package(MPI COMPONENTS CXX)
endif()
if(MPI_CXX_FOUND)
  target_link_libraries(tiltopt_study PRIVATE MPI::MPI_CXX)
  target_compile_definitions(tiltopt_study PRIVATE TILTOPT_HAVE_MPI=1)
  message(STATUS "tiltopt: MPI found (${MPI_CXX_LIBRARY_VERSION_STRING}): sweep, reproduce, "
                 "sensitivity and optimize run under mpirun")
else()
  message(STATUS "tiltopt: MPI not found: one process per run (threads only)")
endif()

# ---- solver back-ends, each its own target, the solver library linked PRIVATE
foreach(backend nlopt ipopt ceres)
  file(GLOB backend_src CONFIGURE_DEPENDS src/solvers/${backend}_*.cc)
  if(backend_src)
    add_library(tiltopt_${backend} STATIC ${backend_src})
    target_link_libraries(tiltopt_${backend} PUBLIC tiltopt_opt PRIVATE tiltopt_warnings)
  endif()
endforeach()
if(TARGET tiltopt_nlopt)
  target_link_libraries(tiltopt_nlopt PRIVATE ${NLOPT_LIBRARIES})
  target_include_directories(tiltopt_nlopt SYSTEM PRIVATE ${NLOPT_INCLUDE_DIRS})
endif()
if(TARGET tiltopt_ipopt)
  target_link_libraries(tiltopt_ipopt PRIVATE PkgConfig::IPOPT)
endif()
if(TARGET tiltopt_ceres)
  target_link_libraries(tiltopt_ceres PRIVATE Ceres::ceres)
endif()
# Every back-end by name (solvers::MakeSolver, SolverCatalog), for the command and Python.
add_library(tiltopt_solvers STATIC src/solvers/registry.cc)
target_link_libraries(tiltopt_solvers PUBLIC tiltopt_nlopt tiltopt_ipopt tiltopt_ceres
                      PRIVATE tiltopt_warnings)

# ---- the command
file(GLOB TILTOPT_CLI_SRC CONFIGURE_DEPENDS src/cli/*.cc)
add_executable(tiltopt ${TILTOPT_CLI_SRC})
target_link_libraries(tiltopt PRIVATE tiltopt_study tiltopt_io CLI11::CLI11 tiltopt_warnings)
target_link_libraries(tiltopt PRIVATE tiltopt_solvers)

# ---- the Python module `tiltopt` (pybind11, against Debian's /usr/bin/python3)
option(TILTOPT_BUILD_PYTHON "Build the Python module tiltopt" ON)
if(TILTOPT_BUILD_PYTHON)
  add_subdirectory(python)
endif()

# ---- cmake --install: headers, libraries, the program, the tiltopt CMake package
include(cmake/Install.cmake)

if(TILTOPT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # Shared test utilities (never part of the public headers).
  file(GLOB TILTOPT_TEST_SUPPORT_SRC CONFIGURE_DEPENDS tests/support/*.cc)
  list(REMOVE_ITEM TILTOPT_TEST_SUPPORT_SRC ${CMAKE_CURRENT_SOURCE_DIR}/tests/support/test_support_anchor.cc)
  add_library(tiltopt_test_support STATIC ${TILTOPT_TEST_SUPPORT_SRC}
              ${CMAKE_CURRENT_SOURCE_DIR}/tests/support/test_support_anchor.cc)
  target_include_directories(tiltopt_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  target_link_libraries(tiltopt_test_support PUBLIC tiltopt_core GTest::gtest
                        PRIVATE tiltopt_warnings)
  target_compile_definitions(tiltopt_test_support PUBLIC
      TILTOPT_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
      TILTOPT_BINARY="$<TARGET_FILE:tiltopt>")

  # One test executable per library layer; one CTest entry per TEST.
  foreach(layer core opt solvers io study cli bench)
    file(GLOB layer_src CONFIGURE_DEPENDS tests/${layer}/*.cc)
    if(layer_src)
      add_executable(test_${layer} ${layer_src})
      target_link_libraries(test_${layer} PRIVATE tiltopt_test_support GTest::gtest_main
                            GTest::gmock nlohmann_json::nlohmann_json tiltopt_warnings)
      # Each test binary links only the layer it tests (and what that layer links).
      if(layer STREQUAL "cli")
        target_link_libraries(test_${layer} PRIVATE tiltopt_io)
      elseif(layer STREQUAL "bench")  # the reference loop and core only
        target_link_libraries(test_${layer} PRIVATE tiltopt_reference_loop)
      elseif(NOT layer STREQUAL "solvers")
        target_link_libraries(test_${layer} PRIVATE tiltopt_${layer})
      endif()
      if(layer STREQUAL "solvers" OR layer STREQUAL "opt")
        foreach(backend nlopt ipopt ceres)
          if(TARGET tiltopt_${backend})
            target_link_libraries(test_${layer} PRIVATE tiltopt_${backend})
            string(TOUPPER ${backend} BACKEND)
            target_compile_definitions(test_${layer} PRIVATE TILTOPT_HAVE_${BACKEND}=1)
          endif()
        endforeach()
        target_link_libraries(test_${layer} PRIVATE tiltopt_opt)
      endif()
      if(layer STREQUAL "cli")
        add_dependencies(test_${layer} tiltopt)
        target_link_libraries(test_${layer} PRIVATE tiltopt_solvers)
      endif()
      # Tests whose subject is a clock (a solver's time limit, a signal sent after a delay)
      # carry the label `timing` (`ctest -LE timing` leaves them out); no other test may
      # depend on timing.
      set(timing_tests "*TimeLimit*:*Sigint*:*Sigterm*:*Timing*")
      gtest_discover_tests(test_${layer} TEST_PREFIX "${layer}." DISCOVERY_TIMEOUT 60
                           TEST_FILTER "-${timing_tests}"
                           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
      gtest_discover_tests(test_${layer} TEST_PREFIX "${layer}." DISCOVERY_TIMEOUT 60
                           TEST_FILTER "${timing_tests}" PROPERTIES LABELS timing
                           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    endif()
  endforeach()

  # Every checked-in loader input (tests/fuzz/) through `tiltopt check` / `gradient-check`:
  # exit 0, 1 or 2 with a message, never a crash (io.FuzzRegression.* replays them in-process).
  add_test(NAME fuzz.cli_replay
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tests/fuzz/replay_cli.sh
                   $<TARGET_FILE:tiltopt> ${CMAKE_CURRENT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/fuzz_replay)
  set_tests_properties(fuzz.cli_replay PROPERTIES TIMEOUT 900)

  # The same commands on 2 MPI ranks, compared byte for byte with 1 process; bad input,
  # a dying rank and SIGINT to mpirun. Skipped (with the reason) without MPI.
  set(TILTOPT_TEST_HAVE_MPI 0)
  if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
    set(TILTOPT_TEST_HAVE_MPI 1)
  endif()
  foreach(case sweep_same sensitivity_same sensitivity_plants_same optimize_same reproduce_same bad_input rank_dies
          interrupted optimize_interrupted)
    add_test(NAME mpi.${case}
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tests/mpi/mpi_test.sh ${case}
                     $<TARGET_FILE:tiltopt> ${TILTOPT_TEST_HAVE_MPI} "${MPIEXEC_EXECUTABLE}"
                     ${CMAKE_CURRENT_BINARY_DIR}/mpi_tests)
    set_tests_properties(mpi.${case} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300
                         RESOURCE_LOCK mpi)
  endforeach()
endif()

if(TILTOPT_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB TILTOPT_BENCH_SRC CONFIGURE_DEPENDS bench/bench_*.cc)
  foreach(src ${TILTOPT_BENCH_SRC})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE tiltopt_study benchmark::benchmark tiltopt_warnings
                          tiltopt_solvers tiltopt_reference_loop)
    target_compile_definitions(${name} PRIVATE TILTOPT_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
                               TILTOPT_BINARY="$<TARGET_FILE:tiltopt>")
  endforeach()
  if(TARGET bench_kernel)
    target_sources(bench_kernel PRIVATE bench/kernel_jet_runs.cc)  # part 3's runs
    target_link_libraries(bench_kernel PRIVATE Ceres::ceres)  # Jets for the gradient ratios
    # Its runs are compiled as the library's (see tiltopt_opt).
    target_compile_options(bench_kernel PRIVATE ${TILTOPT_INLINE_OPTIONS})
    add_dependencies(bench_kernel tiltopt)  # its memory row runs the command
  endif()
  if(TARGET bench_batched)
    target_compile_options(bench_batched PRIVATE ${TILTOPT_INLINE_OPTIONS})  # as plant_batch.cc
  endif()
endif()

if(TILTOPT_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
