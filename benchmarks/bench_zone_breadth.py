"""The two gaps issue 22 still has, measured: how the default viewing zone's breadth costs the default scene's
viewer on an opaque image plane, and what the colour backlight costs wide lenses.

    python benchmarks/bench_zone_breadth.py            # writes its section of benchmarks/RESULTS.md
    python benchmarks/bench_zone_breadth.py --no-write

1. ``wall_and_discs`` printed 100 mm wide with an opaque image plane (``appearance = "ideal"``), solved without the
   crossing charge for: the default zone (400-2000 mm on -300..300 mm), the same distances on -150..150 mm, the
   default scene's viewer alone (600 mm, -120..120 mm), and the pinhole model; each seen by that 600 mm viewer
   through the physical trace (printed and designed lens surface), as ``bench_trace_gain.py`` judges.
2. ``layered_planes`` under ``samples/scenes/colour_backlit.toml``, solved for its viewer (no scanline check) with
   every candidate width and with the widths capped, against the best regular lenticular (the layout's baselines:
   every candidate width and the paper's 2/5/10/20 views).
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import bench_args, machine_line, update_section  # noqa: E402
from _results import mean_psnr as _mean  # noqa: E402
from bench_trace_gain import JUDGES, evaluate  # noqa: E402

from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.pipeline import optimize  # noqa: E402
from lenticad.simulation.backlight_fit import fit_viewpoints, traced_backlight  # noqa: E402
from lenticad.simulation.report import run_scene  # noqa: E402
from lenticad.simulation.scene import load_scene  # noqa: E402
from lenticad.solver.lenses import lens_designs  # noqa: E402

VIEWER_600 = dict(viewer_distance_mm=600.0, viewer_path_mm=(-120.0, 120.0))


def main() -> None:
    args = bench_args(__doc__, quick=False)
    profile = load_profile()
    t0 = time.perf_counter()
    lf = load_lightfield(ROOT / "samples" / "wall_and_discs")
    kw = dict(width_mm=100.0, progress=False)
    solved = {
        "default": optimize(lf, profile, crossing=False, **kw),
        "zone on -150..150 mm": optimize(
            lf, profile, crossing=False, viewing_zone_mm=(400.0, 2000.0), viewer_path_mm=(-150.0, 150.0), **kw
        ),
        "the 600 mm viewer": optimize(lf, profile, crossing=False, **VIEWER_600, **kw),
        "pinhole model": optimize(lf, profile, error_model="pinhole", **kw),
    }
    res = evaluate(profile, lf, "ideal", solved)
    P, D = JUDGES
    lines = [machine_line(), "", "Command: `python benchmarks/bench_zone_breadth.py` (see its docstring).", ""]
    lines += [
        "### Opaque image plane, `wall_and_discs`, seen by the default scene's 600 mm viewer (trace)",
        "",
        "| solved for | printed surface (dB) | designed surface (dB) |",
        "|---|---:|---:|",
    ]
    names = {"default": "the default zone (400-2000 mm on -300..300 mm)"}
    for name in solved:
        lines.append(f"| {names.get(name, name)} | {res[name][P]['psnr']:.2f} | {res[name][D]['psnr']:.2f} |")
    reg = res[f"regular_{P}"]
    lines += [
        "",
        f"Best regular lenticular (pixels solved as the default's): {reg['psnr']:.2f} dB ({reg['width']} px).",
        "",
    ]
    scene = load_scene(ROOT / "samples" / "scenes" / "colour_backlit.toml")
    lf = load_lightfield(ROOT / "samples" / "layered_planes")
    lines += [
        "### Colour backlight, `layered_planes`, solved for `colour_backlit.toml`'s viewer (no scanline check)",
        "",
        "Best regular: of the layout's regular baselines (every candidate width and the paper's 2/5/10/20 views). "
        "The backlight fitted through the print (`export --backlight traced`, the default; the scene's "
        '`backlight = "colour"`) and the paper\'s, one colour per lens (`--backlight per-lens`, '
        '`"colour_per_lens"`).',
        "",
        "| candidate widths | adaptive, traced backlight (dB) | best regular, traced (dB) | "
        "adaptive, per-lens backlight (dB) | best regular, per-lens (dB) |",
        "|---|---:|---:|---:|---:|",
    ]
    per_lens = replace(scene, backlight="colour_per_lens")
    with tempfile.TemporaryDirectory() as tmp:
        for widths in (None, [1, 2, 3, 4, 5, 6], [1, 2, 3, 4], [1, 2, 3]):
            layout, grid = optimize(lf, profile, widths=widths, **VIEWER_600, **kw)
            label = "the profile's" if widths is None else ",".join(map(str, widths))
            cells = []
            for judge in (scene, per_lens):
                m = run_scene(layout, profile, judge, Path(tmp) / f"{widths}{judge.backlight}", grid)["metrics"]
                cells += [
                    f"{_mean(m['adaptive']['psnr_db']):.2f}",
                    f"{_mean(m['regular']['psnr_db']):.2f} ({m['regular_width']} px)",
                ]
            lines.append(f"| {label} | {' | '.join(cells)} |")
            print(lines[-1], flush=True)
    # what the traced backlight costs the export: the default print of the section above (its lens designs cached)
    layout, _ = optimize(lf, profile, **kw)
    designs = lens_designs(layout, profile)
    traced_backlight(layout, profile, designs, gray="value")  # the trace kernels compiled or loaded
    t_fit = time.perf_counter()
    traced_backlight(layout, profile, designs, gray="value")
    fit_s = time.perf_counter() - t_fit
    eyes = len(fit_viewpoints(layout, profile))
    lines += [
        "",
        f"The traced backlight of the default `layered_planes` print ({layout.sampling.columns} x {layout.rows} "
        f"pixels, {eyes} viewpoints of the default zone, 2 rays per pixel column): {fit_s:.2f} s.",
    ]
    lines += ["", f"Whole benchmark: {time.perf_counter() - t0:.0f} s on this machine."]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        update_section("Issue 22's open gaps: zone breadth and the colour backlight", text)


if __name__ == "__main__":
    main()
