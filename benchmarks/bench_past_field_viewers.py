"""Issue 22's change to the optics solve's viewer weights, measured: the default zone's viewers past a lens's field.

    python benchmarks/bench_past_field_viewers.py            # writes its section of benchmarks/RESULTS.md
    python benchmarks/bench_past_field_viewers.py --no-write

The optics solve weights every angular sample of a lens by how much of the viewer's path sees it
(``solver.optics_model.sample_weight``). In the default zone (400-2000 mm away on -300..300 mm) most of the near
viewers are past the field of the print's outer lenses; what they see there is a neighbour's pixel, not the
lens's edge sample. Since 2026-12-21 they count on no sample (the default); until then they counted on the edge
samples. This benchmark solves each sample 100 mm wide for the default zone (no crossing charge: an opaque image
plane) three ways: the default, with the past-field viewers on the edge samples (the rule before; the weight
table replaced for the solve only), and with them wrapped onto the sample the periodic model says they see; and
judges each, beside the pinhole-optimised print and the best regular lenticular, under the physical trace through
the printed surface with the opaque colour image plane, seen by the default scene's 600 mm viewer on
-120..120 mm (9 views), as ``bench_zone_breadth.py`` does.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import bench_args, machine_line, update_section  # noqa: E402
from _results import mean_psnr as _mean  # noqa: E402
from bench_trace_gain import judge_decisions  # noqa: E402

import lenticad.solver.optics_model as optics_model  # noqa: E402
from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.pipeline import optimize  # noqa: E402
from lenticad.simulation.report import regular_scene_metrics_under  # noqa: E402
from lenticad.simulation.scene import Scene, validate_scene  # noqa: E402
from lenticad.simulation.simulator import metrics, reference_views, simulate_views  # noqa: E402
from lenticad.solver.lenses import lens_designs  # noqa: E402


def _weights(view, U: int, columns: int, shifts: tuple[int, ...], edge: bool = False) -> np.ndarray:
    """``view_weight_table``'s layout, each sample seen over its own angles shifted by ``shifts`` fields (-3..3:
    wrapped onto the periodic sample); ``edge``: the edge samples also take the viewers past the field."""
    H = 2 * columns + 1
    out = np.zeros(U * H)
    d, a, b, F = view[1], view[2], view[3], view[6]
    x = view[4] + 0.5 * np.arange(H) * view[5]
    for u in range(U):
        for m in shifts:
            lo = -F / 2 + u * F / U + m * F
            hi = lo + F / U
            if edge and u == 0:
                lo = -89.98
            if edge and u == U - 1:
                hi = 89.98
            if lo <= -89.99 or hi >= 89.99:
                continue
            x_lo, x_hi = x + d * math.tan(math.radians(lo)), x + d * math.tan(math.radians(hi))
            overlap = np.minimum(b, x_hi) - np.maximum(a, x_lo)
            out[u * H : (u + 1) * H] += np.where(overlap > 0, U * overlap / (b - a), 0.0)
    return out


VARIANTS = {
    "the default (past-field viewers on no sample)": None,
    "past-field viewers on the edge samples (until 2026-12-21)": "edge",
    "past-field viewers wrapped to the periodic sample": (-3, -2, -1, 0, 1, 2, 3),
}


def main() -> None:
    args = bench_args(__doc__, quick=False)
    profile = load_profile()
    scene = validate_scene(Scene(appearance="ideal", gray="luminance", views=9))
    judge = judge_decisions("ideal")["printed_surface"]
    shipped = optics_model.view_weight_table
    t0 = time.perf_counter()
    rows = []
    for sample in ("wall_and_discs", "layered_planes"):
        lf = load_lightfield(ROOT / "samples" / sample)
        cells = []
        for shifts in VARIANTS.values():
            if shifts == "edge":
                optics_model.view_weight_table = lambda v, U, n: _weights(v, U, n, (0,), edge=True)
            elif shifts is not None:
                optics_model.view_weight_table = lambda v, U, n, s=shifts: _weights(v, U, n, s)
            try:
                layout, grid = optimize(lf, profile, crossing=False, width_mm=100.0, progress=False)
            finally:
                optics_model.view_weight_table = shipped
            ref = reference_views(grid, layout, profile, scene, False)
            sim = simulate_views(layout, profile, scene, lens_designs(layout, profile), decisions=judge)
            reg = regular_scene_metrics_under(layout, profile, scene, grid, ref, {"trace": judge})["trace"]
            best = max(reg, key=lambda w: _mean(reg[w]["psnr_db"]))
            cells.append(
                f"{_mean(metrics(sim.views, ref)['psnr_db']):.2f} / {_mean(reg[best]['psnr_db']):.2f} ({best} px)"
            )
        layout, grid = optimize(lf, profile, error_model="pinhole", width_mm=100.0, progress=False)
        ref = reference_views(grid, layout, profile, scene, False)
        sim = simulate_views(layout, profile, scene, lens_designs(layout, profile), decisions=judge)
        rows.append(f"| {sample} | " + " | ".join(cells) + f" | {_mean(metrics(sim.views, ref)['psnr_db']):.2f} |")
        print(rows[-1], flush=True)
    lines = [
        machine_line(),
        "",
        "Command: `python benchmarks/bench_past_field_viewers.py` (see its docstring). Each cell: the adaptive "
        "print / the best regular lenticular whose pixels are solved the same way (mean PSNR, dB).",
        "",
        "| sample | " + " | ".join(VARIANTS) + " | pinhole-optimised |",
        "|---|" + "---:|" * (len(VARIANTS) + 1),
        *rows,
        "",
        f"Whole benchmark: {time.perf_counter() - t0:.0f} s on this machine.",
    ]
    if not args.no_write:
        update_section("Issue 22: the default zone's viewers past the field", "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
