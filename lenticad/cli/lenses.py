"""``lenticad lenses`` and ``lenticad fit-surface``: lens designs and measured surfaces."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from ..exceptions import ParameterError
from ..output import staged_output
from .options import (
    ModelOpt,
    ProfileOpt,
    _renamed,
)
from .ui import (
    ImageSurfaceChoice,
    ModelChoice,
    _v,
    console,
    stdout,
)


def lenses_cmd(
    out: Path | None = typer.Option(None, "-o", "--out", help="Output folder (not needed with --clear-cache alone)."),
    profile: str = ProfileOpt,
    width_mm: float | None = typer.Option(
        None, "--lens-width-mm", help="Design this lens width in mm (default: every width of the profile)."
    ),
    width_mm_old: float | None = typer.Option(
        None, "--width-mm", hidden=True, help="Deprecated spelling of --lens-width-mm."
    ),
    model: ModelChoice = typer.Option(ModelChoice.aspheric, "--model", help="Lens model."),
    image_surface: ImageSurfaceChoice = typer.Option(
        ImageSurfaceChoice.planar, "--image-surface", help="Image surface shape."
    ),
    rays: int = typer.Option(33, "--rays", help="Rays per view across the aperture."),
    asphere_terms: int = typer.Option(
        2, "--asphere-terms", help="Even terms beyond the conic: 2 = a4, a6; up to 5 (a12)."
    ),
    viewer_distance_mm: float | None = typer.Option(
        None,
        "--viewer-distance-mm",
        help="Tilt the edge lens of the print towards a viewer this far away, and report its errors.",
    ),
    compare: bool = typer.Option(
        True, "--compare/--no-compare", help="Also tabulate every model x image surface at the first width."
    ),
    clear_cache_: bool = typer.Option(False, "--clear-cache", help="Delete the cached designs first."),
) -> None:
    """Design the lenslets by ray tracing: JSON per lens, Figure-4-style ray diagrams, comparison table."""
    import json as _json

    from ..profiles import load_profile
    from ..solver.lens_report import comparison, plot_ray_diagram, write_comparison
    from ..solver.lenses import cache_dir, clear_cache

    model, image_surface = _v(model), _v(image_surface)
    width_mm = _renamed(width_mm, width_mm_old, "--lens-width-mm", "--width-mm")
    prof = load_profile(profile)
    if clear_cache_:
        console.print(f"removed {clear_cache()} cached design(s) from {cache_dir()}")
        if out is None:
            return
    if out is None:
        raise ParameterError("-o/--out: give the folder for the designs (only --clear-cache needs none)")
    widths = [width_mm] if width_mm is not None else list(prof.lens_widths_mm)
    designs = [_checked_design(prof, w, (model, image_surface, rays, asphere_terms)) for w in widths]
    from rich.progress import track

    with staged_output(out, "lenses") as tmp:
        summary = []
        for d in track(designs, description="writing designs", console=console, transient=True):
            name = f"lens_{d.width_mm:g}mm"
            record = d.to_dict()
            if viewer_distance_mm is not None:
                record["edge_lens"] = _edge_lens_record(d, prof, viewer_distance_mm)
            (tmp / f"{name}.json").write_text(_json.dumps(record, indent=1) + "\n")
            plot_ray_diagram(d, tmp / f"{name}.png")
            summary.append((d.width_mm, d.spec.views, d.rms_px, max(d.per_view_rms_px), d.sag_mm, d.thickness_mm))
        if compare:
            d0 = designs[0]
            rows = comparison(
                prof.fov_deg,
                prof.clear_refractive_index,
                d0.spec.views,
                d0.width_mm,
                rays_per_view=rays,
                asphere_terms=asphere_terms,
            )
            write_comparison(
                rows,
                tmp,
                f"W = {d0.width_mm:g} mm, F = {prof.fov_deg:g} deg, n = {prof.clear_refractive_index:g}, "
                f"{d0.spec.views} views",
            )
    t = Table(title=f"{model} lenses, {image_surface} image surface")
    for col in ("width (mm)", "views", "rms (px)", "worst view (px)", "height (mm)", "depth (mm)"):
        t.add_column(col, justify="right")
    for row in summary:
        t.add_row(f"{row[0]:g}", str(row[1]), f"{row[2]:.4f}", f"{row[3]:.4f}", f"{row[4]:.3f}", f"{row[5]:.2f}")
    stdout.print(t)
    console.print(f"wrote {len(designs)} design(s) into {out}")


def _checked_design(prof, width_mm: float, lenses: tuple):
    """The design of a ``width_mm`` lens for ``prof`` with ``lenses`` = (model, image surface, rays per view,
    asphere terms), refused in one line when the width is not whole pixels, does not fit or cannot be printed."""
    from ..profiles import check_lens_fits
    from ..solver.lenses import DesignSpec, design_lens, require_manufacturable

    model, image_surface, rays, asphere_terms = lenses
    views = int(round(width_mm / prof.pixel_pitch_mm))
    if views < 1 or abs(views * prof.pixel_pitch_mm - width_mm) > 1e-9:
        raise ParameterError(f"--lens-width-mm: {width_mm} mm is not a whole number of {prof.pixel_pitch_mm} mm pixels")
    check_lens_fits(
        width_mm,
        prof.fov_deg,
        prof.clear_refractive_index,
        prof.tray_mm,
        {"base_mm": prof.base_mm, "black_max_thickness_mm": prof.black_max_thickness_mm},
        "--lens-width-mm: ",
    )
    spec = DesignSpec(prof.fov_deg, prof.clear_refractive_index, views, model, image_surface, rays, asphere_terms)
    design = design_lens(spec, width_mm)
    require_manufacturable(design, prof)
    return design


def _edge_lens_record(d, prof, viewer_distance_mm: float) -> dict:
    """The print's edge lens tilted towards a viewer ``viewer_distance_mm`` away: its rotated design and the
    errors of both, as ``lenses --viewer-distance-mm`` records them."""
    from ..solver.lenses import axis_tilt_deg, evaluate_design, evaluate_design_split, view_angles_deg

    edge_x = prof.tray_mm[0] / 2 - d.width_mm / 2
    tilt = float(axis_tilt_deg(edge_x, viewer_distance_mm))
    rotated = d.rotated(tilt)
    seen = view_angles_deg(d.spec.fov_deg, d.spec.views) + tilt
    return {
        "x_mm": edge_x,
        "viewer_distance_mm": viewer_distance_mm,
        "tilt_deg": tilt,
        "rotated_design": rotated.to_dict(),  # coefficients in mm, decentre, image surface
        "per_view_rms_px_rotated": evaluate_design(rotated, seen).tolist(),
        # the upright lens seen from the viewer: how much light misses its column, and how
        # sharp the rest is (a miss is not a focus error, so the two are reported apart)
        "unrotated": evaluate_design_split(d, seen),
    }


def fit_surface_cmd(
    trace: Path = typer.Argument(
        ..., help="CSV x_mm,sag_mm across one printed lens from its centre (depth below the vertex)."
    ),
    lens_width_mm: float = typer.Option(
        ..., "--lens-width-mm", help="Width of the traced lens (a width of the profile)."
    ),
    profile: str = ProfileOpt,
    model: ModelChoice = ModelOpt,
) -> None:
    """Fit the printer's levelling length ([printer] surface_smoothing_mm) to a profilometer trace of
    one lens of `lenticad calibrate`'s lens strip."""
    import numpy as np

    from ..optics.printed import fit_surface_smoothing
    from ..profiles import load_profile
    from ..solver.lenses import DesignSpec, design_lens

    prof = load_profile(profile)
    views = int(round(lens_width_mm / prof.pixel_pitch_mm))
    if lens_width_mm not in prof.lens_widths_mm:
        raise ParameterError(
            f"--lens-width-mm: {lens_width_mm:g} mm is not a lens width of profile {prof.name} "
            f"({', '.join(f'{w:g}' for w in prof.lens_widths_mm)})"
        )
    try:
        data = np.loadtxt(trace, delimiter=",", ndmin=2, comments="#", skiprows=_header_rows(trace))
    except (OSError, ValueError) as exc:
        raise ParameterError(f"{trace}: expected a CSV of two numeric columns x_mm,sag_mm ({exc})") from None
    if data.shape[1] != 2:
        raise ParameterError(f"{trace}: expected two columns x_mm,sag_mm, got {data.shape[1]}")
    d = design_lens(DesignSpec(prof.fov_deg, prof.clear_refractive_index, views, _v(model)), lens_width_mm)
    try:
        s, rms, rms_design = fit_surface_smoothing(
            data[:, 0], data[:, 1], d.surface, d.half_width_mm, prof.layer_mm, prof.voxel_xy_mm
        )
    except ValueError as exc:
        raise ParameterError(f"{trace}: {exc}") from None
    t = Table(title=f"{trace.name}: {len(data)} points across a {lens_width_mm:g} mm lens")
    for col in ("fitted surface_smoothing_mm", "rms residual (um)", "designed surface rms residual (um)"):
        t.add_column(col, justify="right")
    t.add_row(f"{s:.4f}", f"{rms * 1e3:.2f}", f"{rms_design * 1e3:.2f}")
    stdout.print(t)
    stdout.print(f"put in your profile's [printer] section: surface_smoothing_mm = {s:.4f}", markup=False)


def _header_rows(path: Path) -> int:
    """1 when the CSV's first line is a header (not numbers), else 0."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            first = fh.readline()
    except OSError:
        return 0
    try:
        [float(v) for v in first.strip().split(",") if v.strip()]
        return 0
    except ValueError:
        return 1
