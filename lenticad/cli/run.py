"""``lenticad run``: optimize, simulate and export in one go."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from ..exceptions import ParameterError
from ..output import check_name, check_output_folder, staged_output
from .export import _export, export_options_of
from .optimize import _READING_FLAGS, _optimize, solve_options_of
from .options import (
    LIGHTFIELD_HELP,
    AssemblyOpt,
    BackgroundOpt,
    BacklightOpt,
    BlackLiftOpt,
    CheckScanlinesOpt,
    ColourGamutOpt,
    CrossingOpt,
    ErrorModelOpt,
    FilterOpt,
    GrayOpt,
    GridOpt,
    GridRowOpt,
    HeightMmOpt,
    ImageSurfaceOpt,
    JobsOpt,
    JsonOpt,
    LinearOpt,
    MaxBlackOpt,
    ModelOpt,
    NameOpt,
    OldWidthsOpt,
    OutOpt,
    ProfileOpt,
    RegularPxOpt,
    ReverseOpt,
    ScaleOpt,
    SolveSceneOpt,
    StepCompressOpt,
    StepOpt,
    StepWriterOpt,
    ToleranceOpt,
    ViewerDistanceOpt,
    ViewerPathOpt,
    ViewingZoneOpt,
    WeightOpt,
    WidthMmOpt,
    WidthsOpt,
    WindowOpt,
    _check_error_model,
    _renamed,
    check_scene_of,
    crossing_of_scene,
    viewer_of_scene,
)
from .ui import (
    BacklightChoice,
    ErrorModelChoice,
    FilterChoice,
    GrayChoice,
    ImageSurfaceChoice,
    ModelChoice,
    StepWriterChoice,
    _emit_json,
    _json_mode,
    _print_psnr,
    _stages,
    _v,
    console,
)


def run_cmd(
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
    export: bool = typer.Option(
        True, "--export/--no-export", help="Also write the print files (STEP, 3MF, STL, scad)."
    ),
    error_model: ErrorModelChoice = ErrorModelOpt,
    viewer_distance_mm: float | None = ViewerDistanceOpt,
    viewer_path_mm: str | None = ViewerPathOpt,
    scene: Path | None = SolveSceneOpt,
    viewing_zone_mm: str | None = ViewingZoneOpt,
    crossing: bool | None = CrossingOpt,
    colour_gamut: bool = ColourGamutOpt,
    check_scanlines: bool | None = CheckScanlinesOpt,
    regular_px: int | None = RegularPxOpt,
    name: str = NameOpt,
    tolerance_mm: float = ToleranceOpt,
    assembly: bool = AssemblyOpt,
    jobs: int | None = JobsOpt,
    model: ModelChoice = ModelOpt,
    image_surface: ImageSurfaceChoice = ImageSurfaceOpt,
    gray: GrayChoice = GrayOpt,
    max_black_mm: float | None = MaxBlackOpt,
    black_lift: float = BlackLiftOpt,
    step: bool = StepOpt,
    step_compress: bool = StepCompressOpt,
    step_writer: StepWriterChoice = StepWriterOpt,
    backlight: BacklightChoice = BacklightOpt,
    as_json: bool = JsonOpt,
) -> None:
    """Optimize, simulate and export: layout, views, EPIs, PSNR table, summary.png and print files in one go."""
    from ..cad.options import ExportOptions, ExportRun
    from ..layout import save_layout
    from ..pipeline import other_model_errors
    from ..profiles import load_profile as _load_profile
    from ..simulation import simulate_pinhole
    from ..summary import export_numbers, summary, write_summary_png, written_files

    _json_mode(as_json)
    check_output_folder(out, lightfield, command="run")
    widths = _renamed(widths, widths_old, "--widths-px", "--widths")
    _check_error_model(error_model)
    viewer_distance_mm, viewer_path_mm = viewer_of_scene(
        scene, viewer_distance_mm, viewer_path_mm, error_model, viewing_zone_mm
    )
    crossing = crossing_of_scene(scene, crossing, profile)
    check_scene = check_scene_of(scene, check_scanlines, regular_px)
    check_name(name)
    # checked before the solve: a bad export option is refused at once
    export_options: ExportOptions | None = export_options_of(locals()) if export else None
    if jobs is not None and jobs < 1:
        raise ParameterError(f"--jobs: expected >= 1, got {jobs}")
    prof = _load_profile(profile)
    times: dict[str, float] = {}
    t0 = time.perf_counter()

    def warm_rest():  # while a second process compiles the solve's kernels: the rest of the run's, here
        from ..cad.warmup import meshing_kernels_cached, warm_up_meshing
        from ..solver.warmup import warm_up_scoring

        if export and not meshing_kernels_cached():
            warm_up_meshing(prof, gray=_v(gray))
        if _v(error_model) == "optics":  # the layout is also scored under the pinhole model
            warm_up_scoring(prof)

    flags = locals()
    layout, display_grid = _optimize(
        lightfield,
        profile,
        solve_options_of(flags),
        {k: flags[k] for k in _READING_FLAGS},
        while_compiling=warm_rest,
    )
    times["optimize"] = time.perf_counter() - t0
    manifest = None
    with staged_output(out, "run", [lightfield]) as tmp:
        t = time.perf_counter()
        with _stages() as stage:
            stage("scoring under the other error model, simulating the views")
            other = other_model_errors(layout, display_grid, prof, model=_v(model), image_surface=_v(image_surface))
            save_layout(layout, tmp)
            table = simulate_pinhole(layout, tmp, grid=display_grid, other=other)
        times["simulate"] = time.perf_counter() - t
        if export_options is not None:
            t = time.perf_counter()
            manifest = _export(layout, prof, tmp / "print", export_options, ExportRun(jobs=jobs))
            times["export"] = time.perf_counter() - t
        exported = None if manifest is None else export_numbers(manifest, prof.layer_mm, prof.layer_time_s)
        write_summary_png(
            tmp / "summary.png",
            tmp,
            layout,
            table,
            exported,
            f"lenticad run: {Path(lightfield).name}, profile {prof.name}",
        )
        written = written_files(tmp)  # the staging folder holds exactly what this run writes
    times["total"] = time.perf_counter() - t0
    if (out / "run.json").is_file():  # the run record, written as the files were published
        written["run.json"] = (out / "run.json").stat().st_size
    _print_psnr(table)
    console.print(f"wrote layout, simulation, summary.png{' and print files' if export else ''} into {out}")
    if as_json:
        _emit_json(
            summary(
                "run", out, layout=layout, psnr=table, manifest=manifest, profile=prof, times_s=times, files=written
            )
        )
