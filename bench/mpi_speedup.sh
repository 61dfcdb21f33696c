#!/bin/bash
# Speed-up of tiltopt on 2 MPI ranks over 1 process, one thread each (--jobs 1):
#   bench/mpi_speedup.sh [TILTOPT] [REPEATS]
# Cases: a sweep of 400 points (gait.period 0.5:0.01:4.49, the embedded default config) and
# a 2000-sample Monte Carlo (sensitivity --no-local --no-sweeps --samples 2000). Whole
# commands are timed (start-up, input, MPI, writing included); 1 and 2 ranks alternate, and
# the best of REPEATS (default 3) of each is kept, so both see the same machine load.
# Prints seconds and the ratio t(1 process) / t(2 ranks).
set -eu
tiltopt=${1:-build/tiltopt}
repeats=${2:-3}
mpirun=(mpirun --allow-run-as-root --oversubscribe)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

sweep=(sweep --param gait.period=0.5:0.01:4.49 --set output.plot=false --jobs 1)
mc=(sensitivity --no-local --no-sweeps --samples 2000 --jobs 1)

# seconds CMD...: wall time of one run of CMD.
seconds() {
  local t0 t1
  t0=$(date +%s.%N)
  "$@" >/dev/null 2>&1
  t1=$(date +%s.%N)
  awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f", b - a }'
}

min() { printf '%s\n' "$@" | sort -g | head -n 1; }

for name in sweep mc; do
  declare -n args=$name
  ones=() twos=()
  for r in $(seq "$repeats"); do
    ones+=("$(seconds "$tiltopt" "${args[@]}" --out "$work/$name-1-$r")")
    twos+=("$(seconds "${mpirun[@]}" -np 2 "$tiltopt" "${args[@]}" --out "$work/$name-2-$r")")
  done
  cmp -s "$work/$name-1-1/$( [ $name = sweep ] && echo sweep.csv || echo montecarlo.csv)" \
    "$work/$name-2-1/$( [ $name = sweep ] && echo sweep.csv || echo montecarlo.csv)" ||
    { echo "$name: 1-process and 2-rank results differ" >&2; exit 1; }
  one=$(min "${ones[@]}") two=$(min "${twos[@]}")
  printf '%-6s 1 process %7.2f s   2 ranks %7.2f s   speed-up %.2fx   (runs: %s | %s)\n' \
    "$name" "$one" "$two" "$(awk -v a="$one" -v b="$two" 'BEGIN { print a / b }')" "${ones[*]}" "${twos[*]}"
done
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) cores"
