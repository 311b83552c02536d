"""The print as built: adaptive vs best regular vs pinhole-optimised under the physical trace.

Each light field is printed 100 mm wide with the shipped profile (default solve: the optics model,
viewer 600 mm away moving -120..120 mm) and seen by that viewer (9 positions) through the physical
trace of the exported geometry (:mod:`lenticad.simulate.trace`): ``printed`` (black resin over a white
backlight, ``--gray luminance``) and ``ideal`` (an opaque colour image plane under each lens). Every
regular lenticular has its pixels solved the same way (``--regular-px``); the best one is shown. Beside
each trace number: the per-lens model's number for the same print (``lenses`` + ``fov_overflow``, and
``gray`` when printed) and how far the model's views are from the trace's (agreement, mean PSNR).

    python benchmarks/bench_trace_gain.py            # samples + ../shared/lightfields (when present)
    python benchmarks/bench_trace_gain.py --quick    # the two samples
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import light_field_sources, machine_line, update_section  # noqa: E402
from _results import mean_psnr as _mean  # noqa: E402

from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.lightfield import linear_to_srgb  # noqa: E402
from lenticad.pipeline import optimize  # noqa: E402
from lenticad.simulate.report import regular_scene_metrics  # noqa: E402
from lenticad.simulate.scene import EFFECTS, Scene, validate_scene  # noqa: E402
from lenticad.simulate.simulator import metrics, reference_views, simulate_views  # noqa: E402
from lenticad.simulate.trace import trace_views  # noqa: E402
from lenticad.solver.lenses import lens_designs  # noqa: E402

APPEARANCES = ("printed", "ideal")


def decisions(on: set[str]) -> list[dict]:
    return [{"effect": e, "on": e in on, "reason": "benchmark"} for e in EFFECTS]


def evaluate(profile, lf, appearance: str, solved: dict) -> dict:
    scene = validate_scene(Scene(appearance=appearance, gray="luminance", views=9))
    printed = appearance == "printed"
    traced = decisions({"trace"} | ({"gray"} if printed else set()))
    model = decisions({"lenses", "fov_overflow"} | ({"gray"} if printed else set()))
    row = {}
    for name, (layout, grid) in solved.items():
        designs = lens_designs(layout, profile)
        ref = reference_views(grid, layout, profile, scene, printed)
        t0 = time.perf_counter()
        sim = simulate_views(layout, profile, scene, designs, decisions=traced)
        trace_s = time.perf_counter() - t0
        m = metrics(sim.views, ref)
        per_lens = simulate_views(layout, profile, scene, designs, decisions=model)
        mm = metrics(per_lens.views, ref)
        agree = metrics(per_lens.views, sim.views)
        row[name] = {
            "psnr": _mean(m["psnr_db"]),
            "ssim": float(np.mean(m["ssim"])),
            "model_psnr": _mean(mm["psnr_db"]),
            "agreement": _mean(agree["psnr_db"]),
            "trace_s": trace_s,
            "lost": sim.trace["lost_fraction"],
        }
        if name == "adaptive":  # the same print with aligned image planes (paper Figure 5a) instead
            res = trace_views(layout, profile, scene, designs, printed=printed, align="image")
            m5a = metrics(linear_to_srgb(np.clip(res.views_linear, 0, 1)).astype(np.float32), ref)
            row["aligned_image"] = {"psnr": _mean(m5a["psnr_db"]), "ssim": float(np.mean(m5a["ssim"]))}
            if printed:  # and with the black raised into each lens body (build_geometry(black_lift=1))
                res = trace_views(layout, profile, scene, designs, printed=True, black_lift=1.0)
                ml = metrics(linear_to_srgb(np.clip(res.views_linear, 0, 1)).astype(np.float32), ref)
                row["lifted"] = {"psnr": _mean(ml["psnr_db"]), "ssim": float(np.mean(ml["ssim"]))}
            reg = regular_scene_metrics(layout, profile, scene, grid, ref, traced)
            best = max(reg, key=lambda w: _mean(reg[w]["psnr_db"]))
            row["regular"] = {
                "width": int(best),
                "psnr": _mean(reg[best]["psnr_db"]),
                "ssim": float(np.mean(reg[best]["ssim"])),
            }
            reg_model = regular_scene_metrics(layout, profile, scene, grid, ref, model)
            best_m = max(reg_model, key=lambda w: _mean(reg_model[w]["psnr_db"]))
            row["regular_model"] = {"width": int(best_m), "psnr": _mean(reg_model[best_m]["psnr_db"])}
            row["shape"] = (layout.sampling.columns, layout.rows, layout.sampling.angular_samples)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-write", action="store_true", help="print only; leave RESULTS.md alone")
    args = ap.parse_args()
    profile = load_profile()
    lines = [
        machine_line(),
        "",
        "Command: `python benchmarks/bench_trace_gain.py`. Printed 100 mm wide with `objet500_connex`: the default "
        "solve (optics model, viewer 600 mm away moving -120..120 mm, the crossing of deeper neighbours' black "
        "charged at width steps, per pair of widths: to the narrower element only), the same without that charge "
        "(`--no-crossing`, the per-lens model alone) and "
        "the pinhole-optimised solve (the paper's); regular lenticulars have their pixels solved as the default "
        "adaptive print's. Seen by that viewer, 9 positions, through the physical trace of the exported geometry "
        '(`simulate = ["trace", "gray"]` printed with `gray = "luminance"` over a white backlight; '
        '`["trace"]` with `appearance = "ideal"`: an opaque colour image plane). Mean PSNR (dB) / SSIM '
        "against the input light field (converted to gray the same way for the printed print). *model*: the "
        "per-lens model's PSNR for the default print (`lenses`, `fov_overflow`[, `gray`]); *agreement*: the "
        "model's views against the trace's (mean PSNR). *aligned image planes*: the same adaptive layout built with "
        'every image surface on one plane and the lens vertices stepped (`build_geometry(align="image")`); '
        "*black lifted*: the same layout with each lens pixel's black column raised above its image surface into "
        "the lens body as far as it has room (`build_geometry(black_lift=1)`), printed only.",
        "",
        "| light field | appearance | print (cols × rows, U) | adaptive, default (trace) | "
        "adaptive, `--no-crossing` (trace) | best regular (trace) | "
        "pinhole-optimised (trace) | adaptive, aligned image planes (Fig. 5a, trace) | "
        "adaptive, black lifted (trace) | "
        "adaptive − regular (trace) | adaptive − regular (model) | "
        "agreement adaptive / pinhole (dB) | trace s (adaptive) |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|",
    ]
    wins = {a: [0, 0, 0] for a in APPEARANCES}
    for name, path in light_field_sources(args.quick):
        lf = load_lightfield(path)
        solved = {
            "adaptive": optimize(lf, profile, width_mm=100.0, progress=False),
            "per_lens": optimize(lf, profile, width_mm=100.0, progress=False, crossing=False),
            "pinhole": optimize(lf, profile, width_mm=100.0, progress=False, error_model="pinhole"),
        }
        for appearance in APPEARANCES:
            r = evaluate(profile, lf, appearance, solved)
            c, rows, U = r["shape"]
            a, g, p, q = r["adaptive"], r["regular"], r["pinhole"], r["per_lens"]
            gain_model = a["model_psnr"] - r["regular_model"]["psnr"]
            line = (
                f"| {name} | {appearance} | {c} × {rows}, {U} | {a['psnr']:.2f} / {a['ssim']:.3f} | "
                f"{q['psnr']:.2f} / {q['ssim']:.3f} | "
                f"{g['psnr']:.2f} / {g['ssim']:.3f} ({g['width']} px) | {p['psnr']:.2f} / {p['ssim']:.3f} | "
                f"{r['aligned_image']['psnr']:.2f} / {r['aligned_image']['ssim']:.3f} | "
                + (f"{r['lifted']['psnr']:.2f} / {r['lifted']['ssim']:.3f} | " if "lifted" in r else "— | ")
                + f"{a['psnr'] - g['psnr']:+.2f} | {gain_model:+.2f} ({r['regular_model']['width']} px) | "
                f"{a['agreement']:.1f} / {p['agreement']:.1f} | {a['trace_s']:.2f} |"
            )
            print(line, flush=True)
            lines.append(line)
            wins[appearance][0] += 1
            wins[appearance][1] += a["psnr"] >= g["psnr"]
            wins[appearance][2] += a["psnr"] >= p["psnr"]
    lines.append("")
    for appearance, (n, over_regular, over_pinhole) in wins.items():
        lines.append(
            f"- {appearance}: adaptive ahead of the best regular lenticular on {over_regular} of {n} light fields, "
            f"ahead of the pinhole-optimised print on {over_pinhole} of {n} (under the trace)."
        )
    print("\n".join(lines[-2:]))
    if not args.no_write:
        update_section("The print as built: adaptive vs regular under the physical trace", "\n".join(lines))


if __name__ == "__main__":
    main()
