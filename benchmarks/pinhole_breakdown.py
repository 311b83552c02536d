"""Where the pinhole solve's time goes, per scanline, at the paper's width (1916 columns, RGB, U = 25, the
profile's 13 widths): each kernel of the solve timed alone on one thread, then the whole solve on one and
on two threads.

    python benchmarks/pinhole_breakdown.py            # 128 scanlines, updates benchmarks/RESULTS.md
    python benchmarks/pinhole_breakdown.py --rows 64  # prints only

Every time is the minimum over ``--reps`` runs (this VM's speed drifts by up to 1.5x between runs; the
kernel stages take turns within each repetition), in ms per scanline. The flop count is that of the error
table's fixed order of additions (what keeps the pinhole model's outputs bit for bit): its lower bound assumes
8 flops per cycle at the clock given.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from lenticad.profiles import load_profile  # noqa: E402
from lenticad.solver import distribute, regular_widths  # noqa: E402
from lenticad.solver.distribution import width_tables  # noqa: E402
from lenticad.solver.errors import CHAINS, centre_with_energy, centred_lens_pixels, table_with_scratch  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import machine_line, update_section  # noqa: E402
from bench_solver import synthetic_grid  # noqa: E402


@numba.njit(cache=True)
def _kernels(grid, first, step, stage, widths, width_ptr, bin_ptr, bin_u, bin_wt, lens_w, lens_k, offsets):
    """Run the solve's per-scanline kernels up to ``stage`` (0 centre and energy prefix, 1 + table, 2 + pixels)
    over scanlines ``first, first + step, ...`` of ``grid``, on this thread; the pixels are those of the
    lenses given, from the centred copy as the solve without a window takes them."""
    U, rows, n, C = grid.shape
    xc = np.empty((C, U, n))
    ref = np.empty(C)
    pe = np.empty(n + 1)
    pre = np.empty((CHAINS, n + 1))
    table = np.empty((widths.shape[0], n))
    pixels = np.empty((n, C))
    for r in range(first, rows, step):
        centre_with_energy(grid, r, xc, ref, pe)
        if stage >= 1:
            table_with_scratch(xc, widths, width_ptr, bin_ptr, bin_u, bin_wt, pe, table, pre)
        if stage >= 2:
            s = 0
            for i in range(offsets[r], offsets[r + 1]):
                centred_lens_pixels(xc, ref, s, lens_w[i], width_ptr[lens_k[i]], bin_ptr, bin_u, bin_wt, pixels)
                s += lens_w[i]
    return table[0, 0]


@numba.njit(parallel=True, cache=True)
def _kernels_parallel(grid, chunks, widths, width_ptr, bin_ptr, bin_u, bin_wt, lens_w, lens_k, offsets):
    """Every kernel (:func:`_kernels` stage 2), scanlines dealt to ``chunks`` threads as the solve deals them."""
    out = np.empty(chunks)
    for ch in numba.prange(chunks):
        out[ch] = _kernels(grid, ch, chunks, 2, widths, width_ptr, bin_ptr, bin_u, bin_wt, lens_w, lens_k, offsets)
    return out


def table_flops(widths, width_ptr, bin_ptr, n: int, C: int) -> int:
    """Floating-point operations of one scanline's error table: bin sums (a multiply and an add per entry and
    column), prefix sums, and per lens and chain a difference, two multiplies and a subtraction."""
    entries = int(bin_ptr[width_ptr[-1]])
    chains = int(sum(widths)) * C
    return C * n * (2 * entries) + chains * n + 4 * chains * n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=128)
    ap.add_argument("--reps", type=int, default=9)
    ap.add_argument("--ghz", type=float, default=2.6, help="clock for the flop lower bound")
    args = ap.parse_args()
    U, n, rows = 25, 1916, args.rows
    widths = load_profile().candidate_widths_px
    grid = synthetic_grid(U, rows, n)
    tables, *_ = width_tables(tuple(widths), regular_widths(widths, n), U)
    layout = distribute(grid, widths, progress=False)
    index = {int(w): i for i, w in enumerate(tables[0])}
    lens_w = layout.widths.astype(np.int64)
    lens_k = np.asarray([index[int(w)] for w in lens_w], dtype=np.int64)
    offsets = layout.row_offsets.astype(np.int64)
    threads = numba.get_num_threads()

    def per_row(fn) -> float:
        fn()  # compiled and warm
        best = float("inf")
        for _ in range(args.reps):
            t = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t)
        return best / rows * 1e3

    stages = ["centre the scanline, its energy prefix", "+ error table (13 widths)", "+ pixels of the chosen lenses"]
    numba.set_num_threads(1)
    # the stages take turns within every repetition, so a drift of this VM's speed reaches them alike
    runs = [lambda s=s: _kernels(grid, 0, 1, s, *tables, lens_w, lens_k, offsets) for s in range(len(stages))]
    cumulative = [float("inf")] * len(stages)
    for fn in runs:
        fn()  # compiled and warm
    for _ in range(args.reps):
        for i, fn in enumerate(runs):
            t = time.perf_counter()
            fn()
            cumulative[i] = min(cumulative[i], (time.perf_counter() - t) / rows * 1e3)
    solve, alone = {}, {}
    for t in sorted({1, threads}):
        numba.set_num_threads(t)
        solve[t] = per_row(lambda: distribute(grid, widths, progress=False))
        alone[t] = per_row(lambda t=t: _kernels_parallel(grid, t, *tables, lens_w, lens_k, offsets))
    numba.set_num_threads(threads)

    flops = table_flops(tables[0], tables[1], tables[2], n, 3)
    lines = [
        "## Where the pinhole solve's time goes (`benchmarks/pinhole_breakdown.py`)",
        "",
        machine_line(),
        f"{rows} scanlines of the solver benchmark's grid (1916 columns, RGB, U = 25, 13 widths), ms per scanline, "
        f"minimum of {args.reps} runs.",
        "",
        "| kernel, one thread | ms per scanline | its own share |",
        "|---|---:|---:|",
    ]
    prev = 0.0
    for name, v in zip(stages, cumulative, strict=True):
        lines.append(f"| {name} | {v:.3f} | {v - prev:.3f} |")
        prev = v
    for t, v in solve.items():
        lines.append(f"| whole solve (`distribute`), {t} thread{'s' if t > 1 else ''} | {v:.3f} | |")
    for t, v in alone.items():
        lines.append(f"| every kernel alone in a parallel loop, {t} thread{'s' if t > 1 else ''} | {v:.3f} | |")
    lines += [
        "",
        f"- The whole solve on one thread is {solve[1] - cumulative[-1]:.3f} ms per scanline above its kernels "
        "(the dynamic program, the regular baselines, the block's outputs).",
        f"- At 1272 scanlines: {solve[1] * 1.272:.2f} s on one thread, {solve[threads] * 1.272:.2f} s on {threads} "
        f"({solve[1] / solve[threads]:.2f}x); the kernels alone gain {alone[1] / alone[threads]:.2f}x from "
        f"{threads} threads.",
        f"- The error table's fixed order of additions is {flops / 1e6:.1f} Mflop per scanline; at 8 flops per cycle "
        f"and {args.ghz} GHz that alone is {flops / 8 / args.ghz / 1e6:.2f} ms, so the table runs at "
        f"{flops / ((cumulative[1] - cumulative[0]) * 1e-3) / 1e9:.1f} Gflop/s.",
        "",
        f"Rerun: `python benchmarks/pinhole_breakdown.py --rows {rows}`.",
    ]
    text = "\n".join(lines)
    print(text)
    if rows == 128:
        update_section("pinhole_breakdown", text)


if __name__ == "__main__":
    main()
