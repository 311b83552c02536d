"""What the traced colour backlight's knobs cost and buy: rays per pixel column and viewpoints of the fit.

    python benchmarks/bench_backlight_fit.py            # writes its section of benchmarks/RESULTS.md
    python benchmarks/bench_backlight_fit.py --no-write

``layered_planes`` and ``wall_and_discs`` printed 100 mm wide (the default solve, for the default viewing zone), their
backlight fitted with 1, 2 (the export's) and 4 rays per pixel column, for the export's viewpoints (the zone's
nearest, middle and farthest distance, 5 positions each) and for every one of the zone's 8 distances at 9 positions;
each print seen over its backlight through the physical trace by ``samples/scenes/colour_backlit.toml``'s viewer
(mean PSNR against the colour light field), beside the paper's one colour per lens. Times are the fit alone, its
kernels compiled.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import bench_args, machine_line, update_section  # noqa: E402
from _results import mean_psnr as _mean  # noqa: E402

import lenticad.simulation.backlight_fit as fit  # noqa: E402
from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.color import linear_to_srgb  # noqa: E402
from lenticad.fabricate.backlight import backlight_image  # noqa: E402
from lenticad.optics.printed import PrintedSurfaceModel  # noqa: E402
from lenticad.pipeline import optimize  # noqa: E402
from lenticad.simulation.scene import for_layout, load_scene  # noqa: E402
from lenticad.simulation.simulator import metrics, reference_views  # noqa: E402
from lenticad.simulation.trace import trace_views  # noqa: E402
from lenticad.solver.lenses import lens_designs  # noqa: E402
from lenticad.solver.optics_model import layout_viewing  # noqa: E402


def _every_distance(layout, profile) -> list[tuple[float, float]]:
    viewing = layout_viewing(layout, profile)
    a, b = viewing.path_mm
    return [(float(d), float(x)) for d in viewing.distances_mm() for x in np.linspace(a, b, 9)]


def main() -> None:
    args = bench_args(__doc__, quick=False)
    profile = load_profile()
    scene_file = load_scene(ROOT / "samples" / "scenes" / "colour_backlit.toml")
    surface = PrintedSurfaceModel.from_profile(profile)
    lines = [machine_line(), "", "Command: `python benchmarks/bench_backlight_fit.py` (see its docstring).", ""]
    lines += [
        "| sample | backlight | rays per column | viewpoints | fit (s) | seen by the scene (dB) |",
        "|---|---|---:|---:|---:|---:|",
    ]
    t0 = time.perf_counter()
    default_rays = fit.FIT_RAYS_PER_PIXEL
    for sample in ("layered_planes", "wall_and_discs"):
        lf = load_lightfield(ROOT / "samples" / sample)
        layout, grid = optimize(lf, profile, width_mm=100.0, progress=False)
        designs = lens_designs(layout, profile)
        scene = for_layout(scene_file, layout)
        ref = reference_views(grid, layout, profile, scene, gray=False)

        def seen(light: np.ndarray) -> float:
            res = trace_views(layout, profile, scene, designs, backlight=light, printed_surface=surface)
            views = linear_to_srgb(np.clip(res.views_linear, 0, 1)).astype(np.float32)
            return _mean(metrics(views, ref)["psnr_db"])

        fit.traced_backlight(layout, profile, designs, gray=scene.gray)  # its kernels compiled or loaded
        lines.append(f"| {sample} | per lens (the paper's) | | | | {seen(backlight_image(layout)):.2f} |")
        for eyes_name, eyes in (("export's", None), ("every distance", _every_distance(layout, profile))):
            for rays in (1, 2, 4):
                fit.FIT_RAYS_PER_PIXEL = rays
                t = time.perf_counter()
                light = fit.traced_backlight(layout, profile, designs, gray=scene.gray, viewpoints=eyes)
                fit_s = time.perf_counter() - t
                fit.FIT_RAYS_PER_PIXEL = default_rays
                count = len(eyes) if eyes is not None else len(fit.fit_viewpoints(layout, profile))
                line = f"| {sample} | traced | {rays} | {count} ({eyes_name}) | {fit_s:.2f} | {seen(light):.2f} |"
                lines.append(line)
                print(line, flush=True)
    lines += ["", f"Whole benchmark: {time.perf_counter() - t0:.0f} s on this machine."]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        update_section("The traced colour backlight: rays and viewpoints", text)


if __name__ == "__main__":
    main()
