"""Streaming solve time and peak memory against print area, local executor vs a 2-worker Dask cluster.

    python benchmarks/bench_scale.py            # updates the bench_scale section of benchmarks/RESULTS.md
    python benchmarks/bench_scale.py --quick    # the two smallest prints only, prints only

The light field is synthetic (textured layers at four depths), written block by block into a
memory-mapped uint8 .npy at print resolution (one input row per scanline, one input column per
print column) with 100 views, so it is never held in memory. The solve streams it in blocks of 64
scanlines (U = 25, the profile's 13 widths). Peak memory is the largest resident set of any process
that solved a block (``peak_memory.json``), the input's size beside it.
"""

from __future__ import annotations

import argparse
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    profile = load_profile()
    sizes = [(1000, 200), (2000, 400), (4000, 800), (6000, 800)][: 2 if args.quick else 4]
    from lenticad.executors import DaskCluster

    rows_out = []
    root = Path(tempfile.mkdtemp(prefix="lenticad-scale-"))
    try:
        with DaskCluster("local", workers=2) as cluster:
            for cols, rows in sizes:
                src = root / f"lf_{cols}x{rows}.npy"
                t = time.perf_counter()
                write_lightfield(src, rows, cols)
                t_gen = time.perf_counter() - t
                kw = dict(width_mm=cols * profile.pixel_pitch_mm, height_mm=rows * profile.scanline_height_mm, block_rows=64)
                results = {}
                for label, mapper in (("local", None), ("dask (2 workers)", cluster)):
                    work = root / f"work_{cols}_{label[:4]}"
                    t = time.perf_counter()
                    layout = optimize_streaming(src, profile, work, map_blocks=mapper, **kw)
                    dt = time.perf_counter() - t
                    import json

                    peak = json.loads((work / "peak_memory.json").read_text())["largest_block_process_peak_rss_mb"]
                    results[label] = (dt, peak, layout)
                same = results["local"][2].pixels.tobytes() == results["dask (2 workers)"][2].pixels.tobytes()
                area = cols * profile.pixel_pitch_mm * rows * profile.scanline_height_mm / 1e6
                for label, (dt, peak, _) in results.items():
                    rows_out.append((f"{cols} x {rows}", area, label, dt, peak, src.stat().st_size / 1e9, same, t_gen))
                src.unlink()
    finally:
        shutil.rmtree(root, ignore_errors=True)
    lines = ["## Large prints, streaming (`benchmarks/bench_scale.py`)", "", machine_line(),
             f"Synthetic light fields of {VIEWS} views (uint8, memory-mapped), blocks of 64 scanlines, U = 25, 13 widths.", "",
             "| print (columns x scanlines) | area (m²) | executor | solve (s) | s per m² | peak RSS of a block process (MB) | input on disk (GB) | identical to local |",
             "|---|---:|---|---:|---:|---:|---:|---|"]
    for size, area, label, dt, peak, gb, same, _ in rows_out:
        lines.append(f"| {size} | {area:.2f} | {label} | {dt:.1f} | {dt / area:.1f} | {peak:.0f} | {gb:.2f} | {'yes' if same else 'NO'} |")
    lines += ["", "Export is not in this table: a print wider than the tray (490 mm) would need strips across x as well, "
              "which the exporter does not make yet.", "",
              f"Rerun: `python benchmarks/bench_scale.py` (measured {time.strftime('%Y-%m-%d')})."]
    text = "\n".join(lines)
    print(text)
    if not args.quick:
        update_section("bench_scale", text)


if __name__ == "__main__":
    main()
