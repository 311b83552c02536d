"""The project's trace against an independent trace of its own exported STL meshes, for every gray print
of the trace benchmark.

Each light field is printed 100 mm wide (the default solve, the pinhole-optimised one and a regular 2 px
lenticular with its pixels solved as the default's), exported as STL (``--gray luminance``), and every
third scanline's two meshes (clear, black) are sliced at the scanline's centre and traced by
``tests/simulation/oracle_tracer.py`` (fixed steps along each ray over a height-field description read back
from the slices; no lenticad code). The project's trace runs through the same print with the arcs as meshed
at the export's chordal tolerance (``trace_arcs = "meshed"``). Agreement: the PSNR between the two traces'
views, per view over those scanlines, averaged over the 9 views of the default viewer (4 rays per pixel).

    python benchmarks/bench_trace_stl.py            # samples + ../shared/lightfields (when present)
    python benchmarks/bench_trace_stl.py --quick    # the two samples
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT / "tests" / "simulation"))
from _results import bench_args, light_field_sources, machine_line, update_section  # noqa: E402
from oracle_tracer import from_stl, trace  # noqa: E402

from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.cad.export import export_print  # noqa: E402
from lenticad.layout import psnr_db  # noqa: E402
from lenticad.lightfield import linear_to_srgb  # noqa: E402
from lenticad.pipeline import optimize  # noqa: E402
from lenticad.simulation.scene import Scene, validate_scene  # noqa: E402
from lenticad.simulation.trace import trace_views  # noqa: E402
from lenticad.solver.lenses import lens_designs  # noqa: E402

RAYS = 4  # rays per pixel column, both tracers
ROW_STEP = 3  # every third scanline (the oracle's fixed steps take about 7 s a scanline)
STEP_MM = 2e-3  # the oracle's step along a ray
#: The oracle's path limit: a ray still in the print after this path (trapped in the base by total internal
#: reflection, travelling to the print's ends) brings back nothing; the project's trace follows it.
MAX_PATH_MM = 60.0


def oracle_views(files: dict, layout, profile, scene) -> np.ndarray:
    """(V, rows, n) transmittance of every pixel column by the oracle through the sliced meshes (NaN on the
    scanlines it skips)."""
    n, rows = layout.sampling.columns, layout.rows
    out = np.full((scene.views, rows, n), np.nan)
    for r in range(ROW_STEP // 2, rows, ROW_STEP):
        y = profile.margin_mm + (r + 0.5) * profile.scanline_height_mm
        hf = from_stl(files["stl_clear"], files["stl_black"], y, profile, n)
        xs = hf.x_pixels_mm + ((np.arange(n)[:, None] + (np.arange(RAYS)[None, :] + 0.5) / RAYS) * hf.pitch_mm).ravel()
        z_top = float(hf.top_mm.max())
        targets = np.tile(np.stack([xs, np.full(xs.size, z_top)], axis=1), (scene.views, 1))
        eyes = np.repeat(
            [(hf.width_mm / 2 + x, z_top + scene.viewer_distance_mm) for x in scene.positions_mm()], xs.size, 0
        )
        t = trace(
            hf,
            eyes,
            targets,
            profile.clear_refractive_index,
            profile.black_attenuation_per_mm,
            STEP_MM,
            int(MAX_PATH_MM / STEP_MM),
        )
        out[:, r] = t.reshape(scene.views, n, RAYS).mean(axis=2)
    return out


def main() -> None:
    args = bench_args(__doc__)
    profile = load_profile()
    lines = [
        machine_line(),
        "",
        "Command: `python benchmarks/bench_trace_stl.py`. " + " ".join(__doc__.split("\n\n")[1].split()),
        "",
        "| light field | print | scanlines traced × columns | agreement, mean PSNR (dB) | worst view (dB) |",
        "|---|---|---|---:|---:|",
    ]
    worst_all = np.inf
    for name, path in light_field_sources(args.quick):
        lf = load_lightfield(path)
        prints = {
            "adaptive, default": optimize(lf, profile, width_mm=100.0, progress=False)[0],
            "pinhole-optimised": optimize(lf, profile, width_mm=100.0, progress=False, error_model="pinhole")[0],
            "regular 2 px": optimize(lf, profile, width_mm=100.0, progress=False, regular_px=2)[0],
        }
        for label, layout in prints.items():
            designs = lens_designs(layout, profile)
            with tempfile.TemporaryDirectory() as tmp:
                manifest = export_print(layout, profile, Path(tmp), name="p", jobs=1, step=False, gray="luminance")
                if len(manifest["strips"]) != 1:
                    raise SystemExit(f"{name} {label}: {len(manifest['strips'])} strips; this benchmark slices one")
                files = {k: Path(tmp) / v["path"] for k, v in manifest["strips"][0]["files"].items()}
                tol = manifest.get("chordal_mm", 1e-3)
                scene = validate_scene(
                    Scene(views=9, rays_per_pixel=RAYS, gray="luminance", trace_arcs="meshed", trace_tolerance_mm=tol)
                )
                ref = oracle_views(files, layout, profile, scene)
            ours = trace_views(layout, profile, scene, designs, printed=True, exact=False, tolerance_mm=tol)
            kept = np.arange(ROW_STEP // 2, layout.rows, ROW_STEP)
            a = linear_to_srgb(np.clip(ours.views_linear[..., 0][:, kept], 0, 1))  # (V, K, n): one index at a time
            b = linear_to_srgb(np.clip(ref[:, kept], 0, 1))
            per_view = [psnr_db(float(np.mean((a[v] - b[v]) ** 2))) for v in range(len(a))]
            worst_all = min(worst_all, float(np.mean(per_view)))
            line = (
                f"| {name} | {label} | {kept.size} of {layout.rows} × {layout.sampling.columns} | "
                f"{np.mean(per_view):.1f} | {min(per_view):.1f} |"
            )
            print(line, flush=True)
            lines.append(line)
    lines += ["", f"- lowest mean agreement over these prints: {worst_all:.1f} dB."]
    print(lines[-1])
    if not args.no_write:
        update_section("The project's trace against an independent trace of the exported STLs", "\n".join(lines))


if __name__ == "__main__":
    main()
