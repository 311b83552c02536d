"""The stages composed: light field + print profile -> display grid -> Layout."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import ParameterError
from .layout import Layout, Sampling
from .lightfield import LightField, print_size, to_display_grid
from .profiles import PrintProfile
from .solver import distribute
from .solver.optics_model import layout_viewing, recorded_viewer, viewing_for
from .solver.options import SolveOptions, solve_options


@dataclass(frozen=True)
class Problem:
    """What the solver is given: the resampled grid, its sampling and the candidate widths."""

    grid: np.ndarray  # (U, rows, n, C) float64
    sampling: Sampling
    widths: tuple[int, ...]


def _total_memory_bytes() -> int:
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - platforms without sysconf
        return 1 << 62


def check_print_size(columns: int, rows: int, widths, profile: PrintProfile, views: int, channels: int) -> None:
    """Refuse, with the numbers, before any large allocation: a print narrower than its smallest lens, or
    one whose in-memory solve (the display grid in float64, twice over while resampling) exceeds this
    machine's memory."""
    lenses = [w for w in widths if w > 1]
    pitch, line = profile.pixel_pitch_mm, profile.scanline_height_mm
    tray_mm = float(profile.tray_mm[0])
    too_wide = [w for w in lenses if w * pitch > tray_mm]
    if too_wide:
        raise ParameterError(
            f"`widths`: a {too_wide[0]} px lens is {too_wide[0] * pitch:g} mm wide, wider than the printer's "
            f"{tray_mm:g} mm tray; give widths up to {int(tray_mm // pitch)} px"
        )
    if lenses and columns < min(lenses):
        raise ParameterError(
            f"`width_mm`: the print would be {columns} pixel(s) = {columns * pitch:g} mm wide, narrower than its "
            f"smallest lens ({min(lenses)} px = {min(lenses) * pitch:g} mm); give at least {min(lenses) * pitch:g} mm"
        )
    U = min(max(widths), views)
    need = 2 * 8 * U * rows * columns * channels
    have = _total_memory_bytes()
    if need > have:
        raise ParameterError(
            f"`width_mm`/`height_mm`: the print would be {columns} x {rows} pixels ({columns * pitch / 1000:g} x "
            f"{rows * line / 1000:g} m); solving it in memory needs about {need / 1e9:.1f} GB, this machine has "
            f"{have / 1e9:.1f} GB: solve it in blocks (`memory_gb`, optimize_streaming) or check the size"
        )


def prepare(
    lightfield: LightField,
    profile: PrintProfile,
    *,
    widths: Sequence[int] | None = None,
    width_mm: float | None = None,
    height_mm: float | None = None,
    filter: str = "cubic",
) -> Problem:
    """Resample ``lightfield`` once to the print's sampling.

    Columns = print width / pixel pitch, rows = print height / scanline height, angular samples
    U = min(widest candidate width, number of views).

    Parameters
    ----------
    lightfield : LightField
        Views (V, H, W, C).
    profile : PrintProfile
    widths : sequence of int, optional
        Candidate element widths in pixels (default: the profile's; 1 = bare pixel).
    width_mm, height_mm : float, optional
        Print size (default: one column per input column, the views' aspect ratio kept).
    filter : str
        Resampling filter: cubic, linear, box or lanczos3.

    Returns
    -------
    Problem
        ``grid`` (U, rows, columns, C) float64, ``widths`` and ``sampling``.
    """
    from .solver.distribution import check_widths

    cands = check_widths(widths if widths is not None else profile.candidate_widths_px)
    if max(cands) < 2:  # width 1 is the bare pixel: no lens would be printed at all
        raise ParameterError(
            f"`widths`: expected at least one lens width of 2 pixels or more (1 is a bare pixel, no "
            f"lens), got {list(cands)}"
        )
    columns, rows = print_size(lightfield, profile.pixel_pitch_mm, profile.scanline_height_mm, width_mm, height_mm)
    check_print_size(columns, rows, cands, profile, lightfield.num_views, lightfield.channels)
    U = min(max(cands), lightfield.num_views)
    grid = to_display_grid(lightfield, U, rows, columns, filter)
    sampling = Sampling(
        columns=columns,
        rows=rows,
        angular_samples=U,
        channels=lightfield.channels,
        pixel_pitch_mm=profile.pixel_pitch_mm,
        scanline_height_mm=profile.scanline_height_mm,
        fov_deg=profile.fov_deg,
    )
    return Problem(grid=grid, sampling=sampling, widths=cands)


def optimize(
    lightfield: LightField,
    profile: PrintProfile,
    options: SolveOptions | None = None,
    *,
    progress: Callable[[int, int], None] | bool = True,
    on_stage: Callable[[str, int | None], Callable[[int, int], None]] | None = None,
    while_compiling: Callable[[], None] | None = None,
    **fields: Any,
) -> tuple[Layout, np.ndarray]:
    """Optimal content-adaptive layout of ``lightfield`` printed with ``profile``.

    What is solved for comes from ``options`` (:class:`~lenticad.solver.options.SolveOptions`, validated where
    made); ``fields`` naming its fields are applied on top (``optimize(lf, profile, weight=0.5)``), an unknown
    one is refused.

    Parameters
    ----------
    lightfield : LightField
        The views (one row), as :func:`lenticad.load_lightfield` reads them.
    profile : PrintProfile
        Printer and display numbers (pixel pitch, scanline height, field of view, lens set).
    options : SolveOptions, optional
        What is solved for (the fields below; default: their defaults).
    **fields
        Fields of :class:`~lenticad.solver.options.SolveOptions`, applied on top of ``options``.
    progress : bool or callable(done, total)
        Progress bar (True), a callback, or nothing.
    on_stage : callable(name, total) -> callable(done, total), optional
        Told when a stage starts ("designing lenses", "compiling kernels, once" / "loading kernels",
        "solving scanlines"); returns the progress callback of that stage. Takes over from
        ``progress`` for the solve. With it, on a cold start the kernels compile in a second process while
        the lenses are designed here.
    while_compiling : callable(), optional
        Work to do here while that second process compiles (``lenticad run``: the export's and the scoring's kernels).

    Options
    -------
    widths : sequence of int, optional
        Candidate element widths in pixels (default: the profile's; 1 = a bare pixel).
    weight : float in [0, 1], optional
        Spatial/angular weighting factor (0.5 = the paper's equal weighting); None: the plain error.
    window : int
        Multi-scanline window half-width: a lens's error is summed over +-window scanlines.
    width_mm, height_mm : float, optional
        Print size (default: one column per input column, the views' aspect ratio).
    filter : str
        Resampling filter: cubic, linear, box or lanczos3.
    error_model : "optics" or "pinhole"
        ``optics`` (default): each lens's error is what a viewer sees through the lens the export builds
        (its design ``model``/``image_surface`` ray traced, through the printed surface when
        ``printed_surface``); ``pinhole``: the paper's box error, bit for bit as before.
    model, image_surface : str
        The lens designs the optics model traces (as ``lenticad export --model/--image-surface``).
    printed_surface : bool
        Trace the lenses as printed (:mod:`lenticad.optics.printed`) rather than as designed.
    viewer_distance_mm, viewer_path_mm : float, (float, float), optional
        Where the viewer will be (``optics`` only): every angular sample of a lens counts by how much of
        this path sees it (:class:`~lenticad.solver.optics_model.Viewing`). No viewer given: the default
        viewing zone (a viewer anywhere 400..2000 mm away on -300..300 mm); ``viewer_distance_mm=inf``: every
        direction alike.
    viewing_zone_mm : (float, float), optional
        Instead of ``viewer_distance_mm``: a viewer anywhere from near to far away (mm) on ``viewer_path_mm``
        (default: -300..300 mm, the default zone's path), every distance alike (``optics`` only).
    regular_px : int, optional
        Instead of the adaptive layout, the regular lenticular of this lens width (``columns // w`` lenses
        from the left edge, bare pixels in the rest) with its pixels solved exactly as the adaptive print's
        (same error model, lenses and viewer): a print to compare with, that ``export`` and ``simulate``
        take like any layout (``Layout.regular_px`` says what it is). The light field is sampled as for the
        adaptive solve over ``widths`` (the same angular samples, so the two compare like for like);
        ``weight`` and ``window`` do not apply.
    crossing : bool
        ``optics`` only (default on): also charge at every width step the light a deeper neighbour's black
        absorbs below (the print as built, measured by the physical trace: :mod:`lenticad.simulation.crossing`),
        for a neighbour passing a quarter of the light (``Layout.crossing_black_mm``). A colour printer profile (a
        ``[colour]`` section) prints an opaque image plane, which no ray crosses: nothing is charged there.
    check_scene : Scene, optional
        Check every scanline under this scene (its simulation, the physical trace for a print with depth
        steps, is the judge): a scanline is taken from the adaptive solve or from the same scanline of a
        regular lenticular (pixels solved alike), whichever the scene shows best
        (:mod:`lenticad.simulation.scanline_check`; recorded as ``Layout.scanline_check``).
    colour_gamut : bool
        Map the targets into the profile's colour printer gamut before the solve (a profile with a ``[colour]``
        section: :func:`lenticad.fabricate.colour_plane.gamut_mapped`), so the solve aims at what the printer can
        print; the returned grid is still the input as resampled (the reference). Recorded as
        ``Layout.colour_gamut``.

    Returns
    -------
    (Layout, (U, rows, n, C) float array)
        The layout and the display grid it was solved on.
    """
    opts = solve_options(options, fields)
    problem = prepare(
        lightfield, profile, widths=opts.widths, width_mm=opts.width_mm, height_mm=opts.height_mm, filter=opts.filter
    )
    display_grid, gamut = problem.grid, None
    if opts.colour_gamut:  # the solve aims at what the colour printer can print; the input stays the reference
        problem, gamut = _in_gamut(problem, profile, lightfield.encoding)
    if opts.regular_px is not None and opts.regular_px > problem.sampling.columns:
        raise ParameterError(
            f"`regular_px`: {opts.regular_px} px is wider than the print's {problem.sampling.columns} columns"
        )
    # every mistake in the options is found before the long work (lens designs, compiling): one line, at once
    from .solver.distribution import check_tileable

    check_tileable(problem.widths, problem.sampling.columns)
    viewing = (
        viewing_for(problem.sampling, profile, opts.viewer_distance_mm, opts.viewer_path_mm, opts.viewing_zone_mm)
        if opts.optics
        else None
    )
    background = None
    if on_stage is not None and opts.optics and opts.regular_px is None:
        from .solver.warmup import BackgroundCompile

        # the kernels compile in another process while this one designs the lenses (a cold start's two
        # longest steps, at once on two cores)
        background = BackgroundCompile.start_if_useful(
            problem.grid, problem.widths, weight=opts.weight, window=opts.window, error_model=opts.error_model
        )
    transfer, black = _transfer_for(problem, profile, opts, on_stage)
    # how the input was read, for `simulate` and `export --resolve` to read it again so (a filter other than cubic)
    reading = {**lightfield.reading, **({"filter": opts.filter} if opts.filter != "cubic" else {})}
    solve = _solve_record(lightfield, problem, profile, opts, transfer, viewing)
    if opts.regular_px is not None:
        from .solver.distribution import regular_layout

        if on_stage is not None:
            on_stage(f"solving the pixels of the regular {opts.regular_px} px lenticular", None)
        layout = regular_layout(problem.grid, opts.regular_px, **solve)
        return _recorded(layout, black, reading, gamut), display_grid
    if on_stage is not None:
        progress = _kernels_ready(problem, opts, transfer, background, while_compiling, on_stage)
    layout = distribute(
        problem.grid, problem.widths, weight=opts.weight, window=opts.window, progress=progress, **solve
    )
    if opts.check_scene is not None:
        layout = _checked_scanlines(layout, problem, profile, opts.check_scene, solve, on_stage, display_grid)
    return _recorded(layout, black, reading, gamut), display_grid


def _in_gamut(problem: Problem, profile: PrintProfile, encoding: str) -> tuple[Problem, dict]:
    """``problem`` with its targets mapped into ``profile``'s colour printer gamut
    (:func:`lenticad.fabricate.colour_plane.gamut_mapped`), and what :attr:`Layout.colour_gamut` records."""
    from dataclasses import replace

    from .color import from_linear, to_linear
    from .fabricate.colour_plane import gamut_mapped

    if profile.colour is None or problem.grid.shape[-1] != 3:
        raise ParameterError(
            f"`colour_gamut`: needs a colour light field and a colour printer profile (a [colour] section, e.g. "
            f"polyjet_colour); profile {profile.name!r} "
            + ("has none" if profile.colour is None else f"with a {problem.grid.shape[-1]}-channel light field")
        )
    mapped, moved = gamut_mapped(to_linear(problem.grid, encoding), profile)
    record = {"profile": profile.name, "samples_out_of_gamut": int(moved.sum()), "samples": int(moved.size)}
    return replace(problem, grid=from_linear(mapped, encoding)), record


def _transfer_for(problem: Problem, profile: PrintProfile, opts: SolveOptions, on_stage) -> tuple[Any, float | None]:
    """(transfer tables, neighbour black in mm) of an optics solve: the lenses of every width it and its regular
    rivals use, with the light a deeper neighbour absorbs at width steps (``opts.crossing``); (None, None) for the
    pinhole model."""
    if not opts.optics:
        return None, None
    from .solver import regular_widths
    from .solver.landing import profile_transfer

    # the regular baselines are built with the same kind of lenses: like for like
    every = set(problem.widths) | set(regular_widths(problem.widths, problem.sampling.columns))
    needed = every if opts.regular_px is None else {opts.regular_px} - {1}
    transfer = profile_transfer(
        profile,
        needed,
        problem.sampling.angular_samples,
        model=opts.model,
        image_surface=opts.image_surface,
        printed=opts.printed_surface,
        progress=None if on_stage is None else on_stage("designing lenses (cached after the first run)", None),
    )
    if not opts.crossing or profile.colour is not None:  # a colour printer's image plane is opaque: no black to cross
        return transfer, None
    from .simulation.crossing import typical_black_mm, with_crossing

    if on_stage is not None:
        on_stage("tracing each lens beside a deeper one: the light a width step loses", None)
    black = typical_black_mm(profile)
    U = problem.sampling.angular_samples
    transfer = with_crossing(transfer, profile, U, black, opts.model, opts.image_surface, neighbour_widths=every)
    return transfer, black


def _solve_record(
    lightfield: LightField, problem: Problem, profile: PrintProfile, opts: SolveOptions, transfer, viewing
) -> dict[str, Any]:
    """What the regular and the adaptive solve alike are told and record (keywords of ``distribute``)."""
    source = (  # resolved, so `lenticad simulate` finds the input from any folder
        str(Path(lightfield.source).resolve())
        if lightfield.source and Path(lightfield.source).exists()
        else lightfield.source
    )
    solve: dict[str, Any] = dict(
        error_model=opts.error_model, transfer=transfer, viewing=viewing, sampling=problem.sampling
    )
    solve.update(profile=profile.to_dict(), values=lightfield.encoding, source=source)
    solve.update(lens_model=opts.model, image_surface=opts.image_surface)
    return solve


def _kernels_ready(problem: Problem, opts: SolveOptions, transfer, background, while_compiling, on_stage):
    """Compile (or load) the solve's kernels, saying so through ``on_stage``; returns the solve's progress."""
    from .solver.warmup import kernels_cached, warm_up

    if background is not None:
        if while_compiling is not None:
            while_compiling()
        on_stage("compiling kernels, once (then cached), in a second process", None)
        background.wait()
    on_stage("loading kernels" if kernels_cached() else "compiling kernels, once (then cached)", None)
    warm_up(
        problem.grid,
        problem.widths,
        weight=opts.weight,
        window=opts.window,
        error_model=opts.error_model,
        transfer=transfer,
    )
    return on_stage("solving scanlines", problem.sampling.rows)


def _checked_scanlines(
    layout: Layout, problem: Problem, profile: PrintProfile, scene, solve: dict, on_stage, reference: np.ndarray
):
    """``layout`` with every scanline checked under ``scene`` against the regular rivals' same scanline (whose
    targets are ``problem``'s), judged against the ``reference`` grid (the input as resampled)."""
    from .simulation.scanline_check import check_scanlines
    from .solver.distribution import regular_layout

    steps = len(layout.regular_error) + 2
    tick = None if on_stage is None else on_stage("checking every scanline under the scene (regular rivals)", steps)
    layout, _ = check_scanlines(
        layout, reference, profile, scene, lambda w: regular_layout(problem.grid, w, **solve), tick
    )
    return layout


def _recorded(layout: Layout, black_mm: float | None, reading: dict | None = None, gamut: dict | None = None) -> Layout:
    """``layout`` recording the neighbour black its solve charged at width steps (None: not charged) and how its
    input was read (``--reverse``, ``--grid``: :attr:`LightField.reading`), so ``simulate`` reads it the same way."""
    from dataclasses import replace

    if black_mm is not None:
        layout = replace(layout, crossing_black_mm=float(black_mm))
    if gamut is not None:
        layout = replace(layout, colour_gamut=gamut)
    return replace(layout, source_reading=dict(reading)) if reading else layout


def other_model_errors(
    layout: Layout,
    grid: np.ndarray,
    profile: PrintProfile,
    *,
    model: str = "aspheric",
    image_surface: str = "planar",
    printed_surface: bool = True,
) -> dict[str, tuple[float, dict]]:
    """The layout and its regular baselines scored under the error model it was *not* solved with:
    ``{name: (adaptive error, {width: regular error})}`` for :func:`lenticad.simulation.psnr_table`."""
    from .solver.distribution import layout_model_error

    other = "pinhole" if layout.error_model == "optics" else "optics"
    transfer = viewing = None
    if other == "optics":
        from .solver.landing import profile_transfer

        widths = set(int(w) for w in np.unique(layout.widths)) | set(layout.regular_error)
        transfer = profile_transfer(
            profile,
            widths,
            layout.sampling.angular_samples,
            model=model,
            image_surface=image_surface,
            printed=printed_surface,
        )
        viewing = layout_viewing(layout, profile)
    return {other: layout_model_error(grid, layout, error_model=other, transfer=transfer, viewing=viewing)}


def resolve(
    layout: Layout,
    lightfield: LightField,
    profile: PrintProfile,
    *,
    model: str,
    image_surface: str,
    filter: str | None = None,
    on_stage: Callable[[str, int | None], Callable[[int, int], None]] | None = None,
) -> tuple[Layout, np.ndarray]:
    """``layout`` solved again for other lenses (``model`` on an ``image_surface``), as ``export --resolve``
    does: the same light field, print size, candidate widths, weight, window, error model, viewer and crossing
    charge as the layout records, with the new lenses traced by the optics model. The lens distribution is
    solved again with the pixels (the best one for the new lenses), so the layout's pixels are right for the
    lenses the export builds. ``lightfield`` is the layout's input, read as its ``source_reading`` says;
    ``filter`` the resampling filter (default: the one the layout records, cubic if none).

    Returns the new layout and its grid (U, rows, columns, C), as :func:`optimize`.
    """
    s = layout.sampling
    if lightfield.channels != s.channels:
        raise ParameterError(
            f"`resolve`: the light field {lightfield.source} has {lightfield.channels} channel(s), the layout "
            f"{s.channels}: not the input it was solved from"
        )
    viewer: dict = {}
    if layout.error_model == "optics":  # optimize's names for the recorded viewer's keywords
        names = {"distance_mm": "viewer_distance_mm", "path_mm": "viewer_path_mm", "zone_mm": "viewing_zone_mm"}
        viewer = {names[k]: v for k, v in recorded_viewer(layout.viewing).items()}
    new, grid = optimize(
        lightfield,
        profile,
        widths=layout.candidate_widths,
        weight=layout.weight,
        window=layout.window,
        width_mm=s.columns * profile.pixel_pitch_mm,
        height_mm=s.rows * profile.scanline_height_mm,
        filter=layout.source_reading.get("filter", "cubic") if filter is None else filter,
        progress=False,
        error_model=layout.error_model,
        model=model,
        image_surface=image_surface,
        on_stage=on_stage,
        regular_px=layout.regular_px,
        crossing=layout.crossing_black_mm is not None,
        **viewer,
    )
    got = new.sampling
    if (got.columns, got.rows, got.angular_samples) != (s.columns, s.rows, s.angular_samples):
        raise ParameterError(
            f"`resolve`: the light field {lightfield.source} gives a {got.columns} x {got.rows} print of "
            f"{got.angular_samples} views per lens, the layout is {s.columns} x {s.rows} of {s.angular_samples}: "
            "not the input (or profile) it was solved with"
        )
    return new, grid
