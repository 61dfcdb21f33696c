# CTest `install.consumer`: installs the build into a fresh prefix, then configures, builds
# and runs examples/cpp against that prefix only, and imports the installed Python module.
# cmake -P with -D BUILD_DIR, SOURCE_DIR, TEMP_DIR (the temporary prefix goes into a fresh
# directory there, removed afterwards, pass or fail), CXX_COMPILER, [CXX_LAUNCHER], [PYTHON].
cmake_minimum_required(VERSION 3.22)

string(RANDOM LENGTH 12 suffix)
set(WORK_DIR "${TEMP_DIR}/tiltopt-install-test-${suffix}")
set(prefix "${WORK_DIR}/prefix")

function(fail message)
  file(REMOVE_RECURSE "${WORK_DIR}")
  message(FATAL_ERROR "${message}")
endfunction()

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT code EQUAL 0)
    fail("failed (${code}): ${ARGN}\n${out}\n${err}")
  endif()
  set(out "${out}" PARENT_SCOPE)
endfunction()

run(${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}")

# The package and the public headers are there; no internal header is.
foreach(file lib/cmake/tiltopt/tiltoptConfig.cmake lib/cmake/tiltopt/tiltoptConfigVersion.cmake
             include/tiltopt/core/simulate.h include/tiltopt/io/config_io.h bin/tiltopt)
  if(NOT EXISTS "${prefix}/${file}")
    fail("not installed: ${file}")
  endif()
endforeach()
file(GLOB_RECURSE headers RELATIVE "${prefix}" "${prefix}/*.h" "${prefix}/*.hpp")
foreach(header IN LISTS headers)
  if(NOT header MATCHES "^include/tiltopt/(core|io|opt|solvers|study)/[a-z_0-9]+\\.h$")
    fail("a header outside the public API was installed: ${header}")
  endif()
endforeach()
foreach(internal yaml_archive.h test_util.h analytic_problems.h common.h commands.h progress.h)
  if(";${headers};" MATCHES "/${internal};")
    fail("internal header installed: ${internal}")
  endif()
endforeach()

# The consumer sees the prefix only: no package registry, no build or source tree.
set(consumer "${WORK_DIR}/build")
set(args -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF
         -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=${CXX_COMPILER})
if(CXX_LAUNCHER)
  list(APPEND args -DCMAKE_CXX_COMPILER_LAUNCHER=${CXX_LAUNCHER})
endif()
run(${CMAKE_COMMAND} -S "${SOURCE_DIR}/examples/cpp" -B "${consumer}" ${args})
file(STRINGS "${consumer}/CMakeCache.txt" dir_line REGEX "^tiltopt_DIR:")
if(NOT dir_line STREQUAL "tiltopt_DIR:PATH=${prefix}/lib/cmake/tiltopt")
  fail("found tiltopt outside the prefix: ${dir_line}")
endif()
file(READ "${consumer}/CMakeFiles/gain_study.dir/flags.make" flags)
if(flags MATCHES "${SOURCE_DIR}/include" OR flags MATCHES "${BUILD_DIR}")
  fail("the example compiles against the source or build tree:\n${flags}")
endif()
run(${CMAKE_COMMAND} --build "${consumer}")

# Two designs on the paper's fixed-tilt line experiment: both fly.
run("${consumer}/gain_study" "${SOURCE_DIR}/configs/paper/line_fixed_modified.yaml" 15 20)
message(STATUS "gain_study:\n${out}")
if(NOT out MATCHES "\n +15 +45 +675 +3375 +ok [^\n]+\n +20 +60 +1200 +8000 +ok [^\n]+\n2 designs, 0 failed")
  fail("unexpected gain_study output:\n${out}")
endif()

# COMPONENTS core needs Eigen only: without Ceres, yaml-cpp and the solvers it still loads.
set(core_only "${WORK_DIR}/core_only")
file(WRITE "${core_only}/CMakeLists.txt" "cmake_minimum_required(VERSION 3.22)
project(core_only LANGUAGES CXX)
find_package(tiltopt 0.2 CONFIG REQUIRED COMPONENTS core)
if(NOT TARGET tiltopt::core OR TARGET tiltopt::io OR TARGET tiltopt::opt)
  message(FATAL_ERROR \"COMPONENTS core loaded the wrong targets\")
endif()
")
run(${CMAKE_COMMAND} -S "${core_only}" -B "${core_only}/build" ${args}
    -DCMAKE_DISABLE_FIND_PACKAGE_Ceres=ON -DCMAKE_DISABLE_FIND_PACKAGE_yaml-cpp=ON
    -DCMAKE_DISABLE_FIND_PACKAGE_NLopt=ON)

# The installed Python module, from the prefix's site-packages.
if(PYTHON)
  file(GLOB_RECURSE module "${prefix}/*/tiltopt*.so")
  if(NOT module)
    fail("the Python module was not installed")
  endif()
  get_filename_component(site "${module}" DIRECTORY)
  # (A script file: a ';' in a -c argument would split it into a CMake list.)
  file(WRITE "${WORK_DIR}/use.py" "import tiltopt
print(tiltopt.__file__)
print(tiltopt.simulate(set=['sim.duration=1', 'sim.settle_time=0']).status)
")
  run(${CMAKE_COMMAND} -E env "PYTHONPATH=${site}" ${PYTHON} "${WORK_DIR}/use.py")
  if(NOT out MATCHES "^${prefix}/[^\n]*\nok\n$")
    fail("the installed module did not import from the prefix:\n${out}")
  endif()
endif()

file(REMOVE_RECURSE "${WORK_DIR}")
