#!/usr/bin/env bash
# Measures the README's table "Shipped problems, measured": every problem in problems/ with
# its own solver, with NLopt SLSQP and with Ipopt (each with the problem's own budget, starts
# and held-out plants), one run at a time, `--jobs 2`, wall and CPU time of the whole
# command by /usr/bin/time. One line per run on stdout; each run's console output, summary
# and history stay in OUTDIR/PROBLEM.SOLVER/.
# Usage: scripts/shipped_problems.sh OUTDIR [PROBLEM...]   (PROBLEM: a name in problems/,
# e.g. circle_continuous_gains; all of them when none is named). OUTDIR must not exist.
# Takes 3-4 minutes on a 2-core machine; run it on an idle one.
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ $# -lt 1 ]]; then
  echo "usage: $0 OUTDIR [PROBLEM...]" >&2
  exit 2
fi
out=$1
shift
if [[ -e $out ]]; then
  echo "$0: $out exists; name a new directory" >&2
  exit 2
fi
problems=("$@")
if [[ ${#problems[@]} -eq 0 ]]; then
  problems=(default gait_tilt_rate gait_shape circle_continuous_gains all_references)
fi
mkdir -p "$out"
for p in "${problems[@]}"; do
  for solver in own slsqp ipopt; do
    case $solver in
      own) args=() ;;
      slsqp) args=(--set solver.backend=nlopt --set solver.algorithm=slsqp) ;;
      ipopt) args=(--set solver.backend=ipopt) ;;
    esac
    run=$out/$p.$solver
    rc=0
    /usr/bin/time -f "%e %U %S" -o "$run.time" build/tiltopt optimize "problems/$p.yaml" \
      "${args[@]}" --jobs 2 --out "$run" >"$run.log" 2>&1 || rc=$?
    # Ctrl-C or SIGTERM: tiltopt ends the run with its results (status interrupted, exit 130
    # or 143); the script stops there instead of going on with the next run.
    if [[ $rc -eq 130 || $rc -eq 143 ]]; then
      echo "$0: interrupted during $p.$solver (results so far in $out)" >&2
      exit "$rc"
    fi
    /usr/bin/python3 - "$run" "$p" "$solver" "$rc" <<'EOF'
import json, sys
run, problem, solver, rc = sys.argv[1:]
s = json.load(open(run + "/summary.json"))
v = s.get("verification") or {}
def held_out(point):
    r = v.get(point) or {}
    return f"{r.get('ok')}/{v.get('samples')}"
wall, user, system = (float(t) for t in open(run + ".time").read().split()[-3:])
warning = " WARNING" if v.get("warning") else ""
print(f"{problem} {solver}: {s['initial_objective']:.6g} -> {s['best_objective']:.6g}, "
      f"{s['status']} ({s['message']}), exit {rc}, held-out {held_out('initial')} / "
      f"{held_out('best')}, {s['evaluations']} evaluations, {wall:.1f} s wall "
      f"({user + system:.1f} s CPU){warning}")
EOF
  done
done
