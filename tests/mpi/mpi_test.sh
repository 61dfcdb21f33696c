#!/bin/bash
# CTest cases for tiltopt under MPI (registered in CMakeLists.txt as mpi.*):
#   mpi_test.sh CASE TILTOPT HAVE_MPI MPIEXEC WORKDIR
# Each *_same case runs one command alone (1 process, --jobs 1) and under
# `mpirun -np 2` (--jobs 1 and --jobs 2 per rank) and compares every result file byte for
# byte; the reference is the 1-process run, which the other suites check against the paper
# and closed forms. Exit 77 (CTest SKIP_RETURN_CODE) when tiltopt was built without MPI.
set -u
case_name=$1 tiltopt=$2 have_mpi=$3 mpiexec=$4 work=$5
if [ "$have_mpi" != 1 ] || [ ! -x "$mpiexec" ]; then
  echo "SKIPPED: tiltopt was built without MPI (install libopenmpi-dev openmpi-bin, reconfigure)"
  exit 77
fi
mpirun=("$mpiexec" --allow-run-as-root --oversubscribe)
dir="$work/mpi_$case_name"
rm -rf "$dir" && mkdir -p "$dir" || exit 1
fail() { echo "FAIL: $*"; exit 1; }

# same_files A B [IGNORED]: every file of A exists in B with the same bytes (lines of *.json
# and *.md holding IGNORED, e.g. wall_time_s, which differs between any two runs, dropped).
same_files() {
  local a=$1 b=$2 ignore=${3:-} f
  [ -n "$(ls "$a")" ] || fail "$a is empty"
  for f in "$a"/*; do
    local g="$b/$(basename "$f")"
    [ -f "$g" ] || fail "$g missing"
    if [ -n "$ignore" ] && [[ $f == *.json || $f == *.md ]]; then
      cmp <(grep -v "$ignore" "$f") <(grep -v "$ignore" "$g") || fail "$f vs $g differ"
    else
      cmp "$f" "$g" || fail "$f vs $g differ"
    fi
  done
  [ "$(ls "$a" | wc -l)" = "$(ls "$b" | wc -l)" ] || fail "$a and $b hold different files"
}

# compare IGNORED_KEY ARGS...: tiltopt ARGS --out DIR, alone and on 2 ranks.
compare() {
  local ignore=$1
  shift
  "$tiltopt" "$@" --jobs 1 --out "$dir/one" >"$dir/one.log" 2>&1 || fail "1 process: $(cat "$dir/one.log")"
  for jobs in 1 2; do
    "${mpirun[@]}" -np 2 "$tiltopt" "$@" --jobs $jobs --out "$dir/two_j$jobs" \
      >"$dir/two_j$jobs.log" 2>&1 || fail "2 ranks: $(cat "$dir/two_j$jobs.log")"
    same_files "$dir/one" "$dir/two_j$jobs" "$ignore"
  done
  # Rank 0 alone reports: as many lines as the 1-process run.
  [ "$(wc -l <"$dir/one.log")" = "$(wc -l <"$dir/two_j1.log")" ] ||
    fail "expected one report, got: $(cat "$dir/two_j1.log")"
}

# no_results DIR: nothing but possibly the empty directory itself (and the output lock
# file, .tiltopt.lock, which holds no result: its lock dies with the process). Hidden
# files count: a result file's temporary is .NAME.tmp-PID (src/io/results.cc).
no_results() {
  local left=""
  [ ! -d "$1" ] || left=$(ls -A "$1" | grep -vx '.tiltopt.lock')
  [ -z "$left" ] || fail "left behind in $1: $left"
}

# rank_pid N: the pid of MPI rank N of the running job (from its environment).
rank_pid() {
  local p
  for p in $(pgrep -x tiltopt); do
    if tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx "OMPI_COMM_WORLD_RANK=$1" &&
       tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx "TILTOPT_MPI_TEST=$dir"; then
      echo "$p"
      return
    fi
  done
}

# A long sweep (8000 points, about a minute on 2 cores) that is stopped long before it ends.
long_sweep() {
  TILTOPT_MPI_TEST=$dir "${mpirun[@]}" -x TILTOPT_MPI_TEST -np 2 "$tiltopt" sweep \
    --param gait.period=0.5:0.001:4.499 --param controller.decoupler=conventional,modified \
    --set output.plot=false --jobs 1 --out "$dir/out" >"$dir/log" 2>&1 &
  job=$!
  for _ in $(seq 300); do  # until both ranks run (at most 30 s)
    [ -n "$(rank_pid 0)" ] && [ -n "$(rank_pid 1)" ] && [ -d "$dir/out" ] && return
    sleep 0.1
  done
  fail "the ranks did not start: $(cat "$dir/log")"
}

# catches_sigterm PID: the process has its SIGTERM handler installed (SigCgt bit 15 of
# /proc/PID/status), so a signal sent now is the command's to handle, with no sleep.
catches_sigterm() {
  local mask
  mask=$(awk '/^SigCgt:/ {print $2}' "/proc/$1/status" 2>/dev/null) || return 1
  [ -n "$mask" ] && (( (16#$mask >> 14) & 1 ))
}

case $case_name in
  sweep_same)
    compare "" sweep --param gait.period=0.5:0.25:3 --param controller.decoupler=conventional,modified \
      --set output.plot=false ;;
  sensitivity_same)
    compare "" sensitivity --points 5 --samples 31 --seed 7 ;;
  sensitivity_plants_same)
    # rk4 and plant.* keys: the swept points and the Monte Carlo's samples in lockstep groups.
    compare "" sensitivity --set sim.integrator=rk4 --set sim.duration=10 --set sim.settle_time=2 \
      --params plant.mass,controller.attitude.k1[0] --span 0.8 --points 7 --samples 31 --seed 7 ;;
  optimize_same)
    # The default problem cut to 4 sampled plants, 40 held-out ones and 20 s flights: the
    # subject is how starts and samples are shared between ranks, which this keeps (3 starts
    # on 2 ranks), at a size that also runs under ASan within the timeout (33 s -> 4 s).
    compare wall_time_s optimize --set solver.multistart=3 --set solver.max_evaluations=10 \
      --set uncertainty.samples=4 --set verify.samples=40 --set config.sim.duration=20 ;;
  reproduce_same)
    compare "simulations in" reproduce --periods 1,2 --reference line --configs "$(dirname "$0")/../../configs/paper" ;;
  bad_input)
    "${mpirun[@]}" -np 2 "$tiltopt" sweep --param gait.perod=1 --out "$dir/out" >"$dir/log" 2>&1
    code=$?
    [ $code = 2 ] || fail "exit $code, expected 2: $(cat "$dir/log")"
    [ "$(grep -c "unknown key 'gait.perod'" "$dir/log")" = 1 ] || fail "message not once: $(cat "$dir/log")"
    no_results "$dir/out" ;;
  rank_dies)
    long_sweep
    kill -KILL "$(rank_pid 1)"
    wait $job
    code=$?
    [ $code != 0 ] || fail "mpirun exited 0 after a rank died"
    no_results "$dir/out" ;;
  interrupted)
    long_sweep
    kill -INT $job
    wait $job
    code=$?
    [ $code != 0 ] || fail "mpirun exited 0 after SIGINT"
    no_results "$dir/out" ;;
  optimize_interrupted)
    # mpirun turns Ctrl-C into SIGCONT, then (odls_base_sigkill_timeout seconds later)
    # SIGTERM to every rank, then as long again SIGKILL: optimize stops its starts at their
    # next evaluation, and rank 0 writes the best point so far (status interrupted) in
    # between. With the default timeout of 1 s that write (0.5 s on an idle machine: the
    # check flight and the plot) lost the race at nice 19 beside two builds, 4 times in 4;
    # 5 s is what the README tells users to pass. Evaluations are kept cheap (one 2 s flight)
    # so that the one in progress ends well within it. ftol_rel = xtol_rel = 0: ISRES then
    # stops only at its evaluation limit, so the interrupt ends the run, however long the
    # ranks take to start (with the default problem's 1e-6 it converged after 21478
    # evaluations, 5 s, on a loaded machine before the SIGINT came).
    TILTOPT_MPI_TEST=$dir "${mpirun[@]}" --mca odls_base_sigkill_timeout 5 -x TILTOPT_MPI_TEST \
      -np 2 "$tiltopt" optimize \
      --set solver.algorithm=isres --set solver.max_evaluations=1000000 \
      --set solver.ftol_rel=0 --set solver.xtol_rel=0 \
      --set solver.multistart=2 --set config.sim.duration=2 --set config.sim.settle_time=1 \
      --set uncertainty.samples=0 --set verify.samples=0 --jobs 1 --out "$dir/out" >"$dir/log" 2>&1 &
    job=$!
    for _ in $(seq 300); do  # until both ranks handle SIGTERM (at most 30 s)
      r0=$(rank_pid 0) r1=$(rank_pid 1)
      [ -n "$r0" ] && [ -n "$r1" ] && catches_sigterm "$r0" && catches_sigterm "$r1" && break
      sleep 0.1
    done
    catches_sigterm "$r0" && catches_sigterm "$r1" || fail "the ranks did not start: $(cat "$dir/log")"
    kill -INT $job
    wait $job
    [ -f "$dir/out/best.yaml" ] || fail "no best.yaml: $(cat "$dir/log")"
    grep -q '"status": "interrupted"' "$dir/out/summary.json" || fail "status: $(cat "$dir/out/summary.json")"
    ls -A "$dir/out" | grep -q tmp && fail "temporary files left"
    "$tiltopt" simulate "$dir/out/best.yaml" --out "$dir/again" >"$dir/again.log" 2>&1 ||
      fail "best.yaml does not fly: $(cat "$dir/again.log")" ;;
  *) fail "unknown case $case_name" ;;
esac
echo "PASS: $case_name"
