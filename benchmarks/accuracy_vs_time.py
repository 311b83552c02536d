"""What accuracy costs in time, stage by stage, each scored against that stage's converged reference.

    python benchmarks/accuracy_vs_time.py            # updates its section of RESULTS.md and the PNG (< 10 min, 2 cores)
    python benchmarks/accuracy_vs_time.py --quick    # fewer, cheaper rows; writes into --out (default: a temp folder)

Every row is one setting of a knob that trades accuracy for time, on the shipped sample `wall_and_discs`
printed 96 mm wide:

* **simulation** (every effect: lenses, overflow, baffles, dispersion, voxels): rays per pixel and
  landing-table angle steps. Accuracy: mean PSNR of the simulated views against the converged
  simulation (many rays and angle steps); the reference's self-consistency is its PSNR against a
  run with half its rays. The pinhole row (no effects) is scored against the same reference.
* **trace** (the physical trace of the print as exported, printed gray, default viewer): rays per pixel,
  and the lens arcs exact or as meshed at the export's 1 um tolerance. Accuracy: mean PSNR of the traced
  views against a trace with many rays per pixel; its self-consistency is its PSNR against half its rays.
* **lens design** (aspheric, 10 views): rays per view in the optimisation. Accuracy: the design's rms
  focus error checked by a dense trace, in excess of the converged design's (many rays per view).
* **CAD** (meshes): chordal tolerance. Accuracy: the mesh's measured deviation from the exact lens
  sag (the B-rep is exact: its own sag error is below 1e-12 mm).
* **solver**: the optics model's rays per angular sample, and float32 input. Accuracy: the layout's
  PSNR under the converged optics model (transfer matrices traced with many rays), in dB lost
  against the layout the converged model itself picks.

Times are wall times on this machine (fresh caches for the stage measured: designs are redone for
the lens rows, landing tables and transfer matrices are rebuilt for every row).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
from _results import machine_line, update_section  # noqa: E402

from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.layout import psnr_db  # noqa: E402
from lenticad.pipeline import prepare  # noqa: E402
from lenticad.solver import distribute  # noqa: E402

SAMPLE = HERE.parent / "samples" / "wall_and_discs"


class Row(NamedTuple):
    """One measured setting of a stage's knob."""

    stage: str
    setting: str
    value: float
    unit: str
    seconds: float
    default: bool = False


def timed(fn, repeat: int = 1):
    """``fn()``'s result and its wall time (the best of ``repeat`` runs: sub-second rows are noisy)."""
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return out, best


def simulation_rows(layout, profile, grid, quick: bool) -> tuple[list[Row], str]:
    from lenticad.optics import landing
    from lenticad.simulation.scene import EFFECTS, Scene, validate_scene
    from lenticad.simulation.simulator import metrics, simulate_views
    from lenticad.solver.lenses import lens_designs

    designs = lens_designs(layout, profile)
    every = {"lenses", "fov_overflow", "baffles", "dispersion", "voxels"}
    scene = validate_scene(
        Scene(viewer_distance_mm=400.0, path_mm=(-120.0, 120.0), views=7, vertical_offset_mm=60.0, appearance="ideal")
    )

    def run(rays, angles, on, repeat=1 if quick else 3):
        sc = replace(scene, rays_per_pixel=rays, angle_steps=angles)
        dec = [{"effect": e, "on": e in on, "reason": "benchmark"} for e in EFFECTS]

        def once():
            landing._TABLES.clear()  # the landing tables are part of the cost
            return simulate_views(layout, profile, sc, designs, dec).views

        return timed(once, repeat)

    ref_rays, ref_angles = (64, 961) if quick else (256, 1921)
    ref, t_ref = run(ref_rays, ref_angles, every, 1)
    half, _ = run(ref_rays // 2, ref_angles, every, 1)

    def score(views):
        ps = [p for p in metrics(views, ref)["psnr_db"] if p is not None]
        return float(np.mean(ps)) if ps else float("inf")

    self_db = score(half)
    settings = [(4, 481), (16, 481), (16, 121)] if quick else [(4, 481), (16, 121), (16, 481), (64, 481), (16, 1921)]
    rows = []
    views, dt = run(16, 481, set())
    rows.append(Row("simulation", "pinhole (no effects)", score(views), "dB", dt))
    for rays, angles in settings:
        views, dt = run(rays, angles, every)
        default = (rays, angles) == (16, 481)
        rows.append(Row("simulation", f"{rays} rays/pixel, {angles} angles", score(views), "dB", dt, default))
    note = (
        f"simulation reference: every effect, {ref_rays} rays per pixel, {ref_angles} angle steps ({t_ref:.1f} s); "
        f"against {ref_rays // 2} rays it scores {self_db:.1f} dB"
    )
    return rows, note


def trace_rows(layout, profile, quick: bool) -> tuple[list[Row], str]:
    from lenticad.simulation.scene import Scene, validate_scene
    from lenticad.simulation.simulator import metrics
    from lenticad.simulation.trace import trace_views
    from lenticad.solver.lenses import lens_designs

    designs = lens_designs(layout, profile)
    scene = validate_scene(Scene(views=9, gray="luminance"))

    def run(rays, exact=True, repeat=1 if quick else 3):
        sc = replace(scene, rays_per_pixel=rays)
        return timed(lambda: trace_views(layout, profile, sc, designs, exact=exact).views_linear, repeat)

    ref_rays = 32 if quick else 128
    ref, t_ref = run(ref_rays, repeat=1)
    half, _ = run(ref_rays // 2, repeat=1)

    def score(views):
        ps = [p for p in metrics(views, ref)["psnr_db"] if p is not None]
        return float(np.mean(ps)) if ps else float("inf")

    rows = []
    for rays in (2, 4, 16) if quick else (2, 4, 8, 16, 32):
        views, dt = run(rays)
        rows.append(Row("trace", f"{rays} rays/pixel, exact arcs", score(views), "dB", dt, rays == 16))
    views, dt = run(16, exact=False)
    rows.append(Row("trace", "16 rays/pixel, arcs meshed at 1 um", score(views), "dB", dt))
    note = (
        f"trace reference: {ref_rays} rays per pixel, exact arcs ({t_ref:.1f} s); against {ref_rays // 2} rays it "
        f"scores {score(half):.1f} dB"
    )
    return rows, note


def lens_rows(quick: bool) -> tuple[list[Row], str]:
    from lenticad.solver.lenses import DesignSpec, design_lens, evaluate_design

    saved = os.environ.get("LENTICAD_CACHE_DIR")
    os.environ["LENTICAD_CACHE_DIR"] = tempfile.mkdtemp(prefix="lenticad-avt-")  # every design afresh
    try:
        return _lens_rows(quick, design_lens, DesignSpec, evaluate_design)
    finally:
        if saved is None:
            os.environ.pop("LENTICAD_CACHE_DIR", None)
        else:
            os.environ["LENTICAD_CACHE_DIR"] = saved


def _lens_rows(quick, design_lens, DesignSpec, evaluate_design):
    dense = 1025 if quick else 4097

    def checked(d, rays=dense):
        return float(np.sqrt(np.mean(evaluate_design(d, rays_per_view=rays) ** 2)))

    ref_rays = 129 if quick else 257
    ref, t_ref = timed(lambda: design_lens(DesignSpec(30.0, 1.47, 10, rays_per_view=ref_rays), 1.0, use_cache=False))
    ref_rms = checked(ref)
    self_err = abs(checked(ref, dense // 2 + 1) - ref_rms)
    rows = []
    for rays in [9, 33] if quick else [9, 17, 33, 65, 129]:
        d, dt = timed(lambda: design_lens(DesignSpec(30.0, 1.47, 10, rays_per_view=rays), 1.0, use_cache=False))
        rows.append(Row("lens design", f"{rays} rays/view", checked(d) - ref_rms, "px", dt, rays == 33))
    note = (
        f"lens reference: the design at {ref_rays} rays per view ({t_ref:.1f} s), rms {ref_rms:.4f} px by a "
        f"{dense}-ray trace (a {dense // 2 + 1}-ray trace differs by {self_err:.1e} px)"
    )
    return rows, note


def cad_rows(layout, profile, quick: bool) -> tuple[list[Row], str]:
    from lenticad.cad.export import export_print

    rows = []
    for tol in [0.1, 0.001] if quick else [0.1, 0.03, 0.01, 0.003, 0.001, 0.0003]:
        out = Path(tempfile.mkdtemp(prefix="lenticad-avt-"))
        try:
            m, dt = timed(
                lambda: export_print(layout, profile, out, jobs=1, gray="luminance", tolerance_mm=tol, step=False)
            )
            dev = max(s["chordal_deviation_mm"] for s in m["strips"])
            rows.append(Row("CAD", f"chordal tolerance {tol:g} mm (meshes)", dev, "mm", dt, tol == 0.001))
        finally:
            shutil.rmtree(out, ignore_errors=True)
    return rows, "CAD reference: the exact B-rep (lens faces within 5e-13 mm of the designed sag)"


def solver_rows(lf, profile, quick: bool) -> tuple[list[Row], str]:
    from lenticad.solver import regular_widths
    from lenticad.solver.distribution import layout_model_error
    from lenticad.solver.landing import TRANSFER_RAYS, profile_transfer

    prob = prepare(lf, profile, width_mm=96.0)
    s = prob.sampling
    needed = set(prob.widths) | set(regular_widths(prob.widths, s.columns))
    total = s.angular_samples * s.columns * s.rows * s.channels

    def transfer(rays):
        return profile_transfer(profile, needed, s.angular_samples, rays=rays)

    def solve(tr, grid=prob.grid):
        return distribute(grid, prob.widths, progress=False, sampling=s, error_model="optics", transfer=tr)

    ref_rays = 128 if quick else 512
    ref_tr, t_tr = timed(lambda: transfer(ref_rays))
    half_tr = transfer(ref_rays // 2)
    self_diff = max(float(np.max(np.abs(ref_tr[w].periodic - half_tr[w].periodic))) for w in ref_tr)
    solve(ref_tr)  # compile outside the timings
    ref_layout, t_solve = timed(lambda: solve(ref_tr))

    def db_under_reference(layout):
        err, _ = layout_model_error(prob.grid, layout, error_model="optics", transfer=ref_tr)
        return psnr_db(err / total)

    ref_db = db_under_reference(ref_layout)
    rows = []
    for rays in [8, TRANSFER_RAYS] if quick else [4, 8, 16, 32, TRANSFER_RAYS, 128]:
        lay, dt = timed(lambda: solve(transfer(rays)), 1 if quick else 3)
        rows.append(
            Row(
                "solver",
                f"optics model, {rays} rays/sample",
                ref_db - db_under_reference(lay),
                "dB lost",
                dt,
                rays == TRANSFER_RAYS,
            )
        )
    tr = transfer(TRANSFER_RAYS)
    solve(tr, prob.grid[:, :1].astype(np.float32))  # compile the float32 specialisation outside the timing
    lay32, dt = timed(lambda: solve(transfer(TRANSFER_RAYS), prob.grid.astype(np.float32)), 1 if quick else 3)
    rows.append(
        Row("solver", f"float32 input, {TRANSFER_RAYS} rays/sample", ref_db - db_under_reference(lay32), "dB lost", dt)
    )
    note = (
        f"solver reference: the optics model traced with {ref_rays} rays per sample ({t_tr:.1f} s to trace, "
        f"{t_solve:.2f} s to solve; {ref_db:.2f} dB under itself); its transfer matrices differ from "
        f"{ref_rays // 2} rays' by at most {self_diff:.1e}"
    )
    return rows, note


def plot(rows: list[Row], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = list(dict.fromkeys(r[0] for r in rows))
    from matplotlib.ticker import FuncFormatter, LogLocator

    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5), dpi=110)
    for ax in np.ravel(axes)[len(stages) :]:
        ax.axis("off")
    for ax, stage in zip(np.ravel(axes), stages):
        sub = [r for r in rows if r[0] == stage]
        curve = sorted((r for r in sub if "pinhole" not in r[1] and "float32" not in r[1]), key=lambda r: r[4])
        floor = 1e-9  # a log axis: an excess at (or, by the check's own noise, just below) zero is drawn here
        if sub[0].unit in ("px", "mm", "dB lost"):
            sub = [r._replace(value=max(r.value, floor)) for r in sub]
            curve = [r._replace(value=max(r.value, floor)) for r in curve]
        ax.plot([r[4] for r in curve], [r[2] for r in curve], "o-", color="tab:blue", ms=4)
        for r in sub:
            if r not in curve:
                ax.plot(r[4], r[2], "s", color="tab:gray", ms=5)
            ax.annotate(r[1], (r[4], r[2]), fontsize=5.5, xytext=(3, 3), textcoords="offset points")
            if r[5]:
                ax.plot(r[4], r[2], "*", color="tab:red", ms=13, zorder=5, label="default")
        ax.set_xscale("log")
        ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
        ax.xaxis.set_minor_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
        unit = sub[0][3] if stage != "trace" else "dB trace"
        labels = {
            "px": "excess rms focus error (px), lower is better",
            "mm": "measured chordal deviation (mm), lower is better",
            "dB lost": "dB lost against the converged model, lower is better",
            "dB": "PSNR against the converged simulation (dB), higher is better",
            "dB trace": "PSNR against the converged trace (dB), higher is better",
        }
        if unit not in ("dB", "dB trace"):
            ax.set_yscale("log")
        ax.set_ylabel(labels[unit], fontsize=7)
        ax.set_xlabel("time (s), log scale", fontsize=7)
        ax.set_title(stage, fontsize=9)
        ax.tick_params(labelsize=6)
        ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--quick", action="store_true", help="fewer, cheaper rows (CI-sized); does not touch RESULTS.md"
    )
    parser.add_argument("--out", type=Path, help="with --quick: folder for accuracy_vs_time.md/.png")
    args = parser.parse_args(argv)
    t_all = time.perf_counter()
    profile = load_profile()
    lf = load_lightfield(SAMPLE)
    prob = prepare(lf, profile, width_mm=96.0)
    layout = distribute(prob.grid, prob.widths, progress=False, sampling=prob.sampling)
    layout = replace(layout, values=lf.encoding, profile=profile.to_dict())
    rows, notes = [], []
    for stage in (
        lambda: simulation_rows(layout, profile, prob.grid, args.quick),
        lambda: trace_rows(layout, profile, args.quick),
        lambda: lens_rows(args.quick),
        lambda: cad_rows(layout, profile, args.quick),
        lambda: solver_rows(lf, profile, args.quick),
    ):
        r, note = stage()
        rows += r
        notes.append(note)
        print(note, flush=True)
    s = layout.sampling
    lines = [
        "## Accuracy against time (`benchmarks/accuracy_vs_time.py`)",
        "",
        machine_line(),
        f"Sample `wall_and_discs` printed 96 mm wide: {s.columns} x {s.rows} pixels, U = {s.angular_samples}. "
        "Simulation scene: viewer 400 mm away and 60 mm above centre, moving -120 .. 120 mm, 7 views, colour "
        "pixels. Each stage is scored against its own converged reference:",
        "",
        *[f"- {n}." for n in notes],
        "",
        "| stage | setting | accuracy | time (s) | default |",
        "|---|---|---:|---:|---|",
    ]
    lines += [f"| {a} | {b} | {c:.4g} {u} | {t:.3f} | {'yes' if d else ''} |" for a, b, c, u, t, d in rows]
    lines += [
        "",
        "Reading: simulation rows in dB against the converged simulation (higher is better; the pinhole row "
        "is what skipping every effect costs); trace rows in dB against the converged trace; lens rows in px of "
        "focus error beyond the converged design; CAD "
        "rows in mm of measured mesh deviation; solver rows in dB of the optics objective lost against the "
        "layout the converged model picks (lower is better).",
        "",
        "Plot: `benchmarks/accuracy_vs_time.png` (accuracy against time, one panel and curve per stage, the "
        "default starred).",
        "",
        f"Rerun: `python benchmarks/accuracy_vs_time.py` ({time.perf_counter() - t_all:.0f} s; measured "
        f"{time.strftime('%Y-%m-%d')}).",
    ]
    text = "\n".join(lines)
    print(text)
    if args.quick:
        out = args.out or Path(tempfile.mkdtemp(prefix="lenticad-avt-"))
        out.mkdir(parents=True, exist_ok=True)
        (out / "accuracy_vs_time.md").write_text(text + "\n", encoding="utf-8")
        plot(rows, out / "accuracy_vs_time.png")
        print(f"wrote {out}")
    else:
        update_section("accuracy_vs_time", text)
        plot(rows, HERE / "accuracy_vs_time.png")


if __name__ == "__main__":
    main()
