"""Fig. 4 of Shen, Ma and Tsuchiya through the tiltopt Python module.

The setpoint experiment (section 7.1) with five fixed tilts rho and both decouplers: the
position errors e_X, e_Y over time, and their steady state against the values printed in
Fig. 4 (two decimals; labels A = conventional (7)-(8), B = modified (9)-(11)).

    PYTHONPATH=build/python /usr/bin/python3 examples/python/fig4.py --out fig4.png

Prints a table and writes the figure; exits 1 if a steady state does not round to the
print (within 0.005 m).
"""
import argparse
import os
import pathlib
import sys

import matplotlib

if not os.environ.get("MPLBACKEND") and not os.environ.get("DISPLAY"):
    matplotlib.use("Agg")  # headless: draw to the file only
import matplotlib.pyplot as plt  # noqa: E402

import tiltopt  # noqa: E402

CONFIGS = pathlib.Path(__file__).resolve().parents[2] / "configs" / "paper"
TILTS = [0.65, 0.325, 0.0, -0.325, -0.65]
# Fig. 4 as printed: steady-state (e_X, e_Y) [m] per tilt, A1..A5 and B1..B5.
PRINTED = {
    "conventional": [(3.35, -3.56), (1.61, -1.64), (0.0, 0.0), (-1.61, 1.64), (-3.35, 3.56)],
    "modified": [(-0.38, 0.17), (-0.04, 0.02), (0.0, 0.0), (0.04, -0.02), (0.38, -0.17)],
}
PRINT_TOLERANCE = 0.005  # half a unit of the second decimal


def config_path(rho, decoupler):
    return CONFIGS / f"setpoint_rho{rho:g}_{decoupler}.yaml"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="fig4.png", help="figure file (PNG)")
    args = parser.parse_args()

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    print(f"{'':3} {'decoupler':13} {'rho':>7} {'e_X':>9} {'e_Y':>9} {'printed':>16}  rounds")
    mismatches = 0
    for row, (letter, decoupler) in enumerate([("A", "conventional"), ("B", "modified")]):
        for i, rho in enumerate(TILTS):
            result = tiltopt.simulate(config_path(rho, decoupler))
            e_x, e_y, _ = result.summary["final_error"]
            px, py = PRINTED[decoupler][i]
            ok = abs(e_x - px) <= PRINT_TOLERANCE and abs(e_y - py) <= PRINT_TOLERANCE
            mismatches += not ok
            label = f"{letter}{i + 1}"
            print(f"{label:3} {decoupler:13} {rho:7.3f} {e_x:9.4f} {e_y:9.4f} "
                  f"{f'({px:.2f}, {py:.2f})':>16}  {'yes' if ok else 'NO'}")
            t = result.trajectory["t"]
            for col, (name, printed) in enumerate([("e_X", px), ("e_Y", py)]):
                line, = axes[row, col].plot(t, result.trajectory[name], label=f"{label}: rho = {rho:g}")
                axes[row, col].axhline(printed, color=line.get_color(), linestyle=":", linewidth=0.8)
        for col, name in enumerate(["e_X", "e_Y"]):
            axes[row, col].set_title(f"{letter}: {decoupler} decoupler, {name}")
            axes[row, col].set_ylabel(f"{name} [m]")
            axes[row, col].grid(True, alpha=0.3)
    for col in range(2):
        axes[1, col].set_xlabel("t [s]")
    axes[0, 1].legend(fontsize=8)
    fig.suptitle("Fig. 4: setpoint errors for five tilts (dotted: the printed steady state)")
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}; {10 - mismatches} of 10 steady states round to the print")
    return 1 if mismatches else 0


if __name__ == "__main__":
    sys.exit(main())
