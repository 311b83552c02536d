"""Solve and export time and peak memory against print area, local executor vs a 2-worker Dask cluster.

    python benchmarks/bench_scale.py            # both parts; updates the bench_scale and bench_scale_export sections
    python benchmarks/bench_scale.py --solve    # the streaming solve only
    python benchmarks/bench_scale.py --export   # the export only
    python benchmarks/bench_scale.py --quick    # the two smallest prints of each part, prints only

Solve: the light field is synthetic (textured layers at four depths), written block by block into a
memory-mapped uint8 .npy at print resolution (one input row per scanline, one input column per
print column) with 100 views, so it is never held in memory. The solve streams it within a memory
budget of 1 GB per block process (``--memory-gb 1``: wider prints get shorter blocks; U = 25, the
profile's 13 widths). Peak memory is the largest resident set of any process that solved a block
(``peak_memory.json``), the input's size beside it.

Export: synthetic layouts (random widths from the profile's candidates, smooth colours) exported in
as by default (STEP per material, 3MF, STLs at 1 um) by ``export_print``, each run in a fresh
subprocess so its memory is its own: the main process (gray, thicknesses, lens designs, the tile
plan) and the largest task process. The billboard (3 x 2 m) is planned in full and two of its tiles
exported (``--tiles``); its whole-print time is extrapolated from them and says so.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import machine_line, update_section  # noqa: E402

from lenticad.profiles import load_profile  # noqa: E402
from lenticad.streaming import optimize_streaming  # noqa: E402

VIEWS = 100
MEMORY_GB = 1.0


def write_lightfield(path: Path, rows: int, cols: int, seed: int = 0) -> None:
    lf = np.lib.format.open_memmap(path, mode="w+", dtype=np.uint8, shape=(VIEWS, rows, cols, 3))
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, size=(rows, cols // 4 + 64, 3), dtype=np.uint8).repeat(4, axis=1)
    depth = (np.arange(cols) // 240 % 4 - 1.5) * 0.25
    x = np.arange(cols)
    for v in range(VIEWS):
        shift = np.clip(np.rint(x + 128 + depth * (v - VIEWS / 2)).astype(int), 0, base.shape[1] - 1)
        lf[v] = base[:, shift]
    lf.flush()
    del lf


EXPORT_SIZES = [(972, 24), (972, 48), (1944, 48)]  # columns x scanlines: 486 mm wide is the tray less margins
BILLBOARD = (6000, 800)


def export_one(spec: dict) -> dict:
    """Run in a fresh subprocess: export one synthetic layout, report times and memory."""
    from bench_export import train_layout

    from lenticad.cad.export import export_print
    from lenticad.executors import peak_rss_mb

    profile = load_profile()
    m = profile.margin_mm
    layout = train_layout(
        profile, spec["cols"] * profile.pixel_pitch_mm + 2 * m, spec["rows"] * profile.scanline_height_mm + 2 * m
    )
    out = Path(spec["out"])
    tiles = set(spec["tiles"]) if spec.get("tiles") is not None else None
    t = time.perf_counter()
    if spec["executor"] == "dask":
        from lenticad.executors import DaskCluster

        with DaskCluster("local", workers=2) as cluster:
            t = time.perf_counter()
            manifest = export_print(layout, profile, out, jobs=2, map_tasks=cluster, tiles=tiles)
    else:
        manifest = export_print(layout, profile, out, jobs=2, tiles=tiles)
    dt = time.perf_counter() - t
    files = {k: v["sha256"] for st in manifest["strips"] for k, v in st["files"].items()}
    return {
        "wall_s": dt,
        "prepare_s": manifest["prepare_s"],
        "tiles": manifest["tiles"],
        "main_peak_mb": peak_rss_mb(),
        "task_peak_mb": manifest["largest_task_process_peak_rss_mb"],
        "bytes": sum(v["bytes"] for st in manifest["strips"] for v in st["files"].values()),
        "sha": hashlib.sha256(json.dumps(sorted(files.items())).encode()).hexdigest(),
    }


def run_export(spec: dict) -> dict:
    import subprocess

    res = subprocess.run([sys.executable, __file__, "--export-one", json.dumps(spec)], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-4000:])
    shutil.rmtree(spec["out"], ignore_errors=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def export_part(quick: bool) -> None:
    profile = load_profile()
    root = Path(tempfile.mkdtemp(prefix="lenticad-scale-export-"))
    rows = []
    sizes = EXPORT_SIZES[: 2 if quick else len(EXPORT_SIZES)]
    try:
        for cols, nrows in sizes:
            area = cols * profile.pixel_pitch_mm * nrows * profile.scanline_height_mm / 1e6
            got = {}
            for ex in ("local", "dask"):
                got[ex] = run_export(
                    {"cols": cols, "rows": nrows, "executor": ex, "out": str(root / f"{cols}_{nrows}_{ex}")}
                )
                print(cols, nrows, ex, got[ex], flush=True)
            for ex, r in got.items():
                rows.append(
                    (
                        f"{cols} x {nrows}",
                        area,
                        "local (2 processes)" if ex == "local" else "dask (2 workers)",
                        r,
                        r["sha"] == got["local"]["sha"],
                        None,
                    )
                )
        if not quick:
            cols, nrows = BILLBOARD
            area = cols * profile.pixel_pitch_mm * nrows * profile.scanline_height_mm / 1e6
            r = run_export(
                {"cols": cols, "rows": nrows, "executor": "local", "tiles": [0, 1], "out": str(root / "billboard")}
            )
            print("billboard", r, flush=True)
            per_tile = (r["wall_s"] - r["prepare_s"]) / 2
            rows.append(
                (
                    f"{cols} x {nrows} (billboard), tiles 0-1 of {r['tiles']['total']}",
                    area,
                    "local (2 processes)",
                    r,
                    None,
                    r["prepare_s"] + per_tile * r["tiles"]["total"],
                )
            )
    finally:
        shutil.rmtree(root, ignore_errors=True)
    lines = [
        "## Large prints, export (`benchmarks/bench_scale.py --export`)",
        "",
        machine_line(),
        "The default export: STEP per material, 3MF, STLs at 1 um. Each run in a fresh subprocess; "
        "tiles fit the 490 x 390 mm tray (strips of at most 120 mm).",
        "",
        "| print (columns x scanlines) | area (m²) | tiles (strips x columns) | executor | export (s) | s per m² | "
        "of which planning (s) | peak main process (MB) | peak task process (MB) | files (MB) | identical to local |",
        "|---|---:|---|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for size, area, label, r, same, extrapolated in rows:
        tl = r["tiles"]
        tiles = f"{tl['total']} ({tl['row_strips']} x {tl['columns']})"
        if extrapolated is None:
            lines.append(
                f"| {size} | {area:.3f} | {tiles} | {label} | {r['wall_s']:.1f} | {r['wall_s'] / area:.0f} | "
                f"{r['prepare_s']:.1f} | {r['main_peak_mb']:.0f} | {r['task_peak_mb']:.0f} | {r['bytes'] / 1e6:.0f} | "
                f"{'yes' if same else 'NO'} |"
            )
        else:
            lines.append(
                f"| {size} | {area:.3f} | {tiles} | {label} | {r['wall_s']:.1f} for 2 tiles; whole print "
                f"**{extrapolated / 3600:.1f} h extrapolated** | {extrapolated / area:.0f} (extrapolated) | "
                f"{r['prepare_s']:.1f} | {r['main_peak_mb']:.0f} | {r['task_peak_mb']:.0f} | "
                f"{r['bytes'] / 1e6:.0f} (2 tiles) | - |"
            )
    lines += [
        "",
        "Reading: once there are more tiles than cores, export time grows with the number of tiles, i.e. "
        "linearly with area (one tile's mesh task is the long pole, so 1 and 2 tiles take about as long on 2 "
        "cores). A task process's memory follows its tile's size (bounded by the tray and the strip length: "
        "the billboard's tiles are 45 x 857 pixels, the 972-column prints' 24 x 972), not the print's area. "
        "The main process holds the layout, the whole-print Color2Gray solve and the tile plan; it grows with "
        "the print (the lower bound of what a whole-print colour-to-gray needs), not with the geometry.",
        "",
        f"Rerun: `python benchmarks/bench_scale.py --export` (measured {time.strftime('%Y-%m-%d')}).",
    ]
    text = "\n".join(lines)
    print(text)
    if not quick:
        update_section("bench_scale_export", text)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--solve", action="store_true")
    ap.add_argument("--export", action="store_true")
    ap.add_argument("--export-one", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.export_one is not None:
        print(json.dumps(export_one(json.loads(args.export_one))))
        return
    if args.solve or not args.export:
        solve_part(args.quick)
    if args.export or not args.solve:
        export_part(args.quick)


def solve_part(quick: bool) -> None:
    profile = load_profile()
    sizes = [(1000, 200), (2000, 400), (4000, 800), (6000, 800)][: 2 if quick else 4]
    from lenticad.executors import DaskCluster

    rows_out = []
    root = Path(tempfile.mkdtemp(prefix="lenticad-scale-"))
    try:
        with DaskCluster("local", workers=2) as cluster:
            for cols, rows in sizes:
                src = root / f"lf_{cols}x{rows}.npy"
                write_lightfield(src, rows, cols)
                kw = dict(
                    width_mm=cols * profile.pixel_pitch_mm,
                    height_mm=rows * profile.scanline_height_mm,
                    block_rows=None,
                    memory_gb=MEMORY_GB,
                )
                results = {}
                for label, mapper in (("local", None), ("dask (2 workers)", cluster)):
                    work = root / f"work_{cols}_{label[:4]}"
                    t = time.perf_counter()
                    layout = optimize_streaming(src, profile, work, map_blocks=mapper, **kw)
                    dt = time.perf_counter() - t
                    mem = json.loads((work / "peak_memory.json").read_text())
                    results[label] = (dt, mem["largest_block_process_peak_rss_mb"], layout, mem["block_rows"])
                same = results["local"][2].pixels.tobytes() == results["dask (2 workers)"][2].pixels.tobytes()
                area = cols * profile.pixel_pitch_mm * rows * profile.scanline_height_mm / 1e6
                for label, (dt, peak, _, br) in results.items():
                    rows_out.append((f"{cols} x {rows}", area, label, dt, peak, src.stat().st_size / 1e9, same, br))
                src.unlink()
    finally:
        shutil.rmtree(root, ignore_errors=True)
    lines = [
        "## Large prints, streaming (`benchmarks/bench_scale.py`)",
        "",
        machine_line(),
        f"Synthetic light fields of {VIEWS} views (uint8, memory-mapped), memory budget {MEMORY_GB:g} GB per block "
        "process (the block size follows from it), U = 25, 13 widths.",
        "",
        "| print (columns x scanlines) | area (m²) | executor | scanlines per block | solve (s) | s per m² | "
        "peak RSS of a block process (MB) | input on disk (GB) | identical to local |",
        "|---|---:|---|---:|---:|---:|---:|---:|---|",
    ]
    for size, area, label, dt, peak, gb, same, br in rows_out:
        lines.append(
            f"| {size} | {area:.2f} | {label} | {br} | {dt:.1f} | {dt / area:.1f} | {peak:.0f} | {gb:.2f} | "
            f"{'yes' if same else 'NO'} |"
        )
    lines += [
        "",
        "For the local executor the block process is this benchmark's own process (its peak includes the "
        "light-field generation's); Dask's are its workers.",
        "",
        f"Rerun: `python benchmarks/bench_scale.py --solve` (measured {time.strftime('%Y-%m-%d')}).",
    ]
    text = "\n".join(lines)
    print(text)
    if not quick:
        update_section("bench_scale", text)


if __name__ == "__main__":
    main()
