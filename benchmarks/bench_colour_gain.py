"""A colour PolyJet print (``polyjet_colour``) under the physical trace: adaptive vs every regular lenticular, and
the colour print against the gray one, in PSNR and CIEDE2000.

Each light field is printed 100 mm wide with the ``polyjet_colour`` profile, solved as an opaque image plane is
(the optics model, the default viewing zone, no crossing charge, the light field's colours as the targets; each
pixel is mapped into the printer's gamut by the image plane), and seen by the default scene's viewer (600 mm,
-120..120 mm, 9 positions) through the physical trace with
``appearance = "colour_resin"``: each pixel gamut-mapped to the palette and halftoned over its 600 dpi voxels, each
ray seeing the voxel column it lands on (``lenticad.fabricate.colour_plane``), through the printed lens surface.
Every regular lenticular has its pixels solved the same way; the best one under each metric is shown. The gray
print of the same light field (the default objet500_connex solve, black resin over a white backlight,
Color2Gray) is scored against the colour input in CIEDE2000 beside it, and the adaptive print solved for the
targets mapped into the gamut first (``optimize(colour_gamut=True)``) beside that. The colour model's numbers are
the profile's assumptions, not a measured printer.

    python benchmarks/bench_colour_gain.py            # samples + ../shared/lightfields (when present)
    python benchmarks/bench_colour_gain.py --quick    # the two samples
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import bench_args, light_field_sources, machine_line, update_section  # noqa: E402
from _results import mean_psnr as _mean  # noqa: E402

from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.color import to_linear  # noqa: E402
from lenticad.fabricate.colour_plane import printed_colour_plane  # noqa: E402
from lenticad.layout import physical_pixels  # noqa: E402
from lenticad.pipeline import optimize  # noqa: E402
from lenticad.simulation.report import run_scene  # noqa: E402
from lenticad.simulation.scene import Scene, validate_scene  # noqa: E402
from lenticad.simulation.simulator import metrics, reference_views, simulate_views  # noqa: E402

COLOUR = validate_scene(Scene(appearance="colour_resin", views=9, simulate=("trace", "voxels")))
GRAY = validate_scene(Scene(appearance="printed", gray="color2gray", views=9, simulate=("trace", "voxels", "gray")))


def _gray_print_delta_e(lf, gray_profile) -> float:
    """Mean CIEDE2000 of the default gray print's traced views against the colour input light field."""
    layout, grid = optimize(lf, gray_profile, width_mm=100.0, progress=False)
    sim = simulate_views(layout, gray_profile, GRAY)
    ref = reference_views(grid, layout, gray_profile, GRAY, False)
    return float(np.mean(metrics(sim.views, ref, layout.values)["delta_e2000"]))


def main() -> None:
    args = bench_args(__doc__)
    profile, gray_profile = load_profile("polyjet_colour"), load_profile("objet500_connex")
    t_all = time.perf_counter()
    rows, wins = [], [0, 0, 0]
    for name, path in light_field_sources(args.quick):
        lf = load_lightfield(path)
        t0 = time.perf_counter()
        layout, grid = optimize(lf, profile, width_mm=100.0, progress=False, crossing=False)
        solve_s = time.perf_counter() - t0
        plane = printed_colour_plane(to_linear(physical_pixels(layout, layout.pixels), layout.values), profile)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            m = run_scene(layout, profile, COLOUR, Path(tmp) / "sim", grid)["metrics"]
            sim_s = time.perf_counter() - t0
        reg = m["regular_by_width"]
        best_p = max(reg, key=lambda w: _mean(reg[w]["psnr_db"]))
        best_e = min(reg, key=lambda w: float(np.mean(reg[w]["delta_e2000"])))
        a_p, a_e = _mean(m["adaptive"]["psnr_db"]), float(np.mean(m["adaptive"]["delta_e2000"]))
        r_p, r_e = _mean(reg[best_p]["psnr_db"]), float(np.mean(reg[best_e]["delta_e2000"]))
        g_e = _gray_print_delta_e(lf, gray_profile)
        mapped, _ = optimize(lf, profile, width_mm=100.0, progress=False, crossing=False, colour_gamut=True)
        gamut = mapped.colour_gamut
        ref = reference_views(grid, mapped, profile, COLOUR, False)
        m_in = metrics(simulate_views(mapped, profile, COLOUR).views, ref, mapped.values)
        in_p, in_e = _mean(m_in["psnr_db"]), float(np.mean(m_in["delta_e2000"]))
        wins[0] += a_p > r_p
        wins[1] += a_e < r_e
        wins[2] += a_e < g_e
        c, n_rows = layout.sampling.columns, layout.rows
        rows.append(
            f"| {name} | {c} × {n_rows} | {a_p:.2f} / {a_e:.2f} | {r_p:.2f} ({best_p} px) | {r_e:.2f} ({best_e} px) "
            f"| {g_e:.2f} | {in_p:.2f} / {in_e:.2f} | {plane.out_of_gamut} of {c * n_rows} / "
            f"{100 * gamut['samples_out_of_gamut'] / gamut['samples']:.1f} % | {solve_s:.1f} | {sim_s:.1f} |"
        )
        print(rows[-1], flush=True)
    total = len(rows)
    lines = [
        machine_line(),
        "",
        "Command: `python benchmarks/bench_colour_gain.py` (see its docstring). Printed 100 mm wide with "
        "`polyjet_colour`, seen through the physical trace with the halftoned colour image plane "
        '(`appearance = "colour_resin"`, `simulate = ["trace", "voxels"]`). PSNR: mean of the per-view PSNRs (dB); '
        "ΔE: mean CIEDE2000 (lower is better). *gray print*: the default objet500_connex print of the same light "
        "field (Color2Gray, white backlight, the same trace) against the colour input. *targets in gamut*: the "
        "adaptive print solved for the targets mapped into the gamut first. *out of gamut*: the adaptive print's "
        "pixels the palette cannot mix (printed as the nearest mix) / the share of the light field's samples the "
        "mapping moved. *sim s*: the adaptive print's and every regular lenticular's simulations together.",
        "",
        "| light field | print (cols × rows) | adaptive PSNR / ΔE | best regular PSNR | best regular ΔE | "
        "gray print ΔE | adaptive, targets in gamut: PSNR / ΔE | out of gamut | solve s | sim s |",
        "|---|---|---:|---:|---:|---:|---:|---|---:|---:|",
        *rows,
        "",
        f"- adaptive ahead of the best regular lenticular in PSNR on {wins[0]} of {total}, in CIEDE2000 on "
        f"{wins[1]} of {total}; the colour print ahead of the gray print in CIEDE2000 on {wins[2]} of {total}.",
        f"- whole benchmark: {time.perf_counter() - t_all:.0f} s on this machine.",
    ]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        update_section("A colour PolyJet print under the trace: adaptive vs regular, colour vs gray", text)


if __name__ == "__main__":
    main()
