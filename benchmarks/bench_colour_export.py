"""A colour print's export at the paper's train scale (490 x 202 mm): its time, its files' sizes, and the memory
of the voxel slice stack (bounded by a few slices, whatever the print's height).

    python benchmarks/bench_colour_export.py --fresh    # a fresh clone, empty numba and lens caches
    python benchmarks/bench_colour_export.py            # this tree's caches; updates the RESULTS section
    python benchmarks/bench_colour_export.py --quick    # a 490 x 40 mm slice, prints only

The layout is bench_export.py's synthetic train layout (random widths from the profile's candidates, smooth
random colours), exported with the `polyjet_colour` profile by the real export (`export_print`, two worker
processes): the meshes, STEP, the colour 3MF and the slice stack in parts of consecutive layers, joined per strip.
The slice stack's memory is measured separately, in a process of its own per run: the first 32, then the first
128 slices of strip 0 (the layers up through the image planes: colour, white and clear); a stack whose memory grew
with its slices would show it.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _fresh import rerun_fresh  # noqa: E402
from _results import machine_line, update_section  # noqa: E402
from bench_export import train_layout  # noqa: E402

from lenticad.cad.export import export_print, prepare  # noqa: E402
from lenticad.profiles import load_profile  # noqa: E402


def _slice_memory(args) -> tuple[float, float, int, int]:
    """(seconds, peak resident GB of this process, slices written, one slice's RGBA bytes) of writing strip 0's
    first ``count`` slices (run in a fresh process)."""
    height, count, out = args
    from lenticad.cad.slices import strip_grid, write_slice_part
    from lenticad.fabricate.colour_plane import halftone_stacks, voxel_rows_per_scanline

    profile = load_profile("polyjet_colour")
    fab = prepare(train_layout(profile, 490.0, height), profile)
    strip = fab.strips[0]
    grid = strip_grid(fab.geometry, strip, profile)
    layers = (0, min(count, grid.layers))
    t = time.perf_counter()
    stack, _ = halftone_stacks(fab.pixels_linear, profile, rows=(strip.row_start, strip.row_end))
    sub = fab.geometry.for_strip(strip)
    write_slice_part(Path(out), sub, strip, profile, stack, voxel_rows_per_scanline(profile), layers)
    dt = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
    return dt, peak, layers[1], grid.nx * grid.ny * 4


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--fresh", action="store_true", help="run in a fresh clone with empty caches")
    args = ap.parse_args()
    if args.fresh:
        raise SystemExit(rerun_fresh(Path(__file__), ["--quick"] if args.quick else []))
    profile = load_profile("polyjet_colour")
    height = 40.0 if args.quick else 202.0
    layout = train_layout(profile, 490.0, height)
    out = Path(tempfile.mkdtemp(prefix="lenticad-colour-bench-"))
    try:
        t = time.perf_counter()
        man = export_print(layout, profile, out, name="train", jobs=2)
        wall = time.perf_counter() - t
        sizes: dict[str, int] = {}
        for st in man["strips"]:
            for key, f in st["files"].items():
                sizes[key] = sizes.get(key, 0) + f["bytes"]
        stacks = [json.loads(_manifest_of(out / st["files"]["slices"]["path"])) for st in man["strips"]]
    finally:
        shutil.rmtree(out, ignore_errors=True)
    strips = man["strips"]
    work = {k: sum(s["timings_s"].get(k, 0.0) for s in strips) for k in strips[0]["timings_s"]}
    ctx = multiprocessing.get_context("spawn")
    mem = []
    scratch = Path(tempfile.mkdtemp(prefix="lenticad-colour-mem-"))
    try:
        for count in (32, 128):
            with ctx.Pool(1) as pool:
                mem.append(pool.apply(_slice_memory, ((height, count, str(scratch / f"m{count}.zip")),)))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    ip = man["image_plane"]
    lines = [
        "## Colour print export (`benchmarks/bench_colour_export.py`)",
        "",
        machine_line(),
        f"Print: 490 x {height:g} mm with margins, {layout.sampling.columns} x {layout.rows} pixels of 0.5 x 2.5 mm "
        f"(bench_export.py's synthetic layout), profile `polyjet_colour`: a {ip['colour_layer_mm']} mm colour layer "
        f"over {ip['white_layer_mm']} mm of white under every pixel, {ip['pixels_out_of_gamut']:,} of "
        f"{ip['pixels']:,} pixels out of the printer's gamut. {len(strips)} strip(s), 2 worker processes.",
        "",
        f"Whole export (meshes, STEP, 3MF, colour 3MF, slice stacks): **{wall:.1f} s** wall, the largest process "
        f"peaking at {man['largest_task_process_peak_rss_mb'] / 1e3:.2f} GB. Work summed over strips and parts:",
        "",
        "| stage | s |",
        "|---|---:|",
    ]
    lines += [f"| {k} | {v:.1f} |" for k, v in work.items()]
    lines += ["", "| file | total size (MB) |", "|---|---:|"]
    lines += [f"| {k} | {v / 1e6:.1f} |" for k, v in sorted(sizes.items())]
    slices = sum(s["slices"] for s in stacks)
    lines += [
        "",
        f"Slice stacks: {slices} PNG slices in {len(stacks)} zip(s), "
        + ", ".join(f"{s['size_px'][0]} x {s['size_px'][1]} voxels" for s in stacks)
        + f" at {stacks[0]['voxel_xy_mm']} mm, {stacks[0]['layer_mm']} mm layers.",
        "",
        f"Memory of the slice stack (strip 0 in a process of its own; one slice as RGBA is {mem[0][3] / 1e6:.0f} MB):",
        "",
        "| slices written | s | peak resident (GB) |",
        "|---:|---:|---:|",
    ]
    lines += [f"| {n} | {dt:.1f} | {peak:.2f} |" for dt, peak, n, _ in mem]
    lines += [
        "",
        f"Between {mem[0][2]} and {mem[1][2]} slices the peak changed by {mem[1][1] - mem[0][1]:+.2f} GB while "
        f"{mem[1][2] - mem[0][2]} more slices of {mem[0][3] / 1e6:.0f} MB each were written (made and written one "
        "at a time, the profiles rasterised 16 layers at a time).",
        "",
        f"Rerun: `python benchmarks/bench_colour_export.py --fresh` (measured {time.strftime('%Y-%m-%d')}).",
    ]
    text = "\n".join(lines)
    print(text)
    if not args.quick:
        update_section("bench_colour_export", text)


def _manifest_of(path: Path) -> str:
    import zipfile

    with zipfile.ZipFile(path) as zf:
        return zf.read("manifest.json").decode()


if __name__ == "__main__":
    main()
