"""``lenticad optimize``: the layout from a light field."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from ..exceptions import ParameterError
from ..output import check_output_folder, staged_output
from .options import (
    LIGHTFIELD_HELP,
    BackgroundOpt,
    CheckScanlinesOpt,
    ColourGamutOpt,
    CrossingOpt,
    DaskOpt,
    ErrorModelOpt,
    FilterOpt,
    GridOpt,
    GridRowOpt,
    HeightMmOpt,
    ImageSurfaceOpt,
    JsonOpt,
    LinearOpt,
    ModelOpt,
    OldWidthsOpt,
    OutOpt,
    ProfileOpt,
    RegularPxOpt,
    ReverseOpt,
    ScaleOpt,
    SolveSceneOpt,
    ViewerDistanceOpt,
    ViewerPathOpt,
    ViewingZoneOpt,
    WeightOpt,
    WidthMmOpt,
    WidthsOpt,
    WindowOpt,
    _check_error_model,
    _executor,
    _renamed,
    check_scene_of,
    crossing_of_scene,
    parse_path,
    parse_widths,
    parse_zone,
    viewer_of_scene,
)
from .ui import (
    ErrorModelChoice,
    FilterChoice,
    ImageSurfaceChoice,
    ModelChoice,
    _emit_json,
    _json_mode,
    _stages,
    _v,
    console,
    for_user,
)

#: The flags of ``optimize``/``run`` that become :class:`~lenticad.solver.options.SolveOptions` fields, as named there
_SOLVE_FLAGS = (
    "weight",
    "window",
    "width_mm",
    "height_mm",
    "viewer_distance_mm",
    "regular_px",
    "crossing",
    "check_scene",
    "colour_gamut",
)

#: The flags that say how the light field is read (:func:`lenticad.load_lightfield`'s keywords)
_READING_FLAGS = ("grid", "grid_row", "linear", "reverse", "scale", "background")


def solve_options_of(flags: dict):
    """The :class:`~lenticad.solver.options.SolveOptions` of a command's flag values (``flags``, by parameter name;
    a command passes ``locals()``): widths, viewer path and zone parsed, choices as their plain values."""
    from ..solver.options import SolveOptions

    return SolveOptions(
        widths=parse_widths(flags["widths"]),
        filter=_v(flags["filter"]),
        error_model=_v(flags["error_model"]),
        model=_v(flags["model"]),
        image_surface=_v(flags["image_surface"]),
        viewer_path_mm=parse_path(flags["viewer_path_mm"]),
        viewing_zone_mm=parse_zone(flags["viewing_zone_mm"]),
        **{name: flags[name] for name in _SOLVE_FLAGS},
    )


def _optimize(lightfield, profile, options, reading: dict, while_compiling=None):
    """Solve ``lightfield`` (read with ``reading``, :data:`_READING_FLAGS`) for ``options`` with the stages shown;
    returns (layout, display grid)."""
    from .. import load_lightfield, load_profile, optimize

    prof = load_profile(profile)
    lf = load_lightfield(lightfield, **reading)
    t0 = time.perf_counter()
    with _stages() as stage:
        layout, display_grid = optimize(
            lf,
            prof,
            options,
            on_stage=stage,
            while_compiling=None
            if while_compiling is None
            else lambda: (
                stage("compiling the export's and the scoring's kernels, once (then cached)"),
                while_compiling(),
            ),
        )
    s = layout.sampling
    v = layout.viewing or {}
    where = f"{v['zone_mm'][0]:g}..{v['zone_mm'][1]:g} mm" if v.get("zone_mm") else f"{v.get('distance_mm', 0):g} mm"
    seen = (
        ", every direction alike"
        if v.get("every_direction")
        else (f", viewer {where} away, {v['path_mm'][0]:g}..{v['path_mm'][1]:g} mm" if v else "")
    )
    what = (
        f"the regular {layout.regular_px} px lenticular's pixels"
        if layout.regular_px
        else f"{len(layout.candidate_widths)} candidate widths"
    )
    console.print(
        f"solved {s.rows} scanlines x {s.columns} columns, U={s.angular_samples}, "
        f"{what} ({options.error_model} error model{seen}) in "
        f"{time.perf_counter() - t0:.2f} s"
    )
    if layout.scanline_check:
        console.print(scanline_check_line(layout.scanline_check), markup=False, highlight=False)
    return layout, display_grid


def scanline_check_line(record: dict) -> str:
    """One line on what ``--check-scanlines`` found (:mod:`lenticad.simulation.scanline_check`'s record)."""
    psnr = record["candidates_psnr_db"]
    regular = {k: v for k, v in psnr.items() if k != "adaptive"}
    best = max(regular, key=regular.get) if regular else None
    from ..simulation.scanline_check import sources_text

    taken = sources_text(record)
    rival = f", best regular ({best} px) {regular[best]:.2f} dB" if best else ""
    return (
        f"checked every scanline under {Path(record['scene']).name} ({', '.join(record['effects'])}): {taken}; "
        f"mean view PSNR {record['checked_psnr_db']:.2f} dB (adaptive solve {psnr['adaptive']:.2f} dB{rival})"
    )


def optimize_cmd(
    lightfield: Path = typer.Argument(..., help=LIGHTFIELD_HELP),
    out: Path = OutOpt,
    profile: str = ProfileOpt,
    widths: str | None = WidthsOpt,
    widths_old: str | None = OldWidthsOpt,
    weight: float | None = WeightOpt,
    window: int = WindowOpt,
    width_mm: float | None = WidthMmOpt,
    height_mm: float | None = HeightMmOpt,
    grid: str | None = GridOpt,
    grid_row: int | None = GridRowOpt,
    reverse: bool = ReverseOpt,
    linear: bool = LinearOpt,
    filter: FilterChoice = FilterOpt,
    scale: float | None = ScaleOpt,
    background: str | None = BackgroundOpt,
    block_rows: int | None = typer.Option(
        None,
        "--block-rows",
        help="Stream: read, resample and solve this many scanlines at a time (bounded memory, resumable).",
    ),
    work: Path | None = typer.Option(
        None, "--work", help="With --block-rows: folder for the solved blocks (default: OUT.blocks); rerun to resume."
    ),
    memory_gb: float | None = typer.Option(
        None,
        "--memory-gb",
        help="Stream within this memory per block process: the block size is chosen to fit (instead of --block-rows).",
    ),
    dask: str | None = DaskOpt,
    error_model: ErrorModelChoice = ErrorModelOpt,
    viewer_distance_mm: float | None = ViewerDistanceOpt,
    viewer_path_mm: str | None = ViewerPathOpt,
    scene: Path | None = SolveSceneOpt,
    viewing_zone_mm: str | None = ViewingZoneOpt,
    crossing: bool | None = CrossingOpt,
    colour_gamut: bool = ColourGamutOpt,
    check_scanlines: bool | None = CheckScanlinesOpt,
    regular_px: int | None = RegularPxOpt,
    model: ModelChoice = ModelOpt,
    image_surface: ImageSurfaceChoice = ImageSurfaceOpt,
    as_json: bool = JsonOpt,
) -> None:
    """Solve the optimal lens layout; write DIR/layout.json and DIR/layout.npz."""
    _json_mode(as_json)
    check_output_folder(out, lightfield, command="optimize")
    t0 = time.perf_counter()
    widths = _renamed(widths, widths_old, "--widths-px", "--widths")
    _check_error_model(error_model)
    viewer_distance_mm, viewer_path_mm = viewer_of_scene(
        scene, viewer_distance_mm, viewer_path_mm, error_model, viewing_zone_mm
    )
    crossing = crossing_of_scene(scene, crossing, profile)
    check_scene = check_scene_of(
        scene, check_scanlines, regular_px, streaming=block_rows is not None or memory_gb is not None
    )
    from ..layout import save_layout

    if dask is not None and block_rows is None and memory_gb is None:
        raise ParameterError("--dask: give --block-rows or --memory-gb too (the blocks are the tasks the cluster runs)")
    if block_rows is not None or memory_gb is not None:
        from ..profiles import load_profile
        from ..streaming import StreamRun, ViewReading, check_streamable, optimize_streaming

        options = solve_options_of(locals())
        check_streamable(options)  # before anything is started: the library's own refusal
        if grid is not None:
            raise ParameterError("--block-rows: streaming reads a folder of views or a .npy file, not a --grid image")
        work_dir = work or out.with_name(out.name + ".blocks")
        import warnings

        with _executor(dask) as map_blocks, warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            layout = optimize_streaming(
                lightfield,
                load_profile(profile),
                work_dir,
                options,
                StreamRun(block_rows=block_rows, memory_gb=memory_gb, map_blocks=map_blocks),
                ViewReading(linear=linear, reverse=reverse, scale=scale, background=background),
            )
        for w in caught:
            console.print(f"lenticad: warning: {for_user(w.message)}", markup=False, highlight=False)
        from ..executors import TreePeak
        from ..streaming import _update_peak_memory

        with TreePeak() as saving, staged_output(out, "optimize", [lightfield]) as tmp:
            save_layout(layout, tmp)
        mem = json.loads((work_dir / "peak_memory.json").read_text())
        mem["process_tree_peak_rss_mb"] = max(mem.get("process_tree_peak_rss_mb", 0.0), saving.mb)
        _update_peak_memory(work_dir, process_tree_peak_rss_mb=mem["process_tree_peak_rss_mb"])
        est = mem.get("estimated_block_process_gb")
        console.print(
            f"blocks of {mem['block_rows']} scanlines: largest block process peaked at "
            f"{mem['largest_block_process_peak_rss_mb'] / 1e3:.2f} GB"
            + (f" (estimated {est:.2f} GB)" if est else "")
            + f"; the whole process tree at {mem['process_tree_peak_rss_mb'] / 1e3:.2f} GB (solve, assembly and save)"
        )
        console.print(f"wrote {out / 'layout.json'} (blocks in {work_dir})")
        if as_json:
            _emit_optimize_json(out, layout, t0)
        return
    flags = locals()
    layout, _ = _optimize(lightfield, profile, solve_options_of(flags), {k: flags[k] for k in _READING_FLAGS})
    with staged_output(out, "optimize", [lightfield]) as tmp:
        save_layout(layout, tmp)
    console.print(f"wrote {out / 'layout.json'}")
    if as_json:
        _emit_optimize_json(out, layout, t0)


def _emit_optimize_json(out: Path, layout, t0: float) -> None:
    """``optimize --json``'s summary: the layout written into ``out``, timed from ``t0``."""
    from ..summary import summary, written_files

    _emit_json(
        summary(
            "optimize",
            out,
            layout=layout,
            times_s={"optimize": time.perf_counter() - t0},
            files=written_files(out, ["layout.json", "layout.npz", "run.json"]),
        )
    )
