"""A calibration print: a black-thickness step wedge and one scanline of each candidate lens width.

A shop prints it before a large job to measure the black resin's attenuation (the wedge's steps are
``0, 1/N, ..., 1`` of the maximum thickness) and each lens's focus (each lens shows white in the
views from its left half of the field and black in the other half, so the switch is sharp when the
lens focuses and smeared when it does not). The lens rows are the lens test strip: a profilometer
trace across one of their lenses, fitted by ``lenticad fit-surface``, gives the printer's levelling
length (``[printer] surface_smoothing_mm``). :func:`calibration_guide` says where each row is and
what the printed profile should look like for a range of levelling lengths.
"""

from __future__ import annotations

import math

import numpy as np

from ..color import linear_to_srgb
from ..layout import Layout, Sampling


def calibration_layout(profile, *, steps: int = 11, columns: int = 100, wedge_rows: int = 2) -> Layout:
    """A Layout (grayscale, sRGB-encoded values) holding the wedge rows then one row per lens width."""
    lens_px = list(profile.lens_widths_px)
    columns = max(columns, steps, max(lens_px))
    rows = wedge_rows + len(lens_px)
    pixels = np.ones((rows, columns, 1))
    widths: list[int] = []
    offsets = [0]
    levels = int(math.floor(profile.black_max_thickness_mm / profile.layer_mm + 1e-9))
    t_max = levels * profile.layer_mm
    step_cols = np.array_split(np.arange(columns), steps)
    for r in range(wedge_rows):
        for k, cols in enumerate(step_cols):
            t = t_max * k / (steps - 1)
            pixels[r, cols, 0] = linear_to_srgb(np.array(math.exp(-profile.black_attenuation_per_mm * t)))
        widths += [1] * columns
        offsets.append(len(widths))
    darkest = float(linear_to_srgb(np.array(math.exp(-profile.black_attenuation_per_mm * t_max))))
    for i, w in enumerate(lens_px):
        r = wedge_rows + i
        count = columns // w
        for k in range(count):
            pixels[r, k * w : k * w + w // 2, 0] = 1.0
            pixels[r, k * w + w // 2 : (k + 1) * w, 0] = darkest  # the darkest printable gray, not beyond it
        widths += [w] * count + [1] * (columns - count * w)
        offsets.append(len(widths))
    sampling = Sampling(
        columns=columns,
        rows=rows,
        angular_samples=max(lens_px),
        channels=1,
        pixel_pitch_mm=profile.pixel_pitch_mm,
        scanline_height_mm=profile.scanline_height_mm,
        fov_deg=profile.fov_deg,
    )
    zeros = np.zeros(rows)
    return Layout(
        sampling=sampling,
        widths=np.asarray(widths, dtype=np.int32),
        row_offsets=np.asarray(offsets, dtype=np.int64),
        pixels=pixels,
        row_error=zeros,
        row_objective=zeros,
        candidate_widths=tuple(sorted(set(lens_px) | {1})),
        values="srgb",
        profile=profile.to_dict(),
        source="lenticad calibrate",
    )


def calibration_guide(profile, layout: Layout, wedge_rows: int = 2) -> tuple[dict, list[str]]:
    """Where the wedge and the lens strip lie on the calibration print, and the predicted lens profiles.

    Returns ``(guide, csv_lines)``: ``guide`` (JSON-ready) names every row with its y range (mm, from
    the print's edge, as the export places scanlines) and, for lens rows, the lens width and the x of
    the first lens's centre; ``csv_lines`` the designed and printed sag (mm, below the vertex) across
    one lens of each width for levelling lengths 0 (the raw layer staircase), 1/2, 1 and 2 times the
    profile's, to lay a measured trace over.
    """
    from ..optics.printed import PrintedSurfaceModel, printed_sag_mm
    from ..solver.lenses import lens_designs

    designs = lens_designs(layout, profile)
    m, sh, pitch = profile.margin_mm, profile.scanline_height_mm, profile.pixel_pitch_mm
    rows = []
    for r in range(layout.rows):
        y0, y1 = m + r * sh, m + (r + 1) * sh
        if r < wedge_rows:
            rows.append({"row": r, "y_mm": [y0, y1], "what": "black step wedge"})
            continue
        w = int(layout.scanline_widths(r)[0])
        rows.append(
            {
                "row": r,
                "y_mm": [y0, y1],
                "what": "lens strip",
                "lens_width_mm": w * pitch,
                "first_lens_centre_x_mm": m + w * pitch / 2,
                "lens_pitch_mm": w * pitch,
            }
        )
    base = profile.surface_smoothing_mm
    smoothings = [0.0, base / 2, base, 2 * base]
    lines = ["lens_width_mm,x_mm,designed_sag_mm," + ",".join(f"printed_sag_mm_smoothing_{s:g}" for s in smoothings)]
    for _, d in sorted(designs.items()):
        r = d.half_width_mm
        x = np.linspace(-r, r, 4 * int(math.ceil(2 * r / profile.voxel_xy_mm)) + 1)
        cols = [
            printed_sag_mm(d.surface, r, PrintedSurfaceModel(profile.layer_mm, profile.voxel_xy_mm, s), x)
            for s in smoothings
        ]
        designed = d.surface.sag(x)
        for i, xi in enumerate(x):
            lines.append(f"{d.width_mm:g},{xi:.6f},{designed[i]:.6f}," + ",".join(f"{c[i]:.6f}" for c in cols))
    guide = {
        "schema": "lenticad.calibration",
        "rows": rows,
        "surface_smoothing_mm_in_profile": base,
        "predicted_profiles": "lens_profiles.csv",
        "measure": (
            "trace one lens of a lens-strip row across x with a profilometer, from its centre, as depth below "
            "its vertex in mm (x_mm,sag_mm), then: lenticad fit-surface TRACE.csv --lens-width-mm W"
        ),
    }
    return guide, lines


#: The colour chart's patches (mm) and the white gaps between them (pixels, scanlines)
CHART_PATCH_MM = 10.0
CHART_GAP_PX = 4
CHART_PER_ROW = 10


def colour_chart(profile) -> tuple[object, Layout, np.ndarray, dict]:
    """The colour chart's print: (its profile, its layout, (rows·h, m) the stack of every voxel column, its guide).

    One square patch of ``CHART_PATCH_MM`` per stack of the colour layer (the patches of ``colour_chart.csv``, in
    its order, ``CHART_PER_ROW`` to a row), each printed as that stack alone, under flat clear (bare pixels, no
    lens), with white between the patches. A patch row is one scanline of the patch's height (the chart's own
    profile: the colour profile with ``scanline_height_mm`` the patch's), so the baffles fall in the gaps, not
    across a patch. The guide says where each patch's centre lies (mm, in the export's frame) and its stack."""
    from dataclasses import replace

    from ..fabricate.colour_fit import chart_stacks
    from ..fabricate.colour_plane import palette_of, voxel_owners, voxel_rows_per_scanline

    colour = profile.colour
    pitch = profile.pixel_pitch_mm
    patch_px = int(round(CHART_PATCH_MM / pitch))
    gap_mm = CHART_GAP_PX * pitch
    chart = replace(profile, name=f"{profile.name} (colour chart)", scanline_height_mm=CHART_PATCH_MM + gap_mm)
    stacks = chart_stacks(colour, profile.layer_mm)
    palette, _ = palette_of(colour, profile.layer_mm)
    k_count = len(stacks)
    rows = math.ceil(k_count / CHART_PER_ROW)
    columns = CHART_PER_ROW * (patch_px + CHART_GAP_PX) + CHART_GAP_PX
    white = int(np.flatnonzero(stacks[:, -1] == stacks[0].sum())[0])  # the all-white stack
    patch_of = np.full((rows, columns), -1)
    for k in range(k_count):
        r, c = divmod(k, CHART_PER_ROW)
        c0 = CHART_GAP_PX + c * (patch_px + CHART_GAP_PX)
        patch_of[r, c0 : c0 + patch_px] = k
    pixels = palette.linear_rgb[np.where(patch_of >= 0, patch_of, white)]  # (rows, columns, 3), linear
    h = voxel_rows_per_scanline(chart)
    owner = voxel_owners(columns, pitch, chart.voxel_xy_mm)
    gap_rows = int(round(gap_mm / chart.voxel_xy_mm))
    voxel_stack = np.full((rows, h, owner.size), white, dtype=np.uint8)
    for r in range(rows):
        voxel_stack[r, : h - gap_rows] = np.where(patch_of[r, owner] >= 0, patch_of[r, owner], white)[None, :]
    sampling = Sampling(
        columns=columns,
        rows=rows,
        angular_samples=1,
        channels=3,
        pixel_pitch_mm=pitch,
        scanline_height_mm=chart.scanline_height_mm,
        fov_deg=profile.fov_deg,
    )
    zeros = np.zeros(rows)
    layout = Layout(
        sampling=sampling,
        widths=np.ones(rows * columns, dtype=np.int32),
        row_offsets=np.arange(rows + 1, dtype=np.int64) * columns,
        pixels=pixels,
        row_error=zeros,
        row_objective=zeros,
        candidate_widths=(1,),
        values="linear",
        profile=chart.to_dict(),
        source="lenticad calibrate (colour chart)",
    )
    m = profile.margin_mm
    patches = []
    for k in range(k_count):
        r, c = divmod(k, CHART_PER_ROW)
        x0 = m + (CHART_GAP_PX + c * (patch_px + CHART_GAP_PX)) * pitch
        y0 = m + r * chart.scanline_height_mm
        patches.append({"patch": k, "centre_mm": [x0 + CHART_PATCH_MM / 2, y0 + CHART_PATCH_MM / 2]})
    guide = {
        "schema": "lenticad.colour_chart",
        "patch_mm": CHART_PATCH_MM,
        "patches": patches,
        "stacks": "colour_chart.csv (patch k is its row k)",
        "measure": "measure each patch's colour at its centre (sRGB, linear RGB or CIELAB D65) into a CSV, then: "
        f"lenticad fit-colour MEASURED.csv --profile {profile.name}",
    }
    return chart, layout, voxel_stack.reshape(rows * h, owner.size), guide
