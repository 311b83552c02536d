"""What the viewer sees: adaptive (optics-aware) vs every regular lenticular vs adaptive (pinhole-optimised).

Each light field is printed 100 mm wide with the shipped profile and simulated as a viewer sees it:
600 mm away, moving over the scene's path, ideal colour pixels, ray-traced printed lenses (the
profile's printed-surface model) with field-of-view overflow. Every print's pixels are solved with
the model named; regular lenticulars use the same model and viewer as the adaptive print they are
compared to.

    python benchmarks/bench_viewer_gain.py            # samples + ../shared/lightfields (when present)
    python benchmarks/bench_viewer_gain.py --quick    # the two samples, one scene
    python benchmarks/bench_viewer_gain.py --smoothing-sweep   # also: gain against surface_smoothing_mm
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import bench_args, light_field_sources, machine_line, update_section  # noqa: E402
from _results import mean_psnr as _mean  # noqa: E402

from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.pipeline import optimize  # noqa: E402
from lenticad.simulation.report import regular_scene_metrics_under  # noqa: E402
from lenticad.simulation.scene import EFFECTS as ALL_EFFECTS  # noqa: E402
from lenticad.simulation.scene import Scene, validate_scene  # noqa: E402
from lenticad.simulation.simulator import metrics, reference_views, simulate_views  # noqa: E402
from lenticad.solver.lenses import lens_designs  # noqa: E402

EFFECTS = ("lenses", "fov_overflow", "voxels")
TRACE = ("trace", "voxels")
SCENES = {
    "to 15.8 deg": (-120.0, 120.0),  # the realistic scene: the edge of a 100 mm print seen at 15.8 deg
    "inside the field of view": (-100.0, 100.0),  # edge angle 14.0 deg
}


def _decisions(on: tuple[str, ...]) -> list[dict]:
    return [{"effect": e, "on": e in on, "reason": "benchmark"} for e in ALL_EFFECTS]


#: The judges: the per-lens model (``EFFECTS``) and the physical trace of the print as exported, through the
#: printed lens surface (``TRACE``), both with the opaque colour image plane.
JUDGES = {"model": EFFECTS, "trace": TRACE}


def evaluate(profile, lf, path_mm, width_mm: float = 100.0, judges: dict = JUDGES) -> dict:
    """``{judge: {print: {"psnr", "ssim"[, "width"]}}}`` for every solve and the best regular lenticulars."""
    scene = validate_scene(
        Scene(viewer_distance_mm=600.0, path_mm=path_mm, views=9, appearance="ideal", simulate=EFFECTS)
    )
    sets = {j: _decisions(on) for j, on in judges.items()}
    row: dict = {j: {} for j in judges}
    where = dict(viewer_distance_mm=600.0, viewer_path_mm=path_mm)  # the scene's viewer, told to the solve
    every = dict(viewer_distance_mm=float("inf"))  # every direction of each lens's field alike
    variants = (("optics", "optics", {}), ("aware", "optics", where), ("every", "optics", every))
    for name, model, kw in (*variants, ("pinhole", "pinhole", {})):
        t0 = time.perf_counter()
        layout, grid = optimize(lf, profile, width_mm=width_mm, progress=False, error_model=model, **kw)
        solve_s = time.perf_counter() - t0
        designs = lens_designs(layout, profile)
        ref = reference_views(grid, layout, profile, scene, False)
        for j, dec in sets.items():
            m = metrics(simulate_views(layout, profile, scene, designs, decisions=dec).views, ref)
            row[j][name] = {"psnr": _mean(m["psnr_db"]), "ssim": float(np.mean(m["ssim"])), "solve_s": solve_s}
        if name in ("optics", "aware"):  # every regular lenticular, its pixels and viewer as this solve's
            reg = regular_scene_metrics_under(layout, profile, scene, grid, ref, sets)
            for j in sets:
                best = max(reg[j], key=lambda w: _mean(reg[j][w]["psnr_db"]))
                row[j][f"regular_{name}"] = {
                    "width": int(best),
                    "psnr": _mean(reg[j][best]["psnr_db"]),
                    "ssim": float(np.mean(reg[j][best]["ssim"])),
                }
            row["shape"] = (layout.sampling.columns, layout.rows, layout.sampling.angular_samples)
    return row


def _cell(r: dict) -> str:
    return f"{r['psnr']:.2f} / {r['ssim']:.3f}" + (f" ({r['width']} px)" if "width" in r else "")


def main() -> None:
    args = bench_args(__doc__, extra=lambda ap: ap.add_argument("--smoothing-sweep", action="store_true"))
    profile = load_profile()
    lines = [
        machine_line(),
        "",
        "Command: `python benchmarks/bench_viewer_gain.py`. Printed 100 mm wide with "
        f"`objet500_connex` (surface_smoothing_mm = {profile.surface_smoothing_mm:g}); viewer 600 mm away, "
        '9 positions; `appearance = "ideal"`. '
        "Mean PSNR (dB) / SSIM of the simulated views against the input light field; *ahead* counts strictly.",
        "",
        'Two tables: the physical trace of the print as exported (the judge; `simulate = ["trace", "voxels"]`, '
        "the opaque colour image plane, through the printed lens surface) and, below it, the per-lens model "
        "it replaces. Printed gray over a backlight, with the model's numbers and the two's agreement beside "
        "them: `benchmarks/bench_trace_gain.py`'s section, *The print as built*.",
        "",
    ]
    lines += [
        "Columns: **adaptive, default** is `lenticad optimize`'s default solve (the optics model, seen by the "
        "default scene's viewer: 600 mm away moving -120..120 mm; every sample of a lens weighted by how much "
        "of that path sees it); **told the scene's viewer** is given `--viewer-distance-mm 600 "
        "--viewer-path-mm A,B` of the scene (for the scene to 15.8 deg that is the default viewer); each is "
        "compared with the best regular lenticular, its pixels solved and its viewer the same; **every "
        "direction alike** is `--viewer-distance-mm inf` (the default before 2026-12-15); "
        "**pinhole-optimised** is the paper's solve.",
        "",
    ]
    header = [
        "| light field | scene | print (cols × rows, U) | adaptive, default | best regular (default) | "
        "adaptive, told the scene's viewer | best regular (told) | adaptive, every direction alike | "
        "adaptive, pinhole-optimised |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    tables = {j: [] for j in JUDGES}
    wins = {j: {"optics": [0, 0], "aware": [0, 0], "every": [0, 0]} for j in JUDGES}
    total = 0
    for name, path in light_field_sources(args.quick):
        lf = load_lightfield(path)
        for scene_name, p in list(SCENES.items())[: 1 if args.quick else None]:
            row = evaluate(profile, lf, p)
            c, rows, U = row["shape"]
            total += 1
            for j in JUDGES:
                r = row[j]
                line = (
                    f"| {name} | {scene_name} | {c} × {rows}, {U} | {_cell(r['optics'])} | "
                    f"{_cell(r['regular_optics'])} | {_cell(r['aware'])} | {_cell(r['regular_aware'])} | "
                    f"{_cell(r['every'])} | {_cell(r['pinhole'])} |"
                )
                print(j, line, flush=True)
                tables[j].append(line)
                for k in wins[j]:
                    wins[j][k][0] += r[k]["psnr"] > r[f"regular_{'aware' if k == 'aware' else 'optics'}"]["psnr"]
                    wins[j][k][1] += r[k]["psnr"] > r["pinhole"]["psnr"]
    for j, title in (
        ("trace", 'Under the physical trace of the exported geometry (`simulate = ["trace", "voxels"]`)'),
        ("model", 'Under the per-lens model (`simulate = ["lenses", "fov_overflow", "voxels"]`)'),
    ):
        w = wins[j]
        lines += [f"**{title}**", "", *header, *tables[j], ""]
        lines += [
            f"Mean PSNR of {total} prints: adaptive (default) ahead of the best regular in {w['optics'][0]}, of the "
            f"pinhole-optimised print in {w['optics'][1]}; told the scene's viewer: ahead of the best regular (told) "
            f"in {w['aware'][0]}, of the pinhole-optimised print in {w['aware'][1]}; every direction alike: ahead of "
            f"the best regular (default) in {w['every'][0]}, of the pinhole-optimised print in {w['every'][1]}.",
            "",
        ]
    if args.smoothing_sweep:
        lines += [
            "",
            "### Gain against the printed surface's levelling length",
            "",
            "`python benchmarks/bench_viewer_gain.py --smoothing-sweep` (wall_and_discs, scene to 15.8 deg)",
            "",
            "| surface_smoothing_mm | adaptive, default | best regular (default) | adaptive, every direction alike "
            "| adaptive, pinhole-optimised |",
            "|---:|---:|---:|---:|---:|",
        ]
        lf = load_lightfield(ROOT / "samples" / "wall_and_discs")
        for s in (0.0, 0.01, 0.042, 0.1, 0.3):
            prof = dataclasses.replace(profile, surface_smoothing_mm=s)
            r = evaluate(prof, lf, SCENES["to 15.8 deg"], judges={"model": EFFECTS})["model"]
            line = (
                f"| {s:g} | {r['optics']['psnr']:.2f} | {r['regular_optics']['psnr']:.2f} "
                f"({r['regular_optics']['width']} px) | {r['every']['psnr']:.2f} | {r['pinhole']['psnr']:.2f} |"
            )
            print(line, flush=True)
            lines.append(line)
    if not args.no_write:
        title = "## What the viewer sees (`benchmarks/bench_viewer_gain.py`)"
        update_section("viewer_gain", title + "\n\n" + "\n".join(lines))


if __name__ == "__main__":
    main()
