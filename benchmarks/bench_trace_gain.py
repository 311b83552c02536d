"""The print as built: adaptive vs best regular vs pinhole-optimised under the physical trace.

Each light field is printed 100 mm wide with the shipped profile (default solve: the optics model,
the default viewing zone; the crossing charge for the gray print, none for an opaque image
plane) and seen by the default scene's viewer (600 mm, -120..120 mm, 9 positions) through the physical
trace of the exported geometry
(:mod:`lenticad.simulation.trace`): ``printed`` (black resin over a white backlight, ``--gray luminance``)
and ``ideal`` (an opaque colour image plane under each lens), through the printed lens surface
(``voxels``) and through the designed one. Every regular lenticular has its pixels solved the same way
(``--regular-px``); the best one is shown. Beside each trace number: the per-lens model's number for the
same print (``lenses`` + ``fov_overflow`` + ``voxels``, and ``gray`` when printed) and how far the model's
views are from the trace's (agreement, mean PSNR).

    python benchmarks/bench_trace_gain.py            # samples + ../shared/lightfields (when present)
    python benchmarks/bench_trace_gain.py --quick    # the two samples
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import bench_args, light_field_sources, machine_line, update_section  # noqa: E402
from _results import mean_psnr as _mean  # noqa: E402

from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.lightfield import linear_to_srgb  # noqa: E402
from lenticad.optics.printed import PrintedSurfaceModel  # noqa: E402
from lenticad.pipeline import optimize  # noqa: E402
from lenticad.simulation.report import regular_scene_metrics, regular_scene_metrics_under  # noqa: E402
from lenticad.simulation.scene import EFFECTS, Scene, validate_scene  # noqa: E402
from lenticad.simulation.simulator import metrics, reference_views, simulate_views  # noqa: E402
from lenticad.simulation.trace import trace_views  # noqa: E402
from lenticad.solver.lenses import lens_designs  # noqa: E402

APPEARANCES = ("printed", "ideal")
#: The judges: the trace through the printed lens surface (the layer staircase the printer builds, levelled:
#: ``voxels``) and through the designed one (the exported files as they are).
JUDGES = ("printed_surface", "designed_surface")


def decisions(on: set[str]) -> list[dict]:
    return [{"effect": e, "on": e in on, "reason": "benchmark"} for e in EFFECTS]


def judge_decisions(appearance: str) -> dict[str, list[dict]]:
    gray = {"gray"} if appearance == "printed" else set()
    return {"printed_surface": decisions({"trace", "voxels"} | gray), "designed_surface": decisions({"trace"} | gray)}


def _scored(views_linear: np.ndarray, ref: np.ndarray) -> dict:
    m = metrics(linear_to_srgb(np.clip(views_linear, 0, 1)).astype(np.float32), ref)
    return {"psnr": _mean(m["psnr_db"]), "ssim": float(np.mean(m["ssim"]))}


def evaluate(profile, lf, appearance: str, solved: dict) -> dict:
    """Every print of ``solved`` (name -> (layout, grid)) under both judges; ``default``'s regular lenticulars,
    aligned image planes and lifted black too."""
    scene = validate_scene(Scene(appearance=appearance, gray="luminance", views=9))
    printed = appearance == "printed"
    judges = judge_decisions(appearance)
    model = decisions({"lenses", "fov_overflow", "voxels"} | ({"gray"} if printed else set()))
    surface = PrintedSurfaceModel.from_profile(profile)
    row = {}
    for name, (layout, grid) in solved.items():
        designs = lens_designs(layout, profile)
        ref = reference_views(grid, layout, profile, scene, printed)
        per_lens = simulate_views(layout, profile, scene, designs, decisions=model)
        row[name] = {"model_psnr": _mean(metrics(per_lens.views, ref)["psnr_db"])}
        for judge, dec in judges.items():
            t0 = time.perf_counter()
            sim = simulate_views(layout, profile, scene, designs, decisions=dec)
            trace_s = time.perf_counter() - t0
            m = metrics(sim.views, ref)
            row[name][judge] = {
                "psnr": _mean(m["psnr_db"]),
                "ssim": float(np.mean(m["ssim"])),
                "trace_s": trace_s,
                "agreement": _mean(metrics(per_lens.views, sim.views)["psnr_db"]),
            }
        if name == "default":  # the same print with aligned image planes (paper Figure 5a) instead
            kw = dict(printed=printed, printed_surface=surface)
            res = trace_views(layout, profile, scene, designs, align="image", **kw)
            row["aligned_image"] = _scored(res.views_linear, ref)
            if printed:  # and with the black raised into each lens body (build_geometry(black_lift=1))
                res = trace_views(layout, profile, scene, designs, black_lift=1.0, **kw)
                row["lifted"] = _scored(res.views_linear, ref)
            reg = regular_scene_metrics_under(layout, profile, scene, grid, ref, judges)
            for judge in JUDGES:
                best = max(reg[judge], key=lambda w: _mean(reg[judge][w]["psnr_db"]))
                row[f"regular_{judge}"] = {
                    "width": int(best),
                    "psnr": _mean(reg[judge][best]["psnr_db"]),
                    "ssim": float(np.mean(reg[judge][best]["ssim"])),
                }
            reg_model = regular_scene_metrics(layout, profile, scene, grid, ref, model)
            best_m = max(reg_model, key=lambda w: _mean(reg_model[w]["psnr_db"]))
            row["regular_model"] = {"width": int(best_m), "psnr": _mean(reg_model[best_m]["psnr_db"])}
            row["shape"] = (layout.sampling.columns, layout.rows, layout.sampling.angular_samples)
    return row


COMMAND = (
    "Command: `python benchmarks/bench_trace_gain.py`. Printed 100 mm wide with `objet500_connex`, solved for the "
    "default viewing zone (a viewer anywhere 400-2000 mm away on -300..300 mm), seen by the default scene's viewer "
    "(600 mm away moving -120..120 mm, inside the zone). *default*: the default solve for that print: printed gray "
    "(black columns over a backlight), the optics model with the crossing of deeper neighbours' black charged at "
    'width steps per pair of widths; with an opaque image plane (`appearance = "ideal"`: nothing below a pixel '
    "to cross) the optics model alone (`--no-crossing`). *other crossing setting*: the same print solved the "
    "other way. *pinhole-optimised*: the paper's solve. Regular lenticulars have their pixels solved as the "
    "default print's; the best one under each judge is shown. Seen by the scene's viewer, 9 positions, through the "
    'physical trace of the exported geometry (`simulate = ["trace", "gray"]` printed with '
    '`gray = "luminance"` over a white backlight; `["trace"]` with the opaque colour image plane), '
    'judged two ways: **through the printed lens surface** (`+ "voxels"`: the layer staircase over the '
    "lateral voxels, levelled over the profile's `surface_smoothing_mm`, as the printer builds the files; the "
    "surface the optics solve designs for; main columns) and through the designed surface (the files exactly). "
    "Mean of the per-view PSNRs (dB) / SSIM against the input light field (converted to gray the same way for "
    "the printed print). *model*: the per-lens model (`lenses`, `fov_overflow`, `voxels`[, `gray`]) for the "
    "default print and the best regular one under it; *agreement*: the model's views against the printed-surface "
    "trace's (mean PSNR). *aligned image planes*: the default layout built with every image surface on one plane "
    'and the lens vertices stepped (`build_geometry(align="image")`); *black lifted*: each lens pixel\'s black '
    "column raised above its image surface into the lens body as far as it has room "
    "(`build_geometry(black_lift=1)`), printed only; both through the printed surface."
)


def main() -> None:
    args = bench_args(__doc__)
    profile = load_profile()
    lines = [
        machine_line(),
        "",
        COMMAND,
        "",
        "| light field | appearance | print (cols × rows, U) | adaptive, default | adaptive, other crossing setting | "
        "best regular | pinhole-optimised | adaptive − regular | adaptive − pinhole | "
        "designed surface: adaptive / regular / pinhole | adaptive − regular (model) | "
        "aligned image planes (Fig. 5a) | black lifted | agreement model–trace, adaptive / pinhole (dB) | "
        "trace s (adaptive) |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---|---:|",
    ]
    P, D = JUDGES
    wins = {(a, j): [0, 0, 0] for a in APPEARANCES for j in JUDGES}
    t_start = time.perf_counter()
    for name, path in light_field_sources(args.quick):
        lf = load_lightfield(path)
        crossing = optimize(lf, profile, width_mm=100.0, progress=False)
        no_crossing = optimize(lf, profile, width_mm=100.0, progress=False, crossing=False)
        pinhole = optimize(lf, profile, width_mm=100.0, progress=False, error_model="pinhole")
        for appearance in APPEARANCES:
            default, other = (crossing, no_crossing) if appearance == "printed" else (no_crossing, crossing)
            r = evaluate(profile, lf, appearance, {"default": default, "other": other, "pinhole": pinhole})
            c, rows, U = r["shape"]
            a, o, p = r["default"], r["other"], r["pinhole"]
            g, gd = r[f"regular_{P}"], r[f"regular_{D}"]
            rm = r["regular_model"]
            line = (
                f"| {name} | {appearance} | {c} × {rows}, {U} | {a[P]['psnr']:.2f} / {a[P]['ssim']:.3f} | "
                f"{o[P]['psnr']:.2f} / {o[P]['ssim']:.3f} | "
                f"{g['psnr']:.2f} / {g['ssim']:.3f} ({g['width']} px) | {p[P]['psnr']:.2f} / {p[P]['ssim']:.3f} | "
                f"{a[P]['psnr'] - g['psnr']:+.2f} | {a[P]['psnr'] - p[P]['psnr']:+.2f} | "
                f"{a[D]['psnr']:.2f} / {gd['psnr']:.2f} ({gd['width']} px) / {p[D]['psnr']:.2f} | "
                f"{a['model_psnr'] - rm['psnr']:+.2f} ({rm['width']} px) | "
                f"{r['aligned_image']['psnr']:.2f} | "
                + (f"{r['lifted']['psnr']:.2f} | " if "lifted" in r else "— | ")
                + f"{a[P]['agreement']:.1f} / {p[P]['agreement']:.1f} | {a[P]['trace_s']:.2f} |"
            )
            print(line, flush=True)
            lines.append(line)
            for judge, reg in ((P, g), (D, gd)):
                w = wins[(appearance, judge)]
                w[0] += 1
                w[1] += a[judge]["psnr"] >= reg["psnr"]
                w[2] += a[judge]["psnr"] >= p[judge]["psnr"]
    lines.append("")
    for (appearance, judge), (n, over_regular, over_pinhole) in wins.items():
        surface = "printed" if judge == P else "designed"
        lines.append(
            f"- {appearance}, through the {surface} lens surface: the default adaptive print ahead of the best "
            f"regular lenticular on {over_regular} of {n} light fields, ahead of the pinhole-optimised print on "
            f"{over_pinhole} of {n}."
        )
    lines.append(f"- whole benchmark: {time.perf_counter() - t_start:.0f} s on this machine.")
    print("\n".join(lines[-5:]))
    if not args.no_write:
        update_section("The print as built: adaptive vs regular under the physical trace", "\n".join(lines))


if __name__ == "__main__":
    main()
