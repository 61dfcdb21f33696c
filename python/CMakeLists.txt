# The Python module `tiltopt` (pybind11): a layer on top, like the command line, calling the
# same library functions. Built against Debian's own interpreter /usr/bin/python3 (a
# python3 earlier on PATH may be another interpreter, e.g. pyenv's, with another ABI);
# pass -DPython_EXECUTABLE=... to build for a different one. The module lands in
# build/python (PYTHONPATH=build/python /usr/bin/python3) and `cmake --install` puts it in
# PREFIX/lib/python3.X/site-packages.
if(NOT Python_EXECUTABLE)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH
      "the interpreter the Python module is built and tested with")
endif()
set(PYTHON_EXECUTABLE "${Python_EXECUTABLE}" CACHE FILEPATH
    "the same interpreter, for pybind11's classic lookup" FORCE)
set(PYBIND11_FINDPYTHON ON)
find_package(Python 3.8 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.6 CONFIG REQUIRED)

file(GLOB TILTOPT_PYTHON_SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
pybind11_add_module(tiltopt_python MODULE NO_EXTRAS ${TILTOPT_PYTHON_SRC})
set_target_properties(tiltopt_python PROPERTIES OUTPUT_NAME tiltopt
                      LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_link_libraries(tiltopt_python PRIVATE tiltopt_study tiltopt_io tiltopt_solvers tiltopt_warnings)

execute_process(
  COMMAND ${Python_EXECUTABLE} -c
          "import sysconfig; print(sysconfig.get_path('platlib', 'posix_prefix', vars={'base': '', 'platbase': ''}).strip('/'))"
  OUTPUT_VARIABLE site_packages OUTPUT_STRIP_TRAILING_WHITESPACE)
set(TILTOPT_PYTHON_INSTALL_DIR "${site_packages}" CACHE PATH
    "where cmake --install puts the Python module, relative to the prefix")
install(TARGETS tiltopt_python LIBRARY DESTINATION ${TILTOPT_PYTHON_INSTALL_DIR})

# pytest under CTest, one entry per test file, with Debian's interpreter and this build's
# module. test_timing.py compares wall times (two threads against one after the other):
# labelled `timing`, so a loaded machine can leave it out (ctest -LE timing).
if(TILTOPT_BUILD_TESTS)
  enable_testing()
  file(GLOB TILTOPT_PYTEST_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.py)
  foreach(file ${TILTOPT_PYTEST_FILES})
    get_filename_component(name ${file} NAME_WE)
    string(REGEX REPLACE "^test_" "" name ${name})
    add_test(NAME python.${name}
             COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${file}
             WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
    set(labels python)
    if(name STREQUAL "timing")
      list(APPEND labels timing)
    endif()
    set_tests_properties(python.${name} PROPERTIES LABELS "${labels}" TIMEOUT 900
        ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1;MPLBACKEND=Agg;TILTOPT_SOURCE_DIR=${PROJECT_SOURCE_DIR};TILTOPT_BINARY=$<TARGET_FILE:tiltopt>")
  endforeach()
endif()
