"""Solve time of two working trees measured side by side, alternating, on the same machine (whose speed
drifts: RESULTS.md's absolute timings are only comparable within one run).

    git worktree add /tmp/base 23852a2
    python benchmarks/ab_solver.py /tmp/base .          # prints; RESULTS.md is left alone
    python benchmarks/ab_solver.py /tmp/base . --threads 1   # on one thread

Each tree solves the same synthetic grid of ``--rows`` scanlines at the paper's width and settings
(1916 columns, RGB, U = 25, the profile's 13 widths) in a process of its own: the pinhole model, the
optics model with every direction alike and, where the tree has it, with the default viewer. Times are
the minimum of ``--reps`` solves, scaled linearly to the paper's 1272 scanlines.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

CHILD = r"""
import sys, time
sys.path.insert(0, sys.argv[1])
import lenticad
sys.path.append(sys.argv[2])
from bench_solver import synthetic_grid
from lenticad.layout import Sampling
from lenticad.profiles import load_profile
from lenticad.solver import distribute, regular_widths
from lenticad.solver.landing import profile_transfer
U, rows, cols, reps = 25, int(sys.argv[3]), 1916, int(sys.argv[4])
import numba
if int(sys.argv[5]):
    numba.set_num_threads(int(sys.argv[5]))
widths = load_profile().candidate_widths_px
transfer = profile_transfer(load_profile(), set(widths) | set(regular_widths(widths, cols)), U)
grid = synthetic_grid(U, rows, cols)
kinds = {"pinhole": {}, "optics, every direction": dict(error_model="optics", transfer=transfer)}
from lenticad.solver import optics_model
if hasattr(optics_model, "DEFAULT_VIEWER_DISTANCE_MM"):
    v = optics_model.viewing_for(Sampling(cols, rows, U, 3), load_profile(), None, None)
    kinds["optics, default viewer"] = dict(error_model="optics", transfer=transfer, viewing=v)
distribute(grid[:, :2, :64].copy(), widths, progress=False, error_model="optics", transfer=transfer)
best = {k: float("inf") for k in kinds}
for _ in range(reps):
    for k, kw in kinds.items():
        t = time.perf_counter()
        distribute(grid, widths, progress=False, **kw)
        best[k] = min(best[k], time.perf_counter() - t)
print("; ".join(f"{k} {v * 1272 / rows:.2f} s" for k, v in best.items()))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="+", help="working trees (folders holding lenticad/) to compare")
    ap.add_argument("--rows", type=int, default=160)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=2, help="alternations of the trees")
    ap.add_argument("--threads", type=int, default=0, help="numba threads (0: numba's default)")
    args = ap.parse_args()
    here = Path(__file__).resolve().parent
    for _ in range(args.rounds):
        for tree in args.trees:
            root = str(Path(tree).resolve())
            out = subprocess.run(
                [sys.executable, "-c", CHILD, root, str(here), str(args.rows), str(args.reps), str(args.threads)],
                capture_output=True,
                text=True,
                check=True,
            )
            print(f"{root}: {out.stdout.strip()}", flush=True)


if __name__ == "__main__":
    main()
