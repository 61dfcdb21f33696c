#!/bin/bash
# Speed-up of tiltopt on 2 MPI ranks over 1 process, one thread each (--jobs 1):
#   bench/mpi_speedup.sh [TILTOPT] [REPEATS]
# Cases: a sweep of 400 points (gait.period 0.5:0.01:4.49, the embedded default config) and
# a 2000-sample Monte Carlo (sensitivity --no-local --no-sweeps --samples 2000). Three runs
# alternate: one process without mpirun, `mpirun -np 1` and `mpirun -np 2`, and the best of
# REPEATS (default 3) of each is kept, so all see the same machine load. Two times per run:
# the whole command (start-up, MPI_Init, input, writing included) and the command's own
# report of its batch ("... in X s": the engine's jobs and their exchange between ranks).
# Prints seconds and the ratios against 2 ranks.
set -eu
tiltopt=${1:-build/tiltopt}
repeats=${2:-3}
mpirun=(mpirun --allow-run-as-root --oversubscribe)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

sweep=(sweep --param gait.period=0.5:0.01:4.49 --set output.plot=false --jobs 1)
mc=(sensitivity --no-local --no-sweeps --samples 2000 --jobs 1)

# run CMD...: "WALL BATCH", the wall time of one run of CMD and the batch time it reports.
run() {
  local t0 t1 out
  t0=$(date +%s.%N)
  out=$("$@" 2>/dev/null)
  t1=$(date +%s.%N)
  awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f ", b - a }'
  sed -n 's/.* in \([0-9.]*\) s[:;].*/\1/p' <<<"$out" | head -n 1
}

min() { printf '%s\n' "$@" | sort -g | head -n 1; }

printf '%-6s %-22s %-22s %-22s %s\n' case "1 process (no mpirun)" "mpirun -np 1" "mpirun -np 2" \
  "speed-up: whole command | batch"
for name in sweep mc; do
  declare -n args=$name
  declare -A wall=() batch=()
  for r in $(seq "$repeats"); do
    for np in 0 1 2; do
      launcher=()
      [ "$np" -gt 0 ] && launcher=("${mpirun[@]}" -np "$np")
      read -r w b < <(run "${launcher[@]}" "$tiltopt" "${args[@]}" --out "$work/$name-$np-$r")
      wall[$np]+="$w " batch[$np]+="$b "
    done
  done
  csv=sweep.csv
  [ $name = mc ] && csv=montecarlo.csv
  for np in 1 2; do
    cmp -s "$work/$name-0-1/$csv" "$work/$name-$np-1/$csv" ||
      { echo "$name: the results of 1 process and of $np rank(s) differ" >&2; exit 1; }
  done
  cell() { printf '%.2f s (%.2f s)' "$(min ${wall[$1]})" "$(min ${batch[$1]})"; }
  ratio() { awk -v a="$(min $1)" -v b="$(min $2)" 'BEGIN { printf "%.2fx", a / b }'; }
  printf '%-6s %-22s %-22s %-22s vs 1 process %s | %s, vs -np 1 %s | %s\n' "$name" "$(cell 0)" \
    "$(cell 1)" "$(cell 2)" "$(ratio "${wall[0]}" "${wall[2]}")" \
    "$(ratio "${batch[0]}" "${batch[2]}")" "$(ratio "${wall[1]}" "${wall[2]}")" \
    "$(ratio "${batch[1]}" "${batch[2]}")"
  unset wall batch
done
echo "times: whole command (its batch, as the command reports it); best of $repeats"
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) cores"
