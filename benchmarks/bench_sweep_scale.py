"""Does the direct sweep close every mesh of real-sized prints? The train-scale print (490 x 202 mm, the layout
of bench_export.py) and 20 seeded random train-scale layouts, exported (meshes, 3MF and STL; no STEP) with two
workers; per print the mesher of every strip's clear, black and _print.stl mesh (sweep, or the 3-D boolean
fallback) and the verdict of the independent checker ``../shared/tools/mesh_check.py`` on every STL and 3MF.

    python benchmarks/bench_sweep_scale.py            # this tree's caches
    python benchmarks/bench_sweep_scale.py --fresh    # a fresh clone, empty numba and lens caches
    python benchmarks/bench_sweep_scale.py --layouts 3   # fewer random layouts (prints only)

Each random layout draws its own width distribution (Dirichlet weights over the profile's candidate widths,
bare pixels included), its pixel values (smooth or raw uniform noise, so every black depth from none to the
profile's maximum occurs) and its seed; lens depths follow from the widths.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
from _fresh import rerun_fresh  # noqa: E402
from _results import machine_line, update_section  # noqa: E402
from bench_export import train_layout  # noqa: E402

from lenticad.layout import Layout  # noqa: E402
from lenticad.profiles import load_profile  # noqa: E402

# the project's ../shared beside this checkout (a --fresh clone in a temporary folder is told where, by _fresh)
MESH_CHECK = Path(os.environ.get("LENTICAD_MESH_CHECK", HERE.parent.parent / "shared" / "tools" / "mesh_check.py"))


def random_layout(profile, seed: int) -> Layout:
    """A train-scale layout with its own width distribution and gray (see the module docstring)."""
    rng = np.random.default_rng(1000 + seed)
    base = train_layout(profile, 490.0, 202.0, seed=seed)
    n, rows = base.sampling.columns, base.rows
    cands = np.array(profile.candidate_widths_px)
    p = rng.dirichlet(np.full(len(cands), 0.7))
    widths, offsets = [], [0]
    for _ in range(rows):
        total = 0
        while total < n:
            w = int(rng.choice(cands, p=p))
            w = w if total + w <= n else 1
            widths.append(w)
            total += w
        offsets.append(len(widths))
    pixels = rng.random((rows, n, 3))
    if seed % 2 == 0:
        from scipy import ndimage

        pixels = ndimage.gaussian_filter(pixels, (1, 3, 0))
        pixels = (pixels - pixels.min()) / (pixels.max() - pixels.min())
    return Layout(
        sampling=base.sampling,
        widths=np.asarray(widths, np.int32),
        row_offsets=np.asarray(offsets, np.int64),
        pixels=pixels,
        row_error=base.row_error,
        row_objective=base.row_objective,
        candidate_widths=base.candidate_widths,
        values="srgb",
    )


def check_files(folder: Path) -> str:
    """The independent checker's verdict on every STL and 3MF in ``folder`` ('skipped' without ../shared)."""
    if not MESH_CHECK.exists():
        return "skipped (../shared absent)"
    files = sorted(str(p) for p in folder.iterdir() if p.suffix in (".stl", ".3mf"))
    done = subprocess.run([sys.executable, str(MESH_CHECK), *files], capture_output=True, text=True)
    return f"pass ({len(files)} files)" if done.returncode == 0 else f"FAIL: {done.stdout[-300:]}"


def export_one(layout: Layout, profile) -> tuple[float, dict, str]:
    from lenticad.cad.export import export_print

    out = Path(tempfile.mkdtemp(prefix="lenticad-sweep-"))
    try:
        t = time.perf_counter()
        manifest = export_print(layout, profile, out, name="train", jobs=2, step=False)
        dt = time.perf_counter() - t
        return dt, manifest, check_files(out)
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--fresh", action="store_true", help="run in a fresh clone with empty caches")
    ap.add_argument("--layouts", type=int, default=20, help="random layouts besides the train-scale print")
    args = ap.parse_args()
    if args.fresh:
        raise SystemExit(rerun_fresh(Path(__file__), [f"--layouts={args.layouts}"]))
    profile = load_profile()
    prints = [("train-scale (bench_export.py)", train_layout(profile, 490.0, 202.0))]
    prints += [(f"random {seed}", random_layout(profile, seed)) for seed in range(args.layouts)]
    rows, swept_all, checked_all = [], True, True
    for label, layout in prints:
        dt, manifest, verdict = export_one(layout, profile)
        meshers = [m for s in manifest["strips"] for m in s["mesher"].values()]
        swept = sum(m == "sweep" for m in meshers)
        swept_all &= swept == len(meshers)
        checked_all &= verdict.startswith("pass")
        lenses = np.bincount(layout.widths)[2:].sum()
        rows.append(
            f"| {label} | {len(layout.widths) / layout.rows:.0f} | {lenses / len(layout.widths):.0%} | "
            f"{len(manifest['strips'])} | {swept} of {len(meshers)} | {verdict} | {dt:.1f} |"
        )
        print(rows[-1], flush=True)
    text = "\n".join(
        [
            "## The sweep at train scale (`benchmarks/bench_sweep_scale.py`)",
            "",
            machine_line(),
            "",
            f"{len(prints)} prints of 490 x 202 mm, meshes, 3MF and STL (no STEP), 2 worker processes. "
            f"**{'Every mesh swept' if swept_all else 'NOT every mesh swept'}**; the independent checker "
            f"(`../shared/tools/mesh_check.py`): **{'every file passes' if checked_all else 'NOT all pass'}**.",
            "",
            "| print | elements per scanline | lenses | strips | meshes swept (clear, black, _print) | "
            "mesh_check.py | export (s) |",
            "|---|---:|---:|---:|---:|---|---:|",
            *rows,
            "",
            "The first print's time includes compiling the mesh kernels in each worker when the caches are empty.",
            f"Rerun: `python benchmarks/bench_sweep_scale.py --fresh` (measured {time.strftime('%Y-%m-%d')}).",
        ]
    )
    print(text)
    if args.layouts == 20:
        update_section("bench_sweep_scale", text)
    if not (swept_all and checked_all):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
