"""The ``lenticad`` command.

A user's mistake (bad file, bad option) prints one line, ``lenticad: error: ...``, exits with
code 2 and leaves no partial output: every command writes into a temporary folder beside the
output folder and moves the files into place only when it has succeeded.
"""

from __future__ import annotations

import contextlib
import enum
import json
import sys
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from . import run_record  # with the CLI itself: a Ctrl-C in main() must not land in an unguarded import
from .exceptions import LenticadError, ParameterError, with_flags
from .interrupts import raise_if_interrupted, recording_interrupts
from .kinds import BacklightFit, ErrorModel, GrayMethod, ImageSurfaceKind, LensModel, ResamplingFilter, StepWriter

app = typer.Typer(
    name="lenticad",
    help="Content-adaptive lenticular prints: optimal lens layouts from a light field.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
    epilog="Exit codes: 0 done; 2 a user error (bad file or option; nothing written); 130 interrupted "
    "(Ctrl-C); 1 an internal error (please report it with the log file it names).",
)


def _version(value: bool) -> None:
    if value:
        from . import __version__

        typer.echo(f"lenticad {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
    quiet: bool = typer.Option(
        False, "-q", "--quiet", help="No progress or messages on stderr; errors and result tables only."
    ),
    verbose: bool = typer.Option(
        False, "-v", "--verbose", help="Progress bars and messages even when stderr is not a terminal."
    ),
    wait: bool = typer.Option(
        False, "--wait", help="When another lenticad command holds the output folder, wait for it instead of refusing."
    ),
) -> None:
    """Content-adaptive lenticular prints: optimal lens layouts from a light field."""
    global console

    run_record.WAIT = wait
    if quiet and verbose:
        raise ParameterError("-q/--quiet and -v/--verbose: give one of them")
    if quiet:
        console = Console(stderr=True, quiet=True)
    elif verbose:
        console = Console(stderr=True, force_terminal=True, soft_wrap=True)


def _make_console(stderr: bool) -> Console:
    """A terminal gets Rich's layout; a pipe or file gets long lines, never wrapped mid-number."""
    stream = sys.stderr if stderr else sys.stdout
    tty = bool(getattr(stream, "isatty", lambda: False)())
    return Console(stderr=stderr, soft_wrap=not tty, width=None if tty else 200)


console = _make_console(stderr=True)
stdout = _make_console(stderr=False)

from .output import check_name, check_output_folder, staged_output  # noqa: E402  (the one owner of output files)

#: Library parameters whose flag belongs to a command parameter of another name.
FLAG_ALIASES = {"rotation.viewer_distance_mm": "rotate_to_mm", "rotation.step_deg": "rotation_step_deg"}


def parameter_flags(command: str | None = None) -> dict[str, tuple[str, str | None]]:
    """The flags of ``command``'s options by the parameter they set (every command's where None), for
    :func:`~lenticad.exceptions.with_flags`: name -> (flag, the flag that turns an on/off option off, "" where
    leaving it out does, None for a valued option). A library message's `width_mm` is shown as --width-mm."""
    group = typer.main.get_command(app) if isinstance(app, typer.Typer) else None
    known = getattr(group, "commands", {})
    commands = [known[command]] if command in known else list(known.values())
    flags: dict[str, tuple[str, str | None]] = {}
    for cmd in commands:
        for p in cmd.params:
            if p.param_type_name != "option" or p.name in flags:
                continue
            longs = [o for o in p.opts if o.startswith("--")] or list(p.opts)
            off = (p.secondary_opts[0] if p.secondary_opts else "") if p.is_flag else None
            flags[p.name] = (longs[0], off)
    flags.update({alias: flags[name] for alias, name in FLAG_ALIASES.items() if name in flags})
    return flags


#: The command now running (``main`` sets it): library messages are shown with its flags.
COMMAND: str | None = None


def for_user(message) -> str:
    """A library message as the CLI shows it: parameters named by the running command's flags."""
    return with_flags(str(message), parameter_flags(COMMAND))


def _v(x):
    """An option's plain value (choices arrive as enum members)."""
    return x.value if isinstance(x, enum.Enum) else x


# the choices are the library's own enums (lenticad.kinds): one set of names for both
FilterChoice = ResamplingFilter
ModelChoice = LensModel
ImageSurfaceChoice = ImageSurfaceKind
GrayChoice = GrayMethod
StepWriterChoice = StepWriter
BacklightChoice = BacklightFit
ErrorModelChoice = ErrorModel


LIGHTFIELD_HELP = "A folder of views, a grid image (with --grid), or a .npy/.npz array."


def parse_widths(text: str | None) -> list[int] | None:
    """``"1,2,5,10"`` -> [1, 2, 5, 10]."""
    if text is None:
        return None
    try:
        values = [int(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        raise ParameterError(
            f"--widths-px: expected comma-separated whole pixel widths such as 1,2,5,10, got {text!r}"
        ) from None
    if not values or min(values) < 1:
        raise ParameterError(f"--widths-px: expected whole pixel widths >= 1, got {text!r}")
    return values


def _print_psnr(table: dict) -> None:
    solved = table.get("error_model", "pinhole")
    models = [m for m in ("optics", "pinhole") if m in table] or [solved]
    t = Table(title=f"PSNR against the input light field (layout optimised for the {solved} model)")
    t.add_column("lenticular")
    for m in models:
        t.add_column(f"{m} model (dB)", justify="right")
    sections = [table.get(m, table) for m in models]
    t.add_row(table.get("layout", "adaptive"), *(f"{sec['adaptive_db']:.2f}" for sec in sections))
    for w in table["regular_db"]:
        t.add_row(f"regular, {w} px", *(f"{sec['regular_db'][w]:.2f}" for sec in sections))
    stdout.print(t)


def parse_path(text: str | None) -> tuple[float, float] | None:
    """``"-120,120"`` -> (-120.0, 120.0)."""
    if text is None:
        return None
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise ParameterError(f"--viewer-path-mm: expected FROM,TO in mm such as -120,120, got {text!r}") from None
    return a, b


@contextlib.contextmanager
def _stages():
    """A Rich progress display on stderr for a command's stages: ``stage(name, total)`` starts one (a
    spinner, or a bar when ``total`` is known) and returns its ``progress(done, total)`` callback. Where
    stderr is no terminal (and not ``-q``), a line per stage and at least one every 8 s instead
    (:class:`~lenticad.heartbeat.Heartbeat`), with the kernels compiled so far while they compile."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    with (
        Progress(
            SpinnerColumn(),
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=console,
            transient=True,
            disable=_piped(),  # the heartbeat's plain lines instead
        ) as bar,
        _heartbeat() as beat,
        contextlib.ExitStack() as compiling,
    ):
        current: list = []

        def stage(name: str, total: int | None = None):
            for t in current:
                bar.update(t, visible=False)
            task = bar.add_task(name, total=total)
            current.append(task)
            if beat is not None:
                beat.detail = None
                if name.startswith("compiling"):
                    from .heartbeat import watch_compiles

                    beat.detail = compiling.enter_context(watch_compiles()).text
                tick = beat.stage(name, total)

                def progress(done, total=total):
                    bar.update(task, completed=done, total=total)
                    tick(done, total)

                return progress
            return lambda done, total=total: bar.update(task, completed=done, total=total)

        yield stage


def _piped() -> bool:
    """Progress goes to stderr as plain lines (:func:`_heartbeat`): stderr is no terminal, and not ``-q``."""
    return not (console.is_terminal or console.quiet)


@contextlib.contextmanager
def _heartbeat():
    """A :class:`~lenticad.heartbeat.Heartbeat` on stderr where it is no terminal and not quiet, else None."""
    if not _piped():
        yield None
        return
    from .heartbeat import Heartbeat

    def write(line: str) -> None:  # past Rich: a live display on a non-terminal would add blank lines
        console.file.write(line + "\n")
        console.file.flush()

    with Heartbeat(write) as beat:
        yield beat


def _optimize(
    lightfield,
    profile,
    widths,
    weight,
    window,
    width_mm,
    height_mm,
    grid,
    grid_row,
    reverse,
    linear,
    filter,
    error_model="optics",
    viewer_distance_mm=None,
    viewer_path_mm=None,
    while_compiling=None,
    regular_px=None,
    model="aspheric",
    image_surface="planar",
    crossing=True,
    viewing_zone_mm=None,
    scale=None,
    background=None,
    check_scene=None,
):
    filter, error_model = _v(filter), _v(error_model)
    from . import load_lightfield, load_profile, optimize

    if window < 0:
        raise ParameterError(f"--window: expected a whole number >= 0, got {window}")
    prof = load_profile(profile)
    lf = load_lightfield(
        lightfield, grid=grid, grid_row=grid_row, linear=linear, reverse=reverse, scale=scale, background=background
    )
    t0 = time.perf_counter()
    with _stages() as stage:
        layout, display_grid = optimize(
            lf,
            prof,
            widths=parse_widths(widths),
            weight=weight,
            window=window,
            width_mm=width_mm,
            height_mm=height_mm,
            filter=filter,
            error_model=error_model,
            viewer_distance_mm=viewer_distance_mm,
            viewer_path_mm=parse_path(viewer_path_mm),
            on_stage=stage,
            regular_px=regular_px,
            model=_v(model),
            image_surface=_v(image_surface),
            crossing=crossing,
            viewing_zone_mm=parse_zone(viewing_zone_mm),
            check_scene=check_scene,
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
        f"{what} ({error_model} error model{seen}) in "
        f"{time.perf_counter() - t0:.2f} s"
    )
    if layout.scanline_check:
        console.print(scanline_check_line(layout.scanline_check), markup=False, highlight=False)
    return layout, display_grid


def scanline_check_line(record: dict) -> str:
    """One line on what ``--check-scanlines`` found (:mod:`lenticad.simulate.scanline_check`'s record)."""
    psnr = record["candidates_psnr_db"]
    regular = {k: v for k, v in psnr.items() if k != "adaptive"}
    best = max(regular, key=regular.get) if regular else None
    from .simulate.scanline_check import sources_text

    taken = sources_text(record)
    rival = f", best regular ({best} px) {regular[best]:.2f} dB" if best else ""
    return (
        f"checked every scanline under {Path(record['scene']).name} ({', '.join(record['effects'])}): {taken}; "
        f"mean view PSNR {record['checked_psnr_db']:.2f} dB (adaptive solve {psnr['adaptive']:.2f} dB{rival})"
    )


ProfileOpt = typer.Option("objet500_connex", "--profile", help="Shipped profile name or path to a .toml profile.")
WidthsOpt = typer.Option(
    None, "--widths-px", help="Candidate widths in pixels, e.g. 1,2,5,10 (default: the profile's; 1 = no lens)."
)
OldWidthsOpt = typer.Option(None, "--widths", hidden=True, help="Deprecated spelling of --widths-px.")
JsonOpt = typer.Option(
    False,
    "--json",
    help="Print a machine-readable summary (JSON: files, sizes, PSNRs, times) on stdout instead of tables.",
)


def _renamed(new_value, old_value, new: str, old: str):
    """The value of an option given under its new name or its deprecated old one (with a warning line)."""
    if old_value is None:
        return new_value
    if new_value is not None:
        raise ParameterError(f"{new} and {old}: give one ({old} is the old spelling of {new})")
    console.print(
        f"lenticad: warning: {old} is deprecated and goes in the next release; use {new}", markup=False, highlight=False
    )
    return old_value


def _emit_json(doc: dict) -> None:
    """The --json summary, alone on stdout."""
    sys.stdout.write(json.dumps(doc, indent=1, sort_keys=False) + "\n")
    sys.stdout.flush()


def _json_mode(on: bool) -> None:
    """With --json, stdout carries only the JSON: tables are not printed."""
    global stdout
    if on:
        stdout = Console(quiet=True)


WeightOpt = typer.Option(
    None, "--weight", help="Spatial/angular weighting factor a in [0,1] (0.5 = paper); default: exact error."
)
WindowOpt = typer.Option(0, "--window", help="Multi-scanline window half-width k (sum lens errors over +-k scanlines).")
WidthMmOpt = typer.Option(None, "--width-mm", help="Print width in mm (default: one column per input column).")
HeightMmOpt = typer.Option(None, "--height-mm", help="Print height in mm (default: keep the views' aspect ratio).")
GridOpt = typer.Option(None, "--grid", help="LIGHTFIELD is one image holding ROWSxCOLS views.")
GridRowOpt = typer.Option(None, "--grid-row", help="Row of the grid to use, from the top, from 0 (default: middle).")
ReverseOpt = typer.Option(False, "--reverse", help="Reverse the view order (rigs that move right to left).")
LinearOpt = typer.Option(
    False, "--linear", help="Solve on linear light (decode sRGB images) instead of values as stored."
)
FilterOpt = typer.Option(FilterChoice.cubic, "--filter", help="Resampling filter.")
ScaleOpt = typer.Option(
    None,
    "--scale",
    help="Divide floating-point views by this (255 for floats holding 0..255, the peak of HDR views); without it "
    "floats must lie in 0..1. Integer images are scaled by their range.",
)
BackgroundOpt = typer.Option(
    None,
    "--background",
    help="Composite views with alpha over this colour, 'G' or 'R,G,B' (sRGB-encoded, 0..1), in linear light; "
    "without it alpha is dropped.",
)
OutOpt = typer.Option(..., "-o", "--out", help="Output folder.")
ViewerDistanceOpt = typer.Option(
    None,
    "--viewer-distance-mm",
    help="With --error-model optics: where the viewer will be, in front of the print centre (with --viewer-path-mm); "
    "every angular sample of a lens counts by how much of the path sees it. "
    "Default: a wall print's passers-by, anywhere 400..2000 mm away walking -300..300 mm (see --viewing-zone-mm). "
    "'inf': every direction alike.",
)
RegularPxOpt = typer.Option(
    None,
    "--regular-px",
    help="Solve a regular lenticular of this lens width (pixels solved like the adaptive ones) instead.",
)
ViewerPathOpt = typer.Option(
    None, "--viewer-path-mm", help="With --viewer-distance-mm: the viewer's path across the print, 'FROM,TO' in mm."
)
ViewingZoneOpt = typer.Option(
    None,
    "--viewing-zone-mm",
    help="With --error-model optics, instead of --viewer-distance-mm: a viewer anywhere from NEAR to FAR mm "
    "away ('NEAR-FAR', e.g. 400-2000), on --viewer-path-mm (default -300,300), every distance alike. "
    "Default (no viewer option): 400-2000 on -300,300.",
)


def parse_zone(text: str | None) -> tuple[float, float] | None:
    """``"400-2000"`` -> (400.0, 2000.0)."""
    if text is None:
        return None
    try:
        near, far = (float(v) for v in text.replace(",", "-").split("-"))
    except ValueError:
        raise ParameterError(f"--viewing-zone-mm: expected NEAR-FAR in mm such as 400-2000, got {text!r}") from None
    return near, far


CrossingOpt = typer.Option(
    None,
    "--crossing/--no-crossing",
    help="With --error-model optics: charge at every width step the light a deeper neighbour's black absorbs "
    "(the print as built, measured by the physical trace). Default: on for a gray print (black columns over a "
    'backlight); off when --scene prints an opaque image plane (appearance = "ideal": nothing below a pixel '
    "to cross).",
)
SolveSceneOpt = typer.Option(
    None,
    "--scene",
    help="Solve for this scene's viewer (its [viewer] distance_mm and path_mm), instead of --viewer-distance-mm "
    "and --viewer-path-mm.",
)


CheckScanlinesOpt = typer.Option(
    None,
    "--check-scanlines/--no-check-scanlines",
    help="With --scene: simulate the solved print under the scene (the physical trace for a print with depth steps) "
    "beside every regular lenticular, pixels solved alike, and take each scanline from whichever the scene shows "
    "best. Default: on with --scene (in memory; not with --block-rows or --regular-px).",
)


def check_scene_of(scene: Path | None, check: bool | None, regular_px: int | None, streaming: bool = False):
    """The scene every scanline is checked under (``--check-scanlines``), or None."""
    if check is False or (check is None and (scene is None or regular_px is not None or streaming)):
        return None
    if scene is None:
        raise ParameterError("--check-scanlines: give --scene SCENE.toml, the scene each scanline is judged under")
    if regular_px is not None:
        raise ParameterError("--check-scanlines: a --regular-px print has no adaptive scanlines to check")
    if streaming:
        raise ParameterError("--check-scanlines: checked in memory; leave out --block-rows/--memory-gb")
    from .simulate.scene import load_scene

    return load_scene(scene)


def viewer_of_scene(
    scene: Path | None, distance_mm: float | None, path_mm: str | None, error_model, zone: str | None = None
) -> tuple[float | None, str | None]:
    """The viewer the solve is told: the scene's (``--scene``) or the one given by the viewer options."""
    if scene is None:
        return distance_mm, path_mm
    if distance_mm is not None or path_mm is not None or zone is not None:
        raise ParameterError(
            "--scene: it gives the viewer; leave out --viewer-distance-mm, --viewer-path-mm and --viewing-zone-mm"
        )
    if _v(error_model) == "pinhole":
        raise ParameterError("--scene: its viewer weights the optics model; not used with --error-model pinhole")
    from .simulate.scene import load_scene

    sc = load_scene(scene)
    return sc.viewer_distance_mm, f"{sc.path_mm[0]!r},{sc.path_mm[1]!r}"


def crossing_of_scene(scene: Path | None, crossing: bool | None) -> bool:
    """Whether the solve charges the crossing of deeper neighbours' black: as told, else on unless ``scene``
    prints an opaque image plane (``appearance = "ideal"``), under which no ray reaches a neighbour's column."""
    if crossing is not None:
        return bool(crossing)
    if scene is None:
        return True
    from .simulate.scene import load_scene

    return load_scene(scene).appearance == "printed"


ErrorModelOpt = typer.Option(
    ErrorModelChoice.optics,
    "--error-model",
    help="What the solver minimises: 'optics' (what a viewer sees through the printed lenses, default) or "
    "'pinhole' (the paper's model: each lens bin shows the mean of its rays).",
)
DaskOpt = typer.Option(
    None,
    "--dask",
    help="Run the tasks on dask.distributed: a scheduler address, or 'local' for a 2-worker LocalCluster.",
)


NameOpt = typer.Option("print", "--name", help="File name stem of the print files.")
ToleranceOpt = typer.Option(1e-3, "--tolerance-mm", help="Chordal tolerance of the meshes (3MF, STL).")
AssemblyOpt = typer.Option(
    False,
    "--assembly/--no-assembly",
    help="Also write the assembly STEP (both materials as named parts, for FreeCAD) per strip, written by OCCT: "
    "about 2.3 x the export time and 2.8 x the STEP size (see README).",
)
JobsOpt = typer.Option(None, "--jobs", help="Parallel export processes (default: one per core).")
ModelOpt = typer.Option(ModelChoice.aspheric, "--model", help="Lens model.")
ImageSurfaceOpt = typer.Option(
    ImageSurfaceChoice.planar, "--image-surface", help="Image surface shape (curve is not exported)."
)
GrayOpt = typer.Option(
    GrayChoice.color2gray,
    "--gray",
    help="Colour to gray: Color2Gray, luminance, or value (each pixel's largest channel: for a print over the "
    "colour backlight, which supplies the hue and saturation).",
)
StepOpt = typer.Option(
    True,
    "--step/--no-step",
    help="Write the exact STEP files (about half the export's time; the 3MF/STL do not need them).",
)
StepCompressOpt = typer.Option(
    False,
    "--step-compress",
    help="Write the STEP files gzip-compressed as .stpZ (FreeCAD opens them; several times smaller, a little slower).",
)
StepWriterOpt = typer.Option(
    StepWriterChoice.lenticad,
    "--step-writer",
    help="Who writes the STEP files: lenticad's direct writer (default) or OCCT's translator (the same solids, "
    "about twice the size and several times the time; --pcurves always uses it).",
)
MaxBlackOpt = typer.Option(None, "--max-black-mm", help="Thickest black (default and limit: the profile's).")
BlackLiftOpt = typer.Option(
    0.0,
    "--black-lift",
    help="Raise this part (0 to 1) of each lens pixel's black above its image surface into the lens body, as far "
    "as it has room: shorter columns below the image surface, crossed by fewer rays on their way to the "
    "backlight. Simulate the print with the scene's [print] black_lift set the same.",
)

BacklightOpt = typer.Option(
    BacklightChoice.traced,
    "--backlight",
    help="The colour backlight's colours (backlight.png/.exr, for a print lit through a colour image): traced: "
    "fitted through the print as built for the viewers the layout was solved for (each column the colour that "
    "best reproduces the pixels the rays through it are focused on); per-lens: each lens's mean colour (the "
    "paper's). Simulate with the scene's [print] backlight = 'colour' or 'colour_per_lens' to match.",
)


def _check_error_model(error_model: str) -> None:
    if error_model not in ("optics", "pinhole"):
        raise ParameterError(f"--error-model: expected 'optics' or 'pinhole', got {error_model!r}")


@contextlib.contextmanager
def _executor(dask: str | None):
    """None: the default local executor; else a dask.distributed cluster for the duration."""
    if dask is None:
        yield None
        return
    from .executors import DaskCluster

    with DaskCluster(dask) as cluster:
        yield cluster


ExportProfileOpt = typer.Option(
    None, "--profile", help="Shipped profile name or .toml path (default: the one the layout was solved with)."
)


@app.command("optimize")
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
    crossing = crossing_of_scene(scene, crossing)
    check_scene = check_scene_of(
        scene, check_scanlines, regular_px, streaming=block_rows is not None or memory_gb is not None
    )
    from .layout import save_layout

    if dask is not None and block_rows is None and memory_gb is None:
        raise ParameterError("--dask: give --block-rows or --memory-gb too (the blocks are the tasks the cluster runs)")
    if block_rows is not None or memory_gb is not None:
        from .profiles import load_profile
        from .streaming import optimize_streaming

        if regular_px is not None:
            raise ParameterError("--regular-px: solved in memory; leave out --block-rows/--memory-gb")
        if (_v(model), _v(image_surface)) != ("aspheric", "planar"):
            raise ParameterError(
                "--model/--image-surface: streaming solves for aspheric lenses on a planar image surface; "
                "leave out --block-rows/--memory-gb for other lenses"
            )

        if grid is not None:
            raise ParameterError("--block-rows: streaming reads a folder of views or a .npy file, not a --grid image")
        if window < 0:
            raise ParameterError(f"--window: expected a whole number >= 0, got {window}")
        work_dir = work or out.with_name(out.name + ".blocks")
        import warnings

        with _executor(dask) as map_blocks, warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            layout = optimize_streaming(
                lightfield,
                load_profile(profile),
                work_dir,
                widths=parse_widths(widths),
                weight=weight,
                window=window,
                width_mm=width_mm,
                height_mm=height_mm,
                filter=filter,
                block_rows=block_rows,
                linear=linear,
                reverse=reverse,
                map_blocks=map_blocks,
                memory_gb=memory_gb,
                error_model=error_model,
                viewer_distance_mm=viewer_distance_mm,
                viewer_path_mm=parse_path(viewer_path_mm),
                crossing=crossing,
                viewing_zone_mm=parse_zone(viewing_zone_mm),
                scale=scale,
                background=background,
            )
        for w in caught:
            console.print(f"lenticad: warning: {for_user(w.message)}", markup=False, highlight=False)
        from .executors import TreePeak
        from .streaming import _update_peak_memory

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
    layout, _ = _optimize(
        lightfield,
        profile,
        widths,
        weight,
        window,
        width_mm,
        height_mm,
        grid,
        grid_row,
        reverse,
        linear,
        filter,
        error_model,
        viewer_distance_mm,
        viewer_path_mm,
        regular_px=regular_px,
        model=model,
        image_surface=image_surface,
        crossing=crossing,
        viewing_zone_mm=viewing_zone_mm,
        scale=scale,
        background=background,
        check_scene=check_scene,
    )
    with staged_output(out, "optimize", [lightfield]) as tmp:
        save_layout(layout, tmp)
    console.print(f"wrote {out / 'layout.json'}")
    if as_json:
        _emit_optimize_json(out, layout, t0)


def _emit_optimize_json(out: Path, layout, t0: float) -> None:
    """``optimize --json``'s summary: the layout written into ``out``, timed from ``t0``."""
    from .summary import summary, written_files

    _emit_json(
        summary(
            "optimize",
            out,
            layout=layout,
            times_s={"optimize": time.perf_counter() - t0},
            files=written_files(out, ["layout.json", "layout.npz", "run.json"]),
        )
    )


@app.command("simulate")
def simulate_cmd(
    layout_path: Path = typer.Argument(..., metavar="LAYOUT", help="A layout.json written by optimize."),
    out: Path = OutOpt,
    scene: Path | None = typer.Option(
        None,
        "--scene",
        help="Scene TOML: viewer path and effects (or 'auto'); adds the realistic simulation and report.",
    ),
    lightfield: Path | None = typer.Option(
        None,
        "--lightfield",
        help="The input light field, for PSNR/SSIM (default: the layout's source, if it still exists); read as the "
        "layout records its solve read it (--reverse, --grid).",
    ),
    profile: str | None = ExportProfileOpt,
) -> None:
    """Simulate the print: pinhole views, EPIs, psnr.json/png; with --scene the chosen physical effects and a report."""
    from .layout import load_layout
    from .simulate import simulate_pinhole

    check_output_folder(out, command="simulate")
    layout = load_layout(layout_path)
    grid = None
    sc = None
    if scene is not None:
        from .simulate.scene import load_scene

        sc = load_scene(scene)
    source = lightfield or _layout_source(layout, layout_path)
    if source is None and layout.source:
        console.print(
            f"lenticad: warning: the layout's input {layout.source} is not found from here or beside "
            f"{layout_path}: no input EPI and no PSNR against it; give --lightfield",
            markup=False,
            highlight=False,
        )
    if source is not None:  # the input, whenever it can be found: input-vs-output EPI and the scene's metrics
        from .lightfield import to_display_grid

        lf = _read_as_solved(layout, source)
        s = layout.sampling
        grid = to_display_grid(lf, s.angular_samples, s.rows, s.columns, layout.source_reading.get("filter", "cubic"))
    with staged_output(out, "simulate", [layout_path] + ([source] if source else [])) as tmp:
        with _stages() as stage:
            stage("simulating the pinhole views")
            table = simulate_pinhole(layout, tmp, grid=grid)
            if sc is not None:
                from .simulate.report import run_scene

                stage("simulating the scene (designs, landing tables, effects, report)")
                result = run_scene(layout, _profile_for(layout, profile), sc, tmp, grid)
    _print_psnr(table)
    if sc is not None:
        t = Table(title="Scene simulation: effects")
        for col in ("effect", "simulated", "why"):
            t.add_column(col)
        for d in result["effects"]:
            t.add_row(d["effect"], "yes" if d["on"] else "no", d["reason"])
        stdout.print(t)
    console.print(f"wrote simulation into {out}")


@app.command("run")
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
    from .layout import save_layout
    from .pipeline import other_model_errors
    from .profiles import load_profile as _load_profile
    from .simulate import simulate_pinhole
    from .summary import export_numbers, summary, write_summary_png, written_files

    _json_mode(as_json)
    check_output_folder(out, lightfield, command="run")
    widths = _renamed(widths, widths_old, "--widths-px", "--widths")
    _check_error_model(error_model)
    viewer_distance_mm, viewer_path_mm = viewer_of_scene(
        scene, viewer_distance_mm, viewer_path_mm, error_model, viewing_zone_mm
    )
    crossing = crossing_of_scene(scene, crossing)
    check_scene = check_scene_of(scene, check_scanlines, regular_px)
    check_name(name)
    if export:
        from .cad.export import check_black_lift

        check_black_lift(black_lift)
    if jobs is not None and jobs < 1:
        raise ParameterError(f"--jobs: expected >= 1, got {jobs}")
    prof = _load_profile(profile)
    times: dict[str, float] = {}
    t0 = time.perf_counter()

    def warm_rest():  # while a second process compiles the solve's kernels: the rest of the run's, here
        from .cad.warmup import meshing_kernels_cached, warm_up_meshing
        from .solver.warmup import warm_up_scoring

        if export and not meshing_kernels_cached():
            warm_up_meshing(prof, gray=_v(gray))
        if _v(error_model) == "optics":  # the layout is also scored under the pinhole model
            warm_up_scoring(prof)

    layout, display_grid = _optimize(
        lightfield,
        profile,
        widths,
        weight,
        window,
        width_mm,
        height_mm,
        grid,
        grid_row,
        reverse,
        linear,
        filter,
        error_model,
        viewer_distance_mm,
        viewer_path_mm,
        while_compiling=warm_rest,
        regular_px=regular_px,
        model=model,
        image_surface=image_surface,
        crossing=crossing,
        viewing_zone_mm=viewing_zone_mm,
        scale=scale,
        background=background,
        check_scene=check_scene,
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
        if export:
            t = time.perf_counter()
            manifest = _export(
                layout,
                prof,
                tmp / "print",
                name,
                tolerance_mm,
                False,
                assembly,
                jobs,
                model,
                image_surface,
                gray,
                max_black_mm,
                True,
                step=step,
                step_compress=step_compress,
                step_writer=_v(step_writer),
                black_lift=black_lift,
                backlight_fit=_v(backlight),
            )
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
                "run",
                out,
                layout=layout,
                psnr=table,
                manifest=manifest,
                layer_mm=prof.layer_mm,
                layer_time_s=prof.layer_time_s,
                times_s=times,
                files=written,
            )
        )


@app.command("lenses")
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

    from .profiles import check_lens_fits, load_profile
    from .solver.lens_report import comparison, plot_ray_diagram, write_comparison
    from .solver.lenses import (
        DesignSpec,
        axis_tilt_deg,
        cache_dir,
        clear_cache,
        design_lens,
        evaluate_design,
        require_manufacturable,
    )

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
    designs = []
    for w in widths:
        views = int(round(w / prof.pixel_pitch_mm))
        if views < 1 or abs(views * prof.pixel_pitch_mm - w) > 1e-9:
            raise ParameterError(f"--lens-width-mm: {w} mm is not a whole number of {prof.pixel_pitch_mm} mm pixels")
        check_lens_fits(
            w,
            prof.fov_deg,
            prof.clear_refractive_index,
            prof.tray_mm,
            {"base_mm": prof.base_mm, "black_max_thickness_mm": prof.black_max_thickness_mm},
            "--lens-width-mm: ",
        )
        spec = DesignSpec(prof.fov_deg, prof.clear_refractive_index, views, model, image_surface, rays, asphere_terms)
        design = design_lens(spec, w)
        require_manufacturable(design, prof)
        designs.append(design)
    from rich.progress import track

    with staged_output(out, "lenses") as tmp:
        summary = []
        for d in track(designs, description="writing designs", console=console, transient=True):
            name = f"lens_{d.width_mm:g}mm"
            record = d.to_dict()
            if viewer_distance_mm is not None:
                edge_x = prof.tray_mm[0] / 2 - d.width_mm / 2
                tilt = float(axis_tilt_deg(edge_x, viewer_distance_mm))
                rotated = d.rotated(tilt)
                from .solver.lenses import view_angles_deg

                seen = view_angles_deg(d.spec.fov_deg, d.spec.views) + tilt
                from .solver.lenses import evaluate_design_split

                record["edge_lens"] = {
                    "x_mm": edge_x,
                    "viewer_distance_mm": viewer_distance_mm,
                    "tilt_deg": tilt,
                    "rotated_design": rotated.to_dict(),  # coefficients in mm, decentre, image surface
                    "per_view_rms_px_rotated": evaluate_design(rotated, seen).tolist(),
                    # the upright lens seen from the viewer: how much light misses its column, and how
                    # sharp the rest is (a miss is not a focus error, so the two are reported apart)
                    "unrotated": evaluate_design_split(d, seen),
                }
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


def _export(
    layout,
    prof,
    out: Path,
    name: str,
    tolerance_mm: float,
    pcurves: bool,
    assembly: bool,
    jobs: int | None,
    model: str,
    image_surface: str,
    gray: str,
    max_black_mm: float | None,
    tiling: bool,
    map_tasks=None,
    resume: bool = False,
    rotation=None,
    assembly_colours: bool = False,
    tiles=None,
    step: bool = True,
    step_compress: bool = False,
    step_writer: str = "lenticad",
    command: str | None = None,
    inputs=(),
    memory_gb: float | None = None,
    black_lift: float = 0.0,
    layout_files: bool = False,
    backlight_fit: str = "traced",
) -> dict:
    import warnings

    from rich.progress import Progress

    from .cad.export import export_print

    check_name(name)  # before anything is staged: a stem with a path separator would leave -o
    model, image_surface, gray = _v(model), _v(image_surface), _v(gray)
    previous = _manifest_files(out)  # what an earlier export into -o wrote (never a user's own file)
    staging = _resume_into(out, command) if resume else staged_output(out, command, inputs)
    with (
        staging as tmp,
        Progress(console=console, transient=True, disable=_piped()) as bar,
        _heartbeat() as beat,
        warnings.catch_warnings(record=True) as caught,
    ):
        warnings.simplefilter("always")
        lens_task = bar.add_task("designing rotated lenses", total=None, visible=rotation is not None)
        task = bar.add_task("exporting strips", total=None)
        backlight = None
        if layout.sampling.channels == 3 and backlight_fit == BacklightChoice.traced:
            from .simulate.backlight_fit import traced_backlight
            from .solver.lenses import lens_designs

            fit_task = bar.add_task("fitting the colour backlight through the print", total=layout.rows)
            fit_tick = beat.stage("fitting the colour backlight through the print") if beat else None
            backlight = traced_backlight(
                layout,
                prof,
                lens_designs(layout, prof, model=model, image_surface=image_surface),
                gray=gray,
                rotation=rotation,
                black_lift=black_lift,
                progress=lambda done, total: (
                    bar.update(fit_task, completed=done, total=total),
                    fit_tick and fit_tick(done, total),
                ),
            )
            bar.update(fit_task, visible=False)
        tick = (
            beat.stage("exporting strips (meshes, 3MF, STL, STEP; each worker compiles its kernels once)")
            if beat
            else None
        )
        manifest = export_print(
            layout,
            prof,
            tmp,
            name=name,
            tolerance_mm=tolerance_mm,
            pcurves=pcurves,
            assembly=assembly,
            jobs=jobs,
            model=model,
            image_surface=image_surface,
            gray=gray,
            max_black_mm=max_black_mm,
            tiling=tiling,
            progress=lambda done, total: (bar.update(task, completed=done, total=total), tick and tick(done, total)),
            map_tasks=map_tasks,
            resume=resume,
            rotation=rotation,
            design_progress=lambda done, total: bar.update(lens_task, completed=done, total=total),
            assembly_colours=assembly_colours,
            tiles=tiles,
            step=step,
            step_compress=step_compress,
            step_writer=step_writer,
            memory_gb=memory_gb,
            black_lift=black_lift,
            layout_files=layout_files,
            backlight=backlight,
            backlight_fit=_v(backlight_fit) if layout.sampling.channels == 3 else "none (a gray layout: white)",
        )
    for w in caught:
        console.print(f"lenticad: warning: {for_user(w.message)}", markup=False, highlight=False)
    stale = sorted(previous - _manifest_files(out))
    for rel in stale:  # an earlier export's files this one did not write again (fewer tiles, another name)
        (out / rel).unlink(missing_ok=True)
    if resume and command is not None:  # written in place: the folder's record follows here (staging does it else)
        from .run_record import record_in_place

        written = sorted(_manifest_files(out) | {"manifest.json"})
        stale = sorted({*stale, *record_in_place(out, command, written, inputs)})
    if stale:
        console.print(
            f"removed {len(stale)} file(s) of the previous export in {out}: {', '.join(stale[:4])}"
            + (" ..." if len(stale) > 4 else ""),
            markup=False,
            highlight=False,
        )
    tl = manifest["tiles"]
    shown = f"{len(manifest['strips'])} of {tl['total']}" if tl["partial"] else str(tl["total"])
    t = Table(
        title=f"{name}: {shown} tile(s) ({tl['row_strips']} strip(s) x {tl['columns']} column(s)), "
        f"{manifest['wall_time_s']:.1f} s"
    )
    for col in ("tile", "column", "rows", "clear (cm3)", "black (cm3)", "triangles", "files (MB)"):
        t.add_column(col, justify="right")
    for st in manifest["strips"]:
        mats = st["materials"]
        t.add_row(
            str(st["index"]),
            str(st["column"]),
            f"{st['rows'][0]}-{st['rows'][1] - 1}",
            f"{mats['clear']['mesh_volume_mm3'] / 1e3:.2f}",
            f"{mats['black']['mesh_volume_mm3'] / 1e3:.2f}",
            str(mats["clear"]["triangles"] + mats["black"]["triangles"]),
            f"{sum(f['bytes'] for f in st['files'].values()) / 1e6:.1f}",
        )
    stdout.print(t)
    return manifest


@contextlib.contextmanager
def _resume_into(out: Path, command: str | None):
    """``export --resume`` writes straight into ``out`` (finished strips are kept for the next try), holding the
    folder's lock like a staged command."""
    from .output import disk_full_reported
    from .run_record import lock_output_folder, release_output_folder

    took = lock_output_folder(out, command or "lenticad")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with disk_full_reported(out):
            yield out
    finally:
        if took:
            release_output_folder(out)


def _layout_source(layout, layout_path: Path) -> Path | None:
    """The input ``layout`` was solved from, if it is still found (from here, or beside the layout)."""
    return _find_source(layout.source_reading.get("path", layout.source), layout_path)


def _read_as_solved(layout, source: Path):
    """The light field at ``source`` read as ``layout`` records its solve read it (--reverse, --grid, ...)."""
    from .lightfield import load_lightfield

    reading = layout.source_reading
    return load_lightfield(
        source,
        linear=layout.values == "linear",
        reverse=bool(reading.get("reverse", False)),
        grid=None if "grid" not in reading else tuple(reading["grid"]),
        grid_row=reading.get("grid_row"),
        scale=reading.get("scale"),
        background=reading.get("background"),
    )


def _resolved(layout, layout_path: Path, lightfield: Path | None, prof, model, image_surface):
    """``export --resolve``: the layout solved again for the lenses ``--model``/``--image-surface`` name (its
    input read as the solve read it), or the layout itself when they are its own lenses."""
    model = layout.lens_model if model is None else _v(model)
    image_surface = layout.image_surface if image_surface is None else _v(image_surface)
    if (model, image_surface) == (layout.lens_model, layout.image_surface):
        console.print(
            f"lenticad: --resolve: {layout_path} was solved for these lenses ({model}, {image_surface} image "
            "surface): nothing to solve again",
            markup=False,
            highlight=False,
        )
        return layout, False
    source = lightfield or _layout_source(layout, layout_path)
    if source is None:
        raise ParameterError(
            f"--resolve: the layout's input {layout.source or '(none recorded)'} is not found from here or beside "
            f"{layout_path}; give --lightfield"
        )
    from .pipeline import resolve

    lf = _read_as_solved(layout, source)
    t0 = time.perf_counter()
    with _stages() as stage:
        new, _ = resolve(layout, lf, prof, model=model, image_surface=image_surface, on_stage=stage)
    console.print(
        f"solved {layout_path} again for {model} lenses on a {image_surface} image surface in "
        f"{time.perf_counter() - t0:.2f} s (total error {layout.error:.6g} for its own lenses, {new.error:.6g} "
        "for these); the print folder holds this layout (layout.json)",
        markup=False,
        highlight=False,
    )
    return new, True


def _find_source(source: str, layout_path: Path) -> Path | None:
    """The layout's recorded input: as recorded (absolute, or relative to here), or relative to the layout's folder."""
    if not source:
        return None
    p = Path(source)
    candidates = [p] if p.is_absolute() else [p, Path(layout_path).resolve().parent / p]
    return next((c for c in candidates if c.exists()), None)


def _manifest_files(out: Path) -> set[str]:
    """The files a lenticad manifest in ``out`` lists (plain names inside ``out``), or none."""
    try:
        m = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return set()
    if not isinstance(m, dict) or m.get("schema") != "lenticad.manifest":
        return set()
    from .summary import manifest_files

    return set(manifest_files(m))


def _tile_set(spec: str | None) -> set[int] | None:
    """'0-3,7' -> {0, 1, 2, 3, 7}."""
    if spec is None:
        return None
    out: set[int] = set()
    try:
        for part in spec.split(","):
            a, _, b = part.strip().partition("-")
            lo, hi = int(a), int(b) if b else int(a)
            if lo < 0 or hi < lo:
                raise ValueError
            out.update(range(lo, hi + 1))
    except ValueError:
        raise ParameterError(f"--tiles: expected tile numbers and ranges like '0-3,7', got {spec!r}") from None
    return out


def _profile_for(layout, profile: str | None):
    from .profiles import PrintProfile, load_profile

    if profile is not None:
        return load_profile(profile)
    if layout.profile:
        return PrintProfile.from_dict(layout.profile)
    return load_profile()


def _solved_lenses(layout, layout_path: Path, model, image_surface) -> tuple[str, str]:
    """The lens model and image surface to build: the layout's own (what its pixels were solved for); a
    ``--model`` / ``--image-surface`` naming other lenses is a mistake (the printed view would not be the
    solved one): re-solve with ``optimize --model ... --image-surface ...`` instead."""
    chosen = []
    for flag, asked, solved in (
        ("--model", model, layout.lens_model),
        ("--image-surface", image_surface, layout.image_surface),
    ):
        asked = solved if asked is None else _v(asked)
        if asked != solved and asked != "curve":  # curve: the export's own refusal says it is never built
            raise ParameterError(
                f"{flag} {asked}: {layout_path} was solved for {layout.lens_model} lenses on a "
                f"{layout.image_surface} image surface, and its pixels are right for those only; solve again with "
                f"lenticad optimize {flag} {asked}, or export with --resolve (or leave {flag} out)"
            )
        chosen.append(asked)
    return chosen[0], chosen[1]


@app.command("export")
def export_cmd(
    layout_path: Path = typer.Argument(..., metavar="LAYOUT", help="A layout.json written by optimize."),
    out: Path = OutOpt,
    profile: str | None = ExportProfileOpt,
    name: str = NameOpt,
    tolerance_mm: float = ToleranceOpt,
    pcurves: bool = typer.Option(
        False, "--pcurves/--no-pcurves", help="Write parametric curves into STEP (bigger, slower)."
    ),
    assembly: bool = AssemblyOpt,
    assembly_colours: bool = typer.Option(
        False,
        "--assembly-colours",
        help="Colour the assembly's parts (OCCT then writes its styles in a run-dependent order: same model, "
        "not the same bytes).",
    ),
    jobs: int | None = JobsOpt,
    model: ModelChoice | None = typer.Option(
        None,
        "--model",
        help="Lens model (default: the layout's; another one is refused, the pixels were solved for it, unless "
        "--resolve).",
    ),
    image_surface: ImageSurfaceChoice | None = typer.Option(
        None,
        "--image-surface",
        help="Image surface shape (default: the layout's; another one is refused unless --resolve).",
    ),
    gray: GrayChoice = GrayOpt,
    max_black_mm: float | None = MaxBlackOpt,
    black_lift: float = BlackLiftOpt,
    step: bool = StepOpt,
    step_compress: bool = StepCompressOpt,
    step_writer: StepWriterChoice = StepWriterOpt,
    backlight: BacklightChoice = BacklightOpt,
    memory_gb: float | None = typer.Option(
        None, "--memory-gb", help="Refuse meshes whose estimated size exceeds this (default: the memory available)."
    ),
    tiling: bool = typer.Option(True, "--tiling/--no-tiling", help="Split a print longer than a strip into strips."),
    dask: str | None = DaskOpt,
    resume: bool = typer.Option(
        False,
        "--resume",
        help="Write straight into OUT and skip the strip files an interrupted export already finished "
        "(manifest.json is written last).",
    ),
    rotate_to_mm: float | None = typer.Option(
        None,
        "--rotate-to-viewer-mm",
        help="Turn every lens towards a viewer this far in front of the print centre (paper 'Lens Rotation'); "
        "default: upright lenses.",
    ),
    rotation_step_deg: float = typer.Option(
        1.0,
        "--rotation-step-deg",
        help="Lens tilts are rounded to this step (one design per width and step; see benchmarks/RESULTS.md).",
    ),
    tiles: str | None = typer.Option(
        None,
        "--tiles",
        help="Export only these tiles, e.g. '0-3,7' (to share a print between machines; the manifest says it is "
        "partial).",
    ),
    resolve: bool = typer.Option(
        False,
        "--resolve",
        help="With --model/--image-surface naming other lenses than the layout's: solve the layout again for them "
        "(its input read as its solve read it; the print folder then holds the new layout.json).",
    ),
    lightfield: Path | None = typer.Option(
        None, "--lightfield", help="The layout's input, for --resolve (default: its recorded source, if it exists)."
    ),
    as_json: bool = JsonOpt,
) -> None:
    """Write STEP per material (--assembly: both as parts), 3MF, STL, inspect.scad, backlight, manifest.json."""
    from .layout import load_layout
    from .solver.lenses import LensRotation

    _json_mode(as_json)
    check_output_folder(out, command="export")
    t0 = time.perf_counter()
    rotation = None if rotate_to_mm is None else LensRotation(rotate_to_mm, rotation_step_deg)
    layout = load_layout(layout_path)
    prof = _profile_for(layout, profile)
    resolved = False
    if lightfield is not None and not resolve:
        raise ParameterError("--lightfield: the input is read only to solve the layout again; give --resolve too")
    if resolve and _v(image_surface) != "curve":  # curve: the export's own refusal says it is never built
        layout, resolved = _resolved(layout, layout_path, lightfield, prof, model, image_surface)
    model, image_surface = _solved_lenses(layout, layout_path, model, image_surface)
    with _executor(dask) as map_tasks:
        manifest = _export(
            layout,
            prof,
            out,
            name,
            tolerance_mm,
            pcurves,
            assembly,
            jobs,
            model,
            image_surface,
            gray,
            max_black_mm,
            tiling,
            map_tasks,
            resume,
            rotation,
            assembly_colours,
            _tile_set(tiles),
            step,
            step_compress,
            _v(step_writer),
            command="export",
            inputs=[layout_path],
            memory_gb=memory_gb,
            black_lift=black_lift,
            layout_files=resolved,
            backlight_fit=_v(backlight),
        )
    console.print(f"wrote print files into {out}")
    if as_json:
        from .summary import manifest_files, summary, written_files

        _emit_json(
            summary(
                "export",
                out,
                layout=layout,
                manifest=manifest,
                layer_mm=prof.layer_mm,
                layer_time_s=prof.layer_time_s,
                times_s={"export": time.perf_counter() - t0},
                files=written_files(out, [*manifest_files(manifest), "run.json"]),
            )
        )


@app.command("calibrate")
def calibrate_cmd(
    out: Path = OutOpt,
    profile: str = ProfileOpt,
    steps: int = typer.Option(11, "--steps", help="Steps of the black-thickness wedge."),
) -> None:
    """Write a test print: a black step wedge and the lens strip (one scanline of every lens width), with its guide."""
    from .cad.calibrate import calibration_layout
    from .layout import save_layout
    from .profiles import load_profile

    if steps < 2:
        raise ParameterError(f"--steps: expected >= 2, got {steps}")
    from .cad.calibrate import calibration_guide

    prof = load_profile(profile)
    layout = calibration_layout(prof, steps=steps)
    guide, csv_lines = calibration_guide(prof, layout)
    check_output_folder(out, command="calibrate")
    _export(
        layout,
        prof,
        out,
        "calibration",
        1e-3,
        False,
        False,
        None,
        "aspheric",
        "planar",
        "luminance",
        None,
        True,
        command="export",
    )
    with staged_output(out, "calibrate") as tmp:
        save_layout(layout, tmp)
        (tmp / "calibration.json").write_text(json.dumps(guide, indent=1) + "\n", encoding="utf-8")
        (tmp / "lens_profiles.csv").write_text("\n".join(csv_lines) + "\n", encoding="utf-8")
    console.print(
        f"wrote the calibration print into {out}: the step wedge and the lens strip (calibration.json says where "
        "each row is; lens_profiles.csv the predicted lens profiles; measure one lens, then lenticad fit-surface)"
    )


@app.command("fit-surface")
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

    from .optics.printed import fit_surface_smoothing
    from .profiles import load_profile
    from .solver.lenses import DesignSpec, design_lens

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


def crash_log_dir() -> Path:
    """Where a crash's traceback is written: ``$LENTICAD_LOG_DIR``, else platformdirs' user log folder."""
    import os

    from platformdirs import user_log_dir

    return Path(os.environ.get("LENTICAD_LOG_DIR") or user_log_dir("lenticad", appauthor=False))


def _crash_line(exc: BaseException, args: list[str]) -> str:
    """The one line a crash prints; its traceback (with the command and versions) goes to a log file, or to
    stderr when no log can be written."""
    import os
    import platform
    import traceback

    from . import __version__

    what = f"{type(exc).__name__}: {exc}"
    text = (
        f"lenticad {__version__}, Python {platform.python_version()}, {platform.platform()}\n"
        f"command: lenticad {' '.join(args)}\n\n" + "".join(traceback.format_exception(exc))
    )
    try:
        folder = crash_log_dir()
        folder.mkdir(parents=True, exist_ok=True)
        log = folder / f"crash-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
        log.write_text(text, encoding="utf-8")
    except OSError:
        sys.stderr.write(text)
        return f"lenticad: internal error: {for_user(what)}; please report it with the traceback above"
    return f"lenticad: internal error: {for_user(what)}; please report it with the log {log}"


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turning user mistakes into one line and exit code 2."""
    global console, stdout, COMMAND
    console = _make_console(stderr=True)  # -q/-v/--json of an earlier call in this process do not carry over
    stdout = _make_console(stderr=False)
    errors = _make_console(stderr=True)  # never quiet
    args = sys.argv[1:] if argv is None else list(argv)
    for i, a in enumerate(args):  # typer would read an empty -o as "." and write into the current folder
        if (a in ("-o", "--out") and i + 1 < len(args) and not args[i + 1].strip()) or a == "--out=":
            errors.print("lenticad: error: -o/--out: expected an output folder, got an empty name", markup=False)
            return 2
    run_record.ARGV = list(args)
    COMMAND = next((a for a in args if not a.startswith("-")), None)  # the root's own options take no value
    try:
        with recording_interrupts():
            rv = app(args=args, prog_name="lenticad", standalone_mode=False)
            raise_if_interrupted()  # one a callback swallowed ("Exception ignored") is still an interrupt
    except KeyboardInterrupt:
        errors.print("lenticad: interrupted", markup=False)
        return 130
    except LenticadError as exc:
        errors.print(f"lenticad: error: {for_user(exc)}", markup=False, highlight=False, soft_wrap=True)
        return 2
    except typer.TyperException as exc:  # usage errors: unknown option, missing argument, bad value
        if type(exc).__name__ == "NoArgsIsHelpError":  # a bare `lenticad`: the help it asks for, no error
            stdout.print(exc.format_message(), markup=False, highlight=False, soft_wrap=True)
            return 0
        errors.print(f"lenticad: error: {exc.format_message()}", markup=False, highlight=False, soft_wrap=True)
        return 2
    except typer.Abort:
        errors.print("lenticad: aborted", markup=False)
        return 130
    except typer.Exit as exc:
        return exc.exit_code
    except Exception as exc:  # a crash (InternalError, or a bug): not the user's doing
        errors.print(_crash_line(exc, args), markup=False, highlight=False, soft_wrap=True)
        return 1
    finally:
        run_record.release_output_folder()  # the -o locks this command took (main may run again in this process)
        run_record.ARGV = None
        run_record.WAIT = False
    # click returns the exit code instead of raising in this mode (130 after Ctrl-C): keep it
    return rv if isinstance(rv, int) and not isinstance(rv, bool) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
