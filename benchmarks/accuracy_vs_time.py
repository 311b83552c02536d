"""What accuracy costs in time, across the pipeline, on the shipped sample `wall_and_discs`.

    python benchmarks/accuracy_vs_time.py      # updates the accuracy_vs_time section of benchmarks/RESULTS.md

One row per setting: its accuracy figure, wall time, and peak traced memory (tracemalloc: numpy and
Python allocations; numba's scratch inside kernels is not traced). Solver rows: PSNR of the pinhole
reproduction against the resampled input. Lens rows: rms focus error rechecked with 513 rays.
CAD rows: measured chordal deviation and file sizes. Simulation rows: mean PSNR of the simulated views
against the input light field seen from the same positions. Larger-scale tables: bench_solver,
bench_lenses, bench_export.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import machine_line, update_section  # noqa: E402

from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.layout import psnr_db  # noqa: E402
from lenticad.pipeline import prepare  # noqa: E402
from lenticad.solver import distribute  # noqa: E402

SAMPLE = Path(__file__).resolve().parent.parent / "samples" / "wall_and_discs"


def measure(fn):
    tracemalloc.start()
    t = time.perf_counter()
    out = fn()
    dt = time.perf_counter() - t
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return out, dt, peak / 1e6


def main() -> None:
    profile = load_profile()
    lf = load_lightfield(SAMPLE)
    rows = []
    prob = prepare(lf, profile, width_mm=96.0)
    distribute(prob.grid[:, :2], prob.widths, progress=False)  # JIT warm-up
    distribute(prob.grid[:, :2], prob.widths, weight=0.5, window=1, progress=False)
    distribute(prob.grid[:, :2].astype(np.float32), prob.widths, progress=False)  # the float32 specialisation

    def solve(grid=prob.grid, **kw):
        return distribute(grid, prob.widths, progress=False, sampling=prob.sampling, **kw)

    for label, kw, grid in [
        ("exact error, float64 (default)", {}, prob.grid),
        ("input float32", {}, prob.grid.astype(np.float32)),
        ("window k = 1", {"window": 1}, prob.grid),
        ("window k = 3", {"window": 3}, prob.grid),
        ("weight a = 0.5 (paper)", {"weight": 0.5}, prob.grid),
        ("weight a = 0.2", {"weight": 0.2}, prob.grid),
    ]:
        lay, dt, mb = measure(lambda: solve(grid, **kw))
        rows.append(("solver", label, f"PSNR {psnr_db(lay.mse()):.2f} dB", dt, mb))
    for filt in ("cubic", "linear", "box", "lanczos3"):

        def job():
            p = prepare(lf, profile, width_mm=96.0, filter=filt)
            return p, solve(p.grid)

        (p, lay), dt, mb = measure(job)
        rows.append(
            ("solver", f"resampling filter {filt} (resample + solve)", f"PSNR {psnr_db(lay.mse()):.2f} dB", dt, mb)
        )

    import os

    from bench_lenses import run as lens_run

    from lenticad.solver.lenses import DesignSpec

    os.environ["LENTICAD_CACHE_DIR"] = tempfile.mkdtemp(prefix="lenticad-avt-")
    for label, spec in [
        ("aspheric, 10 views, 9 rays", DesignSpec(30.0, 1.47, 10, rays_per_view=9)),
        ("aspheric, 10 views, 33 rays (default)", DesignSpec(30.0, 1.47, 10)),
        ("aspheric, 10 views, 129 rays", DesignSpec(30.0, 1.47, 10, rays_per_view=129)),
        ("spherical, 10 views", DesignSpec(30.0, 1.47, 10, "spherical")),
        ("aspheric a4..a12, 10 views", DesignSpec(30.0, 1.47, 10, asphere_terms=5)),
        ("aspheric, 25 views", DesignSpec(30.0, 1.47, 25)),
    ]:
        (_, checked, _), dt, mb = measure(lambda: lens_run(spec))
        rows.append(("lens design", label, f"rms {checked:.4f} px", dt, mb))

    from lenticad.cad.export import export_print

    layout = solve()
    from dataclasses import replace

    layout = replace(layout, values=lf.encoding, profile=profile.to_dict())
    from lenticad.solver.lenses import lens_designs

    lens_designs(layout, profile)  # cache the designs outside the CAD rows
    for label, kw in [
        ("chordal 0.1 mm, meshes only", {"tolerance_mm": 0.1, "step": False}),
        ("chordal 0.01 mm, meshes only", {"tolerance_mm": 0.01, "step": False}),
        ("chordal 0.001 mm, meshes only", {"tolerance_mm": 0.001, "step": False}),
        ("STEP without pcurves (default), assembly", {}),
        ("STEP with pcurves, assembly", {"pcurves": True}),
    ]:
        out = Path(tempfile.mkdtemp(prefix="lenticad-avt-"))
        try:
            m, dt, mb = measure(lambda: export_print(layout, profile, out, jobs=1, gray="luminance", **kw))
            size = sum(f["bytes"] for s in m["strips"] for f in s["files"].values()) / 1e6
            dev = max(s["chordal_deviation_mm"] for s in m["strips"])
            rows.append(("CAD", label, f"deviation {dev:.1e} mm, files {size:.1f} MB", dt, mb))
        finally:
            shutil.rmtree(out, ignore_errors=True)

    from lenticad.simulate.scene import EFFECTS, Scene, validate_scene
    from lenticad.simulate.simulator import metrics, reference_views, simulate_views
    from lenticad.solver import landing

    designs = lens_designs(layout, profile)
    scene = validate_scene(
        Scene(viewer_distance_mm=400.0, path_mm=(-120.0, 120.0), views=7, vertical_offset_mm=60.0, appearance="ideal")
    )
    ref = reference_views(prob.grid, layout, profile, scene, gray=False)

    def sim_row(label, on, rays=16):
        landing._TABLES.clear()
        sc = replace(scene, rays_per_pixel=rays)
        dec = [{"effect": e, "on": e in on, "reason": "benchmark"} for e in EFFECTS]
        s, dt, mb = measure(lambda: simulate_views(layout, profile, sc, designs, dec))
        ps = [p for p in metrics(s.views, ref)["psnr_db"] if p is not None]
        rows.append(("simulation", label, f"PSNR {np.mean(ps):.2f} dB", dt, mb))

    sim_row("pinhole only", set())
    for e in ("fov_overflow", "baffles", "gray", "lenses"):
        sim_row(
            f"pinhole + {e}" + (" (a gray print against the colour input)" if e == "gray" else ""),
            {e} | ({"lenses"} if e == "lenses" else set()),
        )
    for rays in (4, 16, 64):
        sim_row(f"lenses, {rays} rays per pixel", {"lenses"}, rays)
    sim_row("lenses + dispersion", {"lenses", "dispersion"})
    sim_row("lenses + voxels", {"lenses", "voxels"})
    sim_row("every effect", {"lenses", "fov_overflow", "baffles", "dispersion", "voxels"})
    landing._TABLES.clear()
    sc = replace(scene, simulate="auto")
    s, dt, mb = measure(lambda: simulate_views(layout, profile, sc, designs))
    ps = [p for p in metrics(s.views, ref)["psnr_db"] if p is not None]
    chosen = ", ".join(d["effect"] for d in s.decisions if d["on"])
    rows.append(("simulation", f"auto (chose: {chosen})", f"PSNR {np.mean(ps):.2f} dB", dt, mb))

    s = layout.sampling
    lines = [
        "## Accuracy against time (`benchmarks/accuracy_vs_time.py`)",
        "",
        machine_line(),
        f"Sample `wall_and_discs` printed 96 mm wide: {s.columns} x {s.rows} pixels, U = {s.angular_samples}. "
        "Simulation scene: viewer 400 mm away and 60 mm above centre, moving -120 .. 120 mm, 7 views, colour pixels.",
        "",
        "| stage | setting | accuracy | time (s) | peak traced memory (MB) |",
        "|---|---|---|---:|---:|",
    ]
    lines += [f"| {a} | {b} | {c} | {d:.3f} | {e:.1f} |" for a, b, c, d, e in rows]
    lines += ["", f"Rerun: `python benchmarks/accuracy_vs_time.py` (measured {time.strftime('%Y-%m-%d')})."]
    lines.insert(-2, "")
    lines.insert(-2, "Plot: `benchmarks/accuracy_vs_time.png` (time of every row, grouped by stage).")
    text = "\n".join(lines)
    print(text)
    update_section("accuracy_vs_time", text)
    plot(rows, Path(__file__).resolve().parent / "accuracy_vs_time.png")


def plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = list(dict.fromkeys(r[0] for r in rows))
    fig, axes = plt.subplots(len(stages), 1, figsize=(8, 2.2 * len(stages)), dpi=110)
    for ax, stage in zip(axes, stages):
        sub = [r for r in rows if r[0] == stage]
        ax.barh([f"{r[1]}  [{r[2]}]" for r in sub], [r[3] for r in sub], color="tab:blue")
        ax.set_xscale("log")
        ax.set_title(stage, fontsize=9, loc="left")
        ax.tick_params(labelsize=6)
        ax.invert_yaxis()
    axes[-1].set_xlabel("time (s), log scale")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    main()
