"""Files for the printer and for inspection, per strip, plus a manifest.

Per tile ``NN`` (a strip along y, or with a print wider than the tray a strip of one tile column):
``<name>_tNN_clear.step`` and ``<name>_tNN_black.step`` (exact B-rep, one solid per
face-extrusion, abutting exactly), ``<name>_tNN_assembly.step`` (both, as named parts (coloured with
``assembly_colours``),
for FreeCAD), ``<name>_tNN.3mf`` (two mesh objects with base materials named after the resins, for
the printer software), and ``<name>_tNN_clear.stl`` / ``<name>_tNN_black.stl`` (one object each, for
OpenSCAD, which unions the objects of a multi-object 3MF and would merge the materials). Then
``inspect.scad`` (imports every STL in its colour), the approximated-colour backlight
(``backlight.png``/``.exr``) and ``manifest.json`` (files with sha256, materials, volumes, bounding
boxes, triangle counts, tolerances). Strips are built and written in parallel processes.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ManufacturingError, ParameterError
from ..layout import NO_LENS_WIDTH, Layout
from ..solver.lenses import lens_designs
from .geometry import PrintGeometry, build_geometry
from .manifest import material_names, print_manifest, write_manifest
from .options import ExportOptions, ExportRun, options_with, split_export_keywords
from .scad import write_inspect_scad
from .tasks import export_fingerprint, merge_strip_parts, plan_tasks, run_tasks
from .tiles import Strip, plan_strips


@dataclass
class Fabrication:
    """Everything decided before geometry is built."""

    geometry: PrintGeometry
    strips: list[Strip]
    designs: dict
    thickness_bins: np.ndarray
    thickness_report: Any  # None for a colour print
    gray: np.ndarray | None  # None for a colour print
    image_plane_mm: float | None = None  # a colour printer's image plane (colour over white) under every pixel
    pixels_linear: np.ndarray | None = None  # a colour print's pixels (rows, n, 3), linear, physical order
    profile: Any = None
    voxel_stacks: np.ndarray | None = None  # a colour print's voxel stacks given, not halftoned (the colour chart)


def prepare(
    layout: Layout,
    profile,
    options: ExportOptions | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    **fields: Any,
) -> Fabrication:
    """Check that the profile can make the layout, then compute gray, thickness, designs, geometry, strips.

    Raises a clear error before any geometry is built when a lens is narrower than the printer's
    minimum, black would be thicker than allowed, or the print does not fit the tray. With
    ``rotation`` (a :class:`~lenticad.solver.lenses.LensRotation`) every lens is designed for its
    tilt towards the viewer; ``progress(done, total)`` follows those designs. ``fields`` name fields of
    :class:`~lenticad.cad.options.ExportOptions` (``gray="luminance"``) applied to ``options``.
    """
    from ..fabricate.gray import GRAY_METHODS, print_thickness_mm

    options = options_with(options, fields)
    gray, tiling, max_black_mm = options.gray, options.tiling, options.max_black_mm

    s = layout.sampling
    if s.pixel_pitch_mm is not None and abs(s.pixel_pitch_mm - profile.pixel_pitch_mm) > 1e-12:
        raise ParameterError(
            f"layout pixels are {s.pixel_pitch_mm} mm, profile {profile.name} prints {profile.pixel_pitch_mm} mm"
        )
    if s.scanline_height_mm is not None and abs(s.scanline_height_mm - profile.scanline_height_mm) > 1e-12:
        raise ParameterError(
            f"layout scanlines are {s.scanline_height_mm} mm, profile {profile.name} prints "
            f"{profile.scanline_height_mm} mm"
        )
    narrow = sorted({int(w) for w in np.unique(layout.widths)} - {NO_LENS_WIDTH})
    too_small = [w for w in narrow if w * profile.pixel_pitch_mm < profile.min_lens_width_mm - 1e-12]
    if too_small:
        raise ManufacturingError(
            f"layout uses lenses of {[w * profile.pixel_pitch_mm for w in too_small]} mm, narrower than the printer's "
            f"minimum lens width {profile.min_lens_width_mm:g} mm (profile [lenses] min_width_mm)"
        )
    black_max = profile.black_max_thickness_mm if max_black_mm is None else float(max_black_mm)
    if not black_max > 0:  # also NaN
        raise ManufacturingError(
            f"`max_black_mm` {black_max:g}: expected a thickness > 0 mm (no black at all makes no gray; "
            f"at most {profile.black_max_thickness_mm:g} mm, the profile's)"
        )
    if black_max > profile.black_max_thickness_mm + 1e-12:
        raise ManufacturingError(
            f"`max_black_mm` {black_max:g}: black thicker than the profile allows "
            f"({profile.black_max_thickness_mm:g} mm)"
        )
    width = 2 * profile.margin_mm + s.columns * profile.pixel_pitch_mm
    if not tiling and width > profile.tray_mm[0] + 1e-9:
        raise ManufacturingError(
            f"print is {width:g} mm wide, the tray holds {profile.tray_mm[0]:g} mm (profile [printer] tray_mm); "
            "enable tiling to print it in tiles"
        )
    depth = 2 * profile.margin_mm + s.rows * profile.scanline_height_mm
    if not tiling and depth > profile.tray_mm[1] + 1e-9:
        raise ManufacturingError(
            f"print is {depth:g} mm long, the tray holds {profile.tray_mm[1]:g} mm; enable tiling to print it in strips"
        )
    if gray not in GRAY_METHODS:
        raise ParameterError(f"`gray`: expected one of {', '.join(GRAY_METHODS)}, got {gray!r}")
    plane_mm = colour_image_plane_mm(profile, options)
    if plane_mm is None:
        g, t, report = print_thickness_mm(
            layout.pixels, layout.values, profile, method=gray, max_thickness_mm=black_max
        )
    else:  # a colour printer: under every pixel the same colour layer over white, no gray and no black
        g, report = None, None
        t = np.full((layout.rows, s.columns), plane_mm)
    designs = lens_designs(layout, profile, model=options.model, image_surface=options.image_surface)
    geom = build_geometry(
        layout,
        designs,
        t,
        profile,
        max_black_mm=plane_mm if report is None else report.max_thickness_mm,
        rotation=options.rotation,
        progress=progress,
        black_lift=options.black_lift,
    )
    strips = plan_strips(geom, profile, tiling=tiling)
    pixels = None
    if plane_mm is not None:
        from ..fabricate.colour_plane import layout_linear_rgb

        pixels = layout_linear_rgb(layout)
    return Fabrication(geom, strips, designs, t, report, g, plane_mm, pixels, profile)


def _checked_stacks(voxel_stacks: np.ndarray, fab: Fabrication, profile) -> np.ndarray:
    """``voxel_stacks`` as uint8 once it is a colour print's (rows·h, m) table of valid stack indices."""
    from ..fabricate.colour_plane import palette_of, voxel_owners, voxel_rows_per_scanline

    if fab.pixels_linear is None:
        raise ParameterError(f"voxel stacks given, but profile {profile.name!r} prints no colour image plane")
    rows, n = fab.pixels_linear.shape[:2]
    shape = (rows * voxel_rows_per_scanline(profile), voxel_owners(n, profile.pixel_pitch_mm, profile.voxel_xy_mm).size)
    count = len(palette_of(profile.colour, profile.layer_mm)[1])
    v = np.asarray(voxel_stacks)
    if v.shape != shape or not np.issubdtype(v.dtype, np.integer) or v.min() < 0 or v.max() >= count:
        raise ParameterError(f"voxel stacks: expected {shape} integers in 0..{count - 1}, got {v.shape} {v.dtype}")
    return v.astype(np.uint8)


def _join_slices(out: Path, strip: Strip, entry: dict, fab: Fabrication, profile, name: str) -> None:
    """Join a colour print strip's slice parts into its slice stack (:func:`lenticad.cad.slices.join_slice_parts`)
    and name it in the strip's manifest entry in their place."""
    from .slices import join_slice_parts
    from .tasks import file_sha256, slice_part_name

    records = entry.pop("slice_parts")
    parts = [(out / entry["files"].pop(slice_part_name(*r["layers"]))["path"], r) for r in records]
    path = out / f"{name}_t{strip.index:02d}_slices.zip"
    t0 = time.perf_counter()
    entry["slices"] = join_slice_parts(path, parts, fab.geometry, strip, profile)
    entry["timings_s"]["slices_join_s"] = time.perf_counter() - t0
    entry["files"]["slices"] = {"path": path.name, "bytes": path.stat().st_size, "sha256": file_sha256(path)}


def colour_image_plane_mm(profile, options: ExportOptions) -> float | None:
    """How deep a colour printer's image plane is under each pixel (its colour layer over its white layer), or
    None for a gray print (black columns over a backlight). A profile with a ``[colour]`` section prints colour;
    ``black_lift`` belongs to the gray print and is refused with it."""
    colour = profile.colour
    if colour is None:
        return None
    if options.black_lift:
        raise ParameterError(
            f"`black_lift` {options.black_lift:g}: profile {profile.name!r} prints an opaque colour image plane, "
            "which has no black column to lift (expected 0)"
        )
    return float(colour.colour_layer_mm + colour.white_layer_mm)


def check_mesh_size(fab: Fabrication, tolerance_mm: float, jobs: int | None, memory_gb: float | None) -> int:
    """Estimate the meshes' size before building any (:func:`~lenticad.cad.mesh.estimate_triangles`, the largest
    strip) and refuse, in one line, an export whose meshing would not fit: ``jobs`` strips at once within
    ``memory_gb`` (default: the memory available now). Returns the estimated triangles of the largest strip."""
    from ..executors import available_memory_bytes
    from .mesh import MESH_BYTES_PER_TRIANGLE, estimate_triangles

    if not fab.strips:
        return 0
    largest = max(fab.strips, key=lambda st: st.row_end - st.row_start)
    triangles = estimate_triangles(fab.geometry, largest, tolerance_mm)
    workers = max(1, min(len(fab.strips), jobs or os.cpu_count() or 1))
    need = triangles * MESH_BYTES_PER_TRIANGLE * workers
    budget = memory_gb * 1e9 if memory_gb is not None else available_memory_bytes()
    if budget is not None and need > budget:
        where = f"`memory_gb` {memory_gb:g}" if memory_gb is not None else f"the {budget / 1e9:.1f} GB available"
        raise ParameterError(
            f"`tolerance_mm` {tolerance_mm:g}: the meshes would hold about {triangles / 1e6:.1f} million triangles per "
            f"strip ({need / 1e9:.1f} GB for {workers} strip(s) at once), more than {where}; give a coarser "
            "tolerance (default 0.001 mm), fewer `jobs` or more memory"
        )
    return triangles


def export_print(
    layout: Layout,
    profile,
    out_dir: str | Path,
    options: ExportOptions | None = None,
    run: ExportRun | None = None,
    *,
    backlight: np.ndarray | None = None,
    voxel_stacks: np.ndarray | None = None,
    **fields: Any,
) -> dict:
    """Write every file of a print into ``out_dir``; returns the manifest.

    What is built comes from ``options`` (:class:`~lenticad.cad.options.ExportOptions`), how the export runs
    from ``run`` (:class:`~lenticad.cad.options.ExportRun`); ``fields`` naming fields of either are applied on
    top (``export_print(layout, profile, out, tolerance_mm=0.002, jobs=2)``), and an unknown one is refused.

    Options
    -------
    name : str
        File name stem (``<name>_tNN_clear.step`` ...).
    tolerance_mm : float
        Chordal tolerance of the meshes (3MF, STL); STEP is exact.
    pcurves, step, assembly : bool
        STEP with parametric curves; write STEP at all; also the assembly STEP per tile.
    step_compress : bool
        Write each STEP gzip-compressed as ``.stpZ`` (FreeCAD reads it) instead of ``.step``.
    step_writer : "lenticad" or "occt"
        Who writes the per-material STEP files: lenticad's direct writer (:mod:`lenticad.cad.step`,
        the default) or OCCT's translator from the built solids (the same solids, about twice the
        size and several times the time; always used with ``pcurves``).
    model, image_surface : str
        Lens model and image surface to build.
    gray : "color2gray", "luminance" or "value"
        Colour-to-gray conversion of colour layouts.
    max_black_mm : float, optional
        Thickest black (default and limit: the profile's).
    black_lift : float in [0, 1]
        The part of each lens pixel's black column raised above its image surface into the lens body, as far
        as the body has room (0: the column hangs below the image surface, the paper's print; see
        :func:`lenticad.cad.geometry.scanline_faces`). A lifted column is shorter below the image surface, so
        fewer rays on their way to the backlight cross it (``benchmarks/bench_trace_gain.py``).
    backlight_fit : str
        How ``backlight`` was made, for the manifest.
    layout_files : bool
        Also write ``layout`` itself (``layout.json``, ``layout.npz``) and name it in the manifest: for a layout
        solved again for the lenses built here (``export --resolve``), so the print's pixels are on record.
    tiling : bool
        Split a print longer than a strip (or wider than the tray) into tiles.
    rotation : LensRotation, optional
        Turn the lenses towards a viewer.
    assembly_colours : bool
        Colour the assembly's parts (not byte-reproducible; see :func:`lenticad.cad.step_occt.write_step_assembly`).

    Parameters
    ----------
    layout : Layout
    profile : PrintProfile
    out_dir : str or Path
    options : ExportOptions, optional
        What is built (the fields below; default: their defaults).
    run : ExportRun, optional
        How the export runs: ``jobs``, ``resume``, ``tiles``, ``memory_gb``, ``map_tasks``, ``progress``,
        ``design_progress`` (default: a local pool of one process per core, every tile).
    **fields
        Fields of either, applied on top of ``options`` and ``run``.
    backlight : ndarray (rows, columns, 3), optional
        The colour backlight to write (linear RGB under each physical pixel column), made by ``backlight_fit``
        (:class:`~lenticad.kinds.BacklightFit`; ``"traced"``:
        :func:`lenticad.simulation.backlight_fit.traced_backlight`, which the CLI passes); the paper's per-lens
        colours if None.
    voxel_stacks : ndarray (rows·h, m) uint8, optional
        A colour print's stack of every voxel column (:func:`lenticad.fabricate.colour_plane.halftone_stacks`'
        layout), printed as given instead of halftoned from the pixels: the colour chart's patches, one stack each.

    ``run.map_tasks(func, jobs)`` runs the strip tasks (default: a local process pool of ``jobs``
    processes; see :mod:`lenticad.executors` for dask.distributed). With ``run.resume``, tasks that an
    interrupted export into the same folder finished (recorded in ``.parts/``) are not run again.
    ``run.tiles`` exports only those tiles (strip indices; the manifest says the export is partial): a
    way to share one print's tiles between machines, or to check a few before the whole run.
    ``run.memory_gb`` bounds the meshing's estimated memory (default: what is available now); an export that
    would not fit, or a ``tolerance_mm`` finer than a printer resolves, is refused before any mesh is built.
    """
    options, run = split_export_keywords(options, run, fields)
    options.check_for(profile)
    t_start = time.perf_counter()
    fab = prepare(layout, profile, options, progress=run.design_progress)
    if voxel_stacks is not None:
        fab.voxel_stacks = _checked_stacks(voxel_stacks, fab, profile)
    prepare_s = time.perf_counter() - t_start
    all_strips = fab.strips
    if run.tiles is not None:
        unknown = sorted(set(run.tiles) - {s.index for s in all_strips})
        if unknown:
            raise ParameterError(f"`tiles`: the print has tiles 0..{len(all_strips) - 1}, not {unknown}")
        fab.strips = [s for s in all_strips if s.index in run.tiles]
    check_mesh_size(fab, options.tolerance_mm, run.jobs, run.memory_gb)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = material_names(profile, fab)
    fingerprint = export_fingerprint(layout, profile, options.record())
    tasks = plan_tasks(fab, out, names, options, fingerprint, slice_parts=run.jobs or os.cpu_count() or 1)
    results = run_tasks(tasks, run, fingerprint, profile, options.gray)
    pieces: dict[int, list[dict]] = {}  # each strip's task results, in part order
    for task, result in zip(tasks, results, strict=True):
        pieces.setdefault(task.strip.index, []).append(result)
    entries = [merge_strip_parts(strip, pieces[strip.index]) for strip in fab.strips]
    for strip, entry in zip(fab.strips, entries, strict=True):
        if "slice_parts" in entry:
            _join_slices(out, strip, entry, fab, profile, options.name)
    from ..fabricate.backlight import write_backlight

    # a colour print's image plane is opaque: its light is the room's (front-lit) or a plain white light behind it
    backlight_files = write_backlight(layout, out, image=backlight) if fab.image_plane_mm is None else []
    scad = write_inspect_scad(out, entries, fab.geometry, profile)
    printed_layout = []
    if options.layout_files:  # the layout printed here is not the one given on the command line (export --resolve)
        from ..layout import save_layout

        save_layout(layout, out)
        printed_layout = [out / "layout.json", out / "layout.npz"]
    record = {**options.record(), "rotation": options.rotation}
    files = [*backlight_files, scad, *printed_layout]
    manifest = print_manifest(layout, profile, fab, all_strips, entries, record, files, options.backlight_fit)
    write_manifest(out, manifest)
    # what this run measured: returned (and printed by the CLI), not written, so every file is reproducible
    manifest["wall_time_s"] = time.perf_counter() - t_start
    manifest["prepare_s"] = prepare_s
    manifest["largest_task_process_peak_rss_mb"] = max((r.get("peak_rss_mb", 0.0) for r in results), default=0.0)
    return manifest
