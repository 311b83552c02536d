"""Export speed and size at the paper's train scale (490 x 202 mm, 0.5 x 2.5 mm pixels, ~150 lenses
per scanline), and what accuracy costs (chordal tolerance, STEP pcurves).

    python benchmarks/bench_export.py --fresh    # a fresh clone, empty numba and lens caches (README's figures)
    python benchmarks/bench_export.py            # this tree's caches; updates the bench_export section too
    python benchmarks/bench_export.py --quick    # a 490 x 40 mm slice, prints only

The layout is synthetic (random widths from the profile's candidates, ~150 elements per scanline,
smooth random colours), the export is the real one (`lenticad.cad.export.export_print`, two worker
processes). Peak memory is the largest resident set of this process and of any worker.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _fresh import rerun_fresh  # noqa: E402
from _results import machine_line, update_section  # noqa: E402

from lenticad.cad.export import export_print  # noqa: E402
from lenticad.layout import Layout, Sampling  # noqa: E402
from lenticad.profiles import load_profile  # noqa: E402


def train_layout(profile, width_mm: float, height_mm: float, seed: int = 0) -> Layout:
    rng = np.random.default_rng(seed)
    n = int(round((width_mm - 2 * profile.margin_mm) / profile.pixel_pitch_mm))
    rows = int(round((height_mm - 2 * profile.margin_mm) / profile.scanline_height_mm))
    cands = np.array(profile.candidate_widths_px)
    p = np.where(cands == 1, 3.0, 1.0) / np.where(cands == 1, 3.0, 1.0).sum() * 0 + 1.0
    p = p / p.sum()
    widths, offsets = [], [0]
    for _ in range(rows):
        total, line = 0, []
        while total < n:
            w = int(rng.choice(cands, p=p))
            w = min(w, n - total)
            if w not in cands:
                w = 1
            line.append(w)
            total += w
        widths += line
        offsets.append(len(widths))
    from scipy import ndimage

    pixels = ndimage.gaussian_filter(rng.random((rows, n, 3)), (1, 4, 0))
    pixels = (pixels - pixels.min()) / (pixels.max() - pixels.min())
    s = Sampling(
        columns=n,
        rows=rows,
        angular_samples=25,
        channels=3,
        pixel_pitch_mm=profile.pixel_pitch_mm,
        scanline_height_mm=profile.scanline_height_mm,
        fov_deg=profile.fov_deg,
    )
    z = np.zeros(rows)
    return Layout(
        sampling=s,
        widths=np.asarray(widths, np.int32),
        row_offsets=np.asarray(offsets, np.int64),
        pixels=pixels,
        row_error=z,
        row_objective=z,
        candidate_widths=tuple(int(c) for c in cands),
        values="srgb",
    )


def peak_gb() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(own, kids) / 1024**2


def run(layout, profile, **kw) -> tuple[float, dict]:
    out = Path(tempfile.mkdtemp(prefix="lenticad-bench-"))
    try:
        t = time.perf_counter()
        manifest = export_print(layout, profile, out, name="train", jobs=2, **kw)
        dt = time.perf_counter() - t
        sizes: dict[str, int] = {}
        for st in manifest["strips"]:
            for key, f in st["files"].items():
                kind = key.split("_")[0] if key != "step_assembly" else "step_assembly"
                kind = {"step": "STEP (per material)"}.get(kind, kind)
                sizes[kind] = sizes.get(kind, 0) + f["bytes"]
        manifest["_sizes"] = sizes
        return dt, manifest
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--fresh", action="store_true", help="run in a fresh clone with empty caches")
    args = ap.parse_args()
    if args.fresh:
        raise SystemExit(rerun_fresh(Path(__file__), ["--quick"] if args.quick else []))
    profile = load_profile()
    height = 40.0 if args.quick else 202.0
    layout = train_layout(profile, 490.0, height)
    elements = len(layout.widths) / layout.rows
    from lenticad.solver.lenses import lens_designs

    t = time.perf_counter()
    lens_designs(layout, profile)  # designs are cached: time them once, outside the export rows
    t_design = time.perf_counter() - t
    rows = []
    dt, man = run(layout, profile)
    rows.append(("default: STEP per material (no pcurves), 3MF + STL at 0.001 mm", dt, man, peak_gb()))
    lines = [
        "## Export (`benchmarks/bench_export.py`)",
        "",
        machine_line(),
        f"Print: 490 x {height:g} mm with margins, {layout.sampling.columns} x {layout.rows} pixels of 0.5 x 2.5 mm, "
        f"{elements:.0f} elements per scanline (synthetic layout), {len(man['strips'])} strip(s), 2 worker processes. "
        f"Lens designs (12 widths, cached afterwards): {t_design:.1f} s, not counted below. Meshers: "
        f"{sum(m == 'sweep' for s in man['strips'] for m in s['mesher'].values())} of "
        f"{sum(len(s['mesher']) for s in man['strips'])} meshes swept (the rest by the 3-D boolean).",
        "",
    ]
    strips = man["strips"]
    tm = {k: sum(s["timings_s"].get(k, 0.0) for s in strips) for k in ("mesh_s", "3mf_stl_s", "brep_s", "step_s")}
    area_m2 = man["print_mm"]["width"] * man["print_mm"]["depth"] / 1e6
    step_gb_m2 = man["_sizes"].get("STEP (per material)", 0) / 1e9 / area_m2
    lines += [
        f"Default export: **{dt:.1f} s** wall, peak resident memory **{rows[0][3]:.2f} GB** "
        f"(target: <= 60 s, <= 4 GB). Work summed over strips: meshes {tm['mesh_s']:.1f} s, 3MF+STL "
        f"{tm['3mf_stl_s']:.1f} s, STEP writing {tm['step_s']:.1f} s (lenticad's direct writer: no B-rep is "
        f"built). STEP: **{step_gb_m2:.2f} GB per m²** of print (target: <= 3).",
        "",
        "| file kind | total size (MB) |",
        "|---|---:|",
    ]
    lines += [f"| {k} | {v / 1e6:.1f} |" for k, v in sorted(man["_sizes"].items())]
    lines += [
        "",
        "### What accuracy costs",
        "",
        "| setting | wall time (s) | 3MF (MB) | STEP per material (MB) | triangles | measured chordal deviation (mm) |",
        "|---|---:|---:|---:|---:|---:|",
    ]

    def row(label, dt, m):
        tri = sum(s["materials"][mat]["triangles"] for s in m["strips"] for mat in ("clear", "black"))
        dev = max(s["chordal_deviation_mm"] for s in m["strips"])
        step = m["_sizes"].get("STEP (per material)", 0) / 1e6
        lines.append(f"| {label} | {dt:.1f} | {m['_sizes'].get('3mf', 0) / 1e6:.1f} | {step:.1f} | {tri} | {dev:.2e} |")

    for tol in (0.1, 0.01, 0.001):
        dt_t, m_t = run(layout, profile, tolerance_mm=tol, step=False)
        row(f"meshes only, chordal tolerance {tol} mm", dt_t, m_t)
    row("default: STEP per material without pcurves + meshes at 0.001 mm", dt, man)
    dt_a, m_a = run(layout, profile, assembly=True)
    row("STEP + the assembly STEP (--assembly) + meshes", dt_a, m_a)
    dt_o, m_o = run(layout, profile, step_writer="occt")
    row("STEP through OCCT's translator (--step-writer occt) + meshes", dt_o, m_o)
    to = {k: sum(s["timings_s"].get(k, 0.0) for s in m_o["strips"]) for k in ("brep_s", "step_s")}
    occt_gb_m2 = m_o["_sizes"].get("STEP (per material)", 0) / 1e9 / area_m2
    dt_p, m_p = run(layout, profile, pcurves=True)
    row("STEP with pcurves (--pcurves, through OCCT) + meshes at 0.001 mm", dt_p, m_p)
    lines += [
        "",
        f"OCCT's translator (`--step-writer occt`), work summed over strips: B-rep {to['brep_s']:.1f} s (including "
        f"each worker's build123d import), STEP writing {to['step_s']:.1f} s, {occt_gb_m2:.2f} GB per m²: the same "
        "solids (tests/cad/test_step_writer.py reads both back and compares them solid by solid).",
        "",
        f"Rerun: `python benchmarks/bench_export.py --fresh` (measured {time.strftime('%Y-%m-%d')}).",
    ]
    text = "\n".join(lines)
    print(text)
    if not args.quick:
        update_section("bench_export", text)


if __name__ == "__main__":
    main()
