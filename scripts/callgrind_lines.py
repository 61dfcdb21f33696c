#!/usr/bin/python3
"""Instructions per source line of ours, from a callgrind profile.

Everything on the hot path is inlined, so callgrind_annotate charges a Jet run's arithmetic to
ceres/jet.h and Eigen's headers. This charges each instruction to the innermost frame of its
inline chain outside /usr (addr2line -i): a line of this tree (or of the profiled driver), so
the lines of the closed loop say where their Jet and Eigen code went.

  valgrind --tool=callgrind --dump-instr=yes --compress-pos=no --compress-strings=no \\
      --callgrind-out-file=cg.out BINARY
  scripts/callgrind_lines.py cg.out BINARY [LINES]

BINARY must have line tables (-g). Prints the LINES (default 40) costliest lines with their
share of the instructions spent in BINARY itself (shared libraries, libm, are left out).
"""
import collections
import re
import subprocess
import sys


def instruction_counts(profile, binary):
    """Self cost per instruction address of `binary` (call costs, inclusive, skipped)."""
    counts = collections.Counter()
    obj, after_call = None, False
    with open(profile) as f:
        for line in f:
            if line.startswith("ob="):
                obj = line[3:].strip()
            elif line.startswith("calls="):
                after_call = True
            elif line.startswith("0x"):
                if after_call:  # the line after calls= is the call's inclusive cost
                    after_call = False
                    continue
                fields = line.split()
                if obj and obj.endswith(binary.lstrip("./")) and len(fields) > 2:
                    counts[int(fields[0], 16)] += int(fields[2])
    return counts


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    profile, binary = sys.argv[1], sys.argv[2]
    top = int(sys.argv[3]) if len(sys.argv) > 3 else 40
    counts = instruction_counts(profile, binary)
    if not counts:
        sys.exit(f"{profile}: no instructions of {binary} (run callgrind with --dump-instr=yes)")
    addresses = sorted(counts)
    out = subprocess.run(["addr2line", "-i", "-a", "-e", binary] + [hex(a) for a in addresses],
                         capture_output=True, text=True, check=True).stdout
    by_line = collections.Counter()
    for block in re.split(r"\n(?=0x[0-9a-f]+\n)", out.strip()):
        rows = block.split("\n")
        frames = [re.sub(r" \(discriminator \d+\)", "", r) for r in rows[1:]]
        ours = [fr for fr in frames if fr.startswith("/") and not fr.startswith("/usr/")]
        key = ours[0] if ours else (frames[0] if frames else "?")
        by_line[re.sub(r".*/include/tiltopt/", "", key)] += counts[int(rows[0], 16)]
    total = sum(counts.values())
    print(f"{total / 1e6:.2f}M instructions in {binary}")
    for key, n in by_line.most_common(top):
        print(f"{n / 1e6:8.2f}M {100 * n / total:5.1f}%  {key}")


if __name__ == "__main__":
    main()
