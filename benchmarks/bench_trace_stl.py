"""The project's trace against an independent trace of its own exported STL meshes, for every gray print
of the trace benchmark.

Each light field is printed 100 mm wide (the default solve, the pinhole-optimised one and a regular 2 px
lenticular with its pixels solved as the default's), exported as STL (``--gray luminance``), and every
scanline's two meshes (clear, black) are sliced at the scanline's centre and traced by
``tests/simulate/oracle_tracer.py`` (fixed steps along each ray over a height-field description read back
from the slices; no lenticad code). The project's trace runs through the same print with the arcs as meshed
at the export's chordal tolerance (``trace_arcs = "meshed"``). Agreement: the PSNR between the two traces'
views, per view over the whole print, averaged over the 9 views of the default viewer.

    python benchmarks/bench_trace_stl.py            # samples + ../shared/lightfields (when present)
    python benchmarks/bench_trace_stl.py --quick    # the two samples
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT / "tests" / "simulate"))
from _results import bench_args, light_field_sources, machine_line, update_section  # noqa: E402
from oracle_tracer import from_stl, trace  # noqa: E402

from lenticad import load_lightfield, load_profile  # noqa: E402
from lenticad.cad.export import export_print  # noqa: E402
from lenticad.layout import psnr_db  # noqa: E402
from lenticad.lightfield import linear_to_srgb  # noqa: E402
from lenticad.pipeline import optimize  # noqa: E402
from lenticad.simulate.scene import Scene, validate_scene  # noqa: E402
from lenticad.simulate.trace import trace_views  # noqa: E402
from lenticad.solver.lenses import lens_designs  # noqa: E402

RAYS = 4  # rays per pixel column, both tracers
STEP_MM = 2e-3  # the oracle's step along a ray


def oracle_views(files: dict, layout, profile, scene) -> np.ndarray:
    """(V, rows, n) transmittance of every pixel column by the oracle through the sliced meshes."""
    n, rows = layout.sampling.columns, layout.rows
    out = np.zeros((scene.views, rows, n))
    for r in range(rows):
        y = profile.margin_mm + (r + 0.5) * profile.scanline_height_mm
        hf = from_stl(files["stl_clear"], files["stl_black"], y, profile, n)
        xs = hf.x_pixels_mm + ((np.arange(n)[:, None] + (np.arange(RAYS)[None, :] + 0.5) / RAYS) * hf.pitch_mm).ravel()
        z_top = float(hf.top_mm.max())
        targets = np.stack([xs, np.full(xs.size, z_top)], axis=1)
        for v, x in enumerate(scene.positions_mm()):
            eye = (hf.width_mm / 2 + x, z_top + scene.viewer_distance_mm)
            t = trace(hf, eye, targets, profile.clear_refractive_index, profile.black_attenuation_per_mm, STEP_MM)
            out[v, r] = t.reshape(n, RAYS).mean(axis=1)
    return out


def main() -> None:
    args = bench_args(__doc__)
    profile = load_profile()
    lines = [
        machine_line(),
        "",
        "Command: `python benchmarks/bench_trace_stl.py`. " + " ".join(__doc__.split("\n\n")[1].split()),
        "",
        "| light field | print | rows × columns | agreement, mean PSNR (dB) | worst view (dB) | oracle s | ours s |",
        "|---|---|---|---:|---:|---:|---:|",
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
                t0 = time.perf_counter()
                ref = oracle_views(files, layout, profile, scene)
                t_oracle = time.perf_counter() - t0
            t0 = time.perf_counter()
            ours = trace_views(layout, profile, scene, designs, printed=True, exact=False, tolerance_mm=tol)
            t_ours = time.perf_counter() - t0
            a = linear_to_srgb(np.clip(ours.views_linear[..., 0], 0, 1))
            b = linear_to_srgb(np.clip(ref, 0, 1))
            per_view = [psnr_db(float(np.mean((a[v] - b[v]) ** 2))) for v in range(len(a))]
            worst_all = min(worst_all, float(np.mean(per_view)))
            line = (
                f"| {name} | {label} | {layout.rows} × {layout.sampling.columns} | {np.mean(per_view):.1f} | "
                f"{min(per_view):.1f} | {t_oracle:.0f} | {t_ours:.2f} |"
            )
            print(line, flush=True)
            lines.append(line)
    lines += ["", f"- lowest mean agreement over these prints: {worst_all:.1f} dB."]
    print(lines[-1])
    if not args.no_write:
        update_section("The project's trace against an independent trace of the exported STLs", "\n".join(lines))


if __name__ == "__main__":
    main()
