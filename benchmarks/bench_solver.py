"""Solver speed at the paper's scale (Section 6: 1916 x 1272 display pixels, 13 candidate widths
from 1 to 25 pixels, 25 angular samples, RGB; Matlab on 12 threads: about 2 minutes).

    python benchmarks/bench_solver.py            # full scale, updates benchmarks/RESULTS.md
    python benchmarks/bench_solver.py --quick    # 1/8 of the scanlines, prints only

Reports wall time of ``lenticad.solver.distribute`` (JIT compilation excluded: warmed up first; the pinhole row
the fastest of 9 solves, with their median and slowest, the 1-thread pinhole and the default optics rows the
fastest of 3, every other row one solve),
the process's peak resident memory (``ru_maxrss``, which includes the 0.73 GB float32 input grid),
and the speed-up over the plainest correct implementation (``naive_distribute_scanline``: every lens
error from scratch, DP in Python), both timed on the same subset of scanlines in this run.
Settings rows show what the scanline window and the spatial/angular weighting cost.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from lenticad.profiles import load_profile  # noqa: E402
from lenticad.solver import distribute, naive_distribute_scanline  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import machine_line, update_section  # noqa: E402


def peak_rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2  # KiB on Linux


def synthetic_grid(U: int, rows: int, cols: int, seed: int = 0) -> np.ndarray:
    """(U, rows, cols, 3) float32: textured layers at several disparities plus noise, built row block by block."""
    rng = np.random.default_rng(seed)
    grid = np.empty((U, rows, cols, 3), dtype=np.float32)
    coarse = rng.random((rows, (cols + 64) // 4 + 1, 3), dtype=np.float32)
    base = np.repeat(coarse, 4, axis=1)[:, : cols + 64]  # texture of 4-pixel features
    depth = (np.arange(cols) // 240 % 4 - 1.5).astype(np.float32)  # four depth bands, px per view
    x = np.arange(cols)
    for u in range(U):
        shift = np.clip(np.rint(x + 32 + depth * (u - U / 2) * 0.5).astype(int), 0, cols + 63)
        grid[u] = base[:, shift]
        grid[u] += 0.02 * rng.random((rows, cols, 3), dtype=np.float32)
    return grid


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1/8 of the scanlines; do not write RESULTS.md")
    args = ap.parse_args()
    U, rows, cols = 25, 1272 // (8 if args.quick else 1), 1916
    widths = load_profile().candidate_widths_px
    assert len(widths) == 13 and widths[0] == 1 and widths[-1] == 25

    distribute(synthetic_grid(U, 4, 64), widths, progress=False)  # JIT warm-up (cached afterwards)
    distribute(synthetic_grid(U, 4, 64), widths, weight=0.5, window=1, progress=False)
    distribute(synthetic_grid(U, 4, 64), widths, progress=False, error_model="optics")
    from lenticad.solver import regular_widths
    from lenticad.solver.landing import profile_transfer

    t0 = time.perf_counter()
    transfer = profile_transfer(load_profile(), set(widths) | set(regular_widths(widths, cols)), U)
    t_transfer = time.perf_counter() - t0
    t0 = time.perf_counter()
    grid = synthetic_grid(U, rows, cols)
    t_gen = time.perf_counter() - t0
    peak_before = peak_rss_gb()

    rows_out = []

    spread = {}  # label -> every solve's time, for the headline rows

    def timed(label, reps=1, **kw):
        """The fastest of ``reps`` solves (the headline rows take several: this VM's speed drifts between runs)."""
        times = []
        for _ in range(reps):
            t = time.perf_counter()
            layout = distribute(grid, widths, progress=False, **kw)
            times.append(time.perf_counter() - t)
        rows_out.append((label, min(times), layout))
        spread[label] = times
        return min(times), layout

    pinhole_label = "pinhole error (paper; `distribute`'s default), fastest of 9"
    t_main, layout = timed(pinhole_label, reps=9)
    peak_main = peak_rss_gb()
    from lenticad.layout import Sampling as _Sampling
    from lenticad.solver.optics_model import viewing_for

    # `optimize`'s default: the printed lenses, seen by the default scene's viewer
    viewing = viewing_for(_Sampling(cols, rows, U, 3), load_profile(), None, None)
    t_optics, _ = timed(
        "optics error, printed lenses, default viewer (`optimize`'s default), fastest of 3",
        reps=3,
        error_model="optics",
        transfer=transfer,
        viewing=viewing,
    )
    peak_optics = peak_rss_gb()
    timed("optics, every direction alike (`--viewer-distance-mm inf`)", error_model="optics", transfer=transfer)
    # what a pinhole-only simulation of the same print costs (issue: no more than its solve)
    from dataclasses import replace as _replace

    from lenticad.layout import Sampling
    from lenticad.simulation.scene import EFFECTS, Scene, validate_scene
    from lenticad.simulation.simulator import simulate_views
    from lenticad.solver.lenses import lens_designs

    profile = load_profile()
    sim_layout = _replace(
        layout,
        sampling=Sampling(cols, rows, U, 3, profile.pixel_pitch_mm, profile.scanline_height_mm, profile.fov_deg),
        values="srgb",
    )
    designs = lens_designs(sim_layout, profile)
    off = [{"effect": e, "on": False, "reason": "benchmark"} for e in EFFECTS]
    sim_times = {}
    for views in (1, 9):
        t = time.perf_counter()
        simulate_views(sim_layout, profile, validate_scene(Scene(views=views, appearance="ideal")), designs, off)
        sim_times[views] = time.perf_counter() - t
    timed("window k=1", window=1)
    timed("window k=2", window=2)
    timed("weight a=0.5 (paper)", weight=0.5)
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    t_one, _ = timed("pinhole, 1 thread, fastest of 3", reps=3)
    t_optics_one, _ = timed("optics, 1 thread", error_model="optics", transfer=transfer, viewing=viewing)
    numba.set_num_threads(before)

    # plainest correct implementation vs the fast one, on the same subset
    sub_rows, sub_cols = 2, 240
    t = time.perf_counter()
    for r in range(sub_rows):
        naive_distribute_scanline(grid[:, r, :sub_cols].astype(np.float64), widths)
    t_naive = time.perf_counter() - t
    sub = np.ascontiguousarray(grid[:, :sub_rows, :sub_cols])
    reps = 50
    t = time.perf_counter()
    for _ in range(reps):
        distribute(sub, widths, progress=False)
    t_fast_sub = (time.perf_counter() - t) / reps
    naive_full = t_naive * (rows * cols) / (sub_rows * sub_cols)

    lines = [
        "## Solver (`benchmarks/bench_solver.py`)",
        "",
        machine_line(),
        f"Problem: {cols} x {rows} display pixels, RGB, U = {U} angular samples, "
        f"{len(widths)} candidate widths {list(widths)} px; input grid float32, {grid.nbytes / 1e9:.2f} GB "
        f"(generated in {t_gen:.1f} s, not counted).",
        "",
        "| setting | solve time (s) | mean lens width (px) | PSNR (dB) |",
        "|---|---:|---:|---:|",
    ]
    for label, dt, lay in rows_out:
        from lenticad.layout import psnr_db

        lines.append(f"| {label} | {dt:.2f} | {np.mean(lay.widths):.2f} | {psnr_db(lay.mse()):.2f} |")
    lines += [
        "",
        f"- Peak resident memory: {peak_before:.2f} GB with the input grid built, **{peak_main:.2f} GB** after the "
        f"default solve, {peak_rss_gb():.2f} GB after every row of the table (without a window each thread holds "
        "one scanline's error tables; windowed solves hold one block of 32 scanlines' tables at a time).",
        f"- Pinhole solve: **{t_main:.2f} s** on 2 threads (of its 9 solves: median "
        f"{np.median(spread[pinhole_label]):.2f} s, slowest {max(spread[pinhole_label]):.2f} s), {t_one:.2f} s on "
        "1 thread (target: <= 1 s, moonshot 0.5 s).",
        f"- Optics solve: **{t_optics:.2f} s** on 2 threads, {t_optics_one:.2f} s on 1 thread (target: <= 10 s), peak "
        f"{peak_optics:.2f} GB; its transfer matrices (printed lenses, {len(transfer)} widths, 64 rays x 8 angles "
        f"per sample; designs from the cache) took {t_transfer:.2f} s more.",
        f"- Pinhole-only simulation of the same print (`simulate_views`, no effects): {sim_times[1]:.2f} s for one "
        f"viewer position, {sim_times[9]:.2f} s for nine (the solve: {t_main:.2f} s).",
        f"- Plainest correct implementation (`naive_distribute_scanline`) on {sub_rows} scanlines x {sub_cols} "
        f"columns: {t_naive:.2f} s; the fast solver on the same subset: {t_fast_sub * 1e3:.2f} ms "
        f"(**{t_naive / t_fast_sub:.0f}x**). Extrapolated linearly to the full problem the plain version would "
        f"take {naive_full / 3600:.1f} h, **{naive_full / t_main:.0f}x** the fast solve.",
        "",
        f"Rerun: `python benchmarks/bench_solver.py` (measured {time.strftime('%Y-%m-%d')}).",
    ]
    text = "\n".join(lines)
    print(text)
    if not args.quick:
        update_section("bench_solver", text)


if __name__ == "__main__":
    main()
