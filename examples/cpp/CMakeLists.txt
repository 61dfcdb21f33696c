# A consumer of the installed tiltopt package:
#   cmake --install build --prefix PREFIX
#   cmake -S examples/cpp -B build-example -DCMAKE_PREFIX_PATH=PREFIX
#   cmake --build build-example && build-example/gain_study configs/paper/line_fixed_modified.yaml
cmake_minimum_required(VERSION 3.22)
project(tiltopt_gain_study LANGUAGES CXX)

find_package(tiltopt 0.2 CONFIG REQUIRED)

add_executable(gain_study gain_study.cc)
# tiltopt::io loads YAML configs; it brings tiltopt::core (Config, Simulate) with it.
target_link_libraries(gain_study PRIVATE tiltopt::io)
target_compile_features(gain_study PRIVATE cxx_std_17)
