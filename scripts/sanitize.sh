#!/usr/bin/env bash
# The standing memory-safety checks CI runs after the test suite (.ci/run):
#   asan  the whole suite (but the `timing` label, as in CI) built with GCC and
#         -fsanitize=address,undefined -fno-sanitize-recover=all at -O2 -g1 (assertions on,
#         frame pointers kept), no benchmarks, in build-asan/: what CI runs. Not -O1: the
#         Eigen and Jet code of the optimizer tests barely inlines there and ran over 25 min
#         under ASan. src/opt/tiltrotor_problem.cc is built without use-after-scope
#         poisoning (cmake/Sanitizers.cmake: its Jet temporaries' shadow stores made the
#         optimize commands 4x slower). Every sanitizer finding aborts the process
#         (abort_on_error: a signal, never the exit code 1 a test may expect from a diverged
#         run), so it fails the test. The checked-in fuzz inputs (tests/fuzz/) are replayed
#         here too (io.FuzzRegression.* in-process, fuzz.cli_replay through the command).
#   asan-library  the same build, but only the in-process suites of the library layers
#         (core, io, opt, solvers, study, bench: the test binaries that link the library, not
#         the cli/mpi tests, which start the tiltopt binary): a quicker check by hand.
#   fuzz  libFuzzer on the config and problem loaders (clang) in build-fuzz/, seeded with
#         configs/, problems/ and the checked-in regression inputs under tests/fuzz/, for
#         FUZZ_RUNS inputs each (default 20000, seed FUZZ_SEED = 1, at most FUZZ_SECONDS =
#         120 s); a crash, sanitizer finding, hang (> 10 s on one
#         input) or out-of-memory fails, and the input is left in build-fuzz/ as
#         crash-*/timeout-*/oom-* (check it in under tests/fuzz/ once fixed).
# Usage: scripts/sanitize.sh [asan | asan-library] [fuzz]   (asan and fuzz when none is
# named, as CI runs them). Run scripts/setup.sh
# first (it installs clang and the sanitizer runtimes).
#
# Left out of the sanitizer build, each for a reason outside our code:
#   the Python module (TILTOPT_BUILD_PYTHON=OFF): an ASan-instrumented extension module only
#     loads into /usr/bin/python3 with libasan LD_PRELOADed, and then LeakSanitizer reports
#     the interpreter's own allocations; the module only forwards to the library functions
#     the C++ suite runs here, and python.* runs in the Release suite;
#   install.consumer: it builds an outside project against the installed static libraries,
#     which would need the sanitizer flags too; its subject is the CMake package, not memory;
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS=$(nproc)
FUZZ_SECONDS=${FUZZ_SECONDS:-120}
# A fixed seed and a fixed number of inputs make a CI run repeatable: from a fresh corpus it
# tries the same inputs every time, so a finding is the code's, not luck's (FUZZ_SECONDS
# only caps a slow machine). Explore further with e.g. FUZZ_SEED=0 FUZZ_RUNS=-1
# FUZZ_SECONDS=600 (a random seed, until the time is up).
FUZZ_RUNS=${FUZZ_RUNS:-20000}
FUZZ_SEED=${FUZZ_SEED:-1}
SANITIZED=(-DTILTOPT_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-O2 -g1"
           -DTILTOPT_BUILD_BENCHMARKS=OFF -DTILTOPT_BUILD_PYTHON=OFF)
parts=("$@")
[ ${#parts[@]} -gt 0 ] || parts=(asan fuzz)

for part in "${parts[@]}"; do
  case "$part" in
    asan)
      cmake -S . -B build-asan "${SANITIZED[@]}" >/dev/null
      cmake --build build-asan -j "$JOBS"
      export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:abort_on_error=1
      ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1 \
        ctest --test-dir build-asan --output-on-failure -j "$JOBS" -LE timing \
        -E '^(install\.consumer|mpi\..*)$'
      # The MPI tests without LeakSanitizer: at exit it reports OpenMPI's own allocations
      # (ompi_op_base_op_select, its unloaded MCA components) in every rank. Memory errors
      # and undefined behaviour still abort; leaks in our code are checked by the rest.
      ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:strict_string_checks=1 \
        ctest --test-dir build-asan --output-on-failure -j "$JOBS" -LE timing -R '^mpi\.'
      ;;
    asan-library)
      layers=(core io opt solvers study bench)
      cmake -S . -B build-asan "${SANITIZED[@]}" >/dev/null
      cmake --build build-asan -j "$JOBS" --target "${layers[@]/#/test_}"
      UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:abort_on_error=1 \
      ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1 \
        ctest --test-dir build-asan --output-on-failure -j "$JOBS" -LE timing \
        -R "^($(IFS='|'; echo "${layers[*]}"))\."
      ;;
    fuzz)
      cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DTILTOPT_BUILD_FUZZERS=ON \
        -DTILTOPT_BUILD_TESTS=OFF "${SANITIZED[@]}" >/dev/null
      cmake --build build-fuzz -j "$JOBS" --target fuzz_config fuzz_problem
      for target in config problem; do
        seeds=(configs tests/fuzz/config)
        [ "$target" = problem ] && seeds=(problems tests/fuzz/problem)
        corpus="build-fuzz/corpus-$target"  # new inputs go here, the seed folders stay as they are
        mkdir -p "$corpus"
        echo "fuzz: $target loader, $FUZZ_RUNS inputs (seed $FUZZ_SEED, at most $FUZZ_SECONDS s; seeds: ${seeds[*]})" >&2
        UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:abort_on_error=1 \
          "build-fuzz/fuzz/fuzz_$target" -runs="$FUZZ_RUNS" -seed="$FUZZ_SEED" \
          -max_total_time="$FUZZ_SECONDS" -timeout=10 \
          -rss_limit_mb=2048 -max_len=16384 -print_final_stats=1 \
          -artifact_prefix="build-fuzz/" "$corpus" "${seeds[@]}" 2>"build-fuzz/fuzz_$target.log" \
          || { tail -60 "build-fuzz/fuzz_$target.log" >&2; exit 1; }
        grep -E "^stat::(number_of_executed_units|new_units_added)" "build-fuzz/fuzz_$target.log" >&2 || true
      done
      ;;
    *)
      echo "usage: scripts/sanitize.sh [asan | asan-library] [fuzz]" >&2
      exit 2
      ;;
  esac
done
